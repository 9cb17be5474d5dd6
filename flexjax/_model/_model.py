"""The aircraft model: structure, modes and (optionally) stiffness."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from ._aero import AeroModel
from ._controls import ControlSetup
from ._modes import Modes
from ._stations import Stations
from ._structure import AbstractStiffness, Structure
from ._validate import validate_model  # (takes any model: it imports no Model, so no cycle)


class Model(eqx.Module):
    """A free-flying elastic aircraft.

    **Arguments:**

    - `structure`: grids and lumped mass elements (`Structure`).
    - `modes`: elastic free-free modes at the grids (`Modes`).
    - `stiffness`: grid stiffness (`ElementStiffness` or `DenseStiffness`), or
      `None` for a model given by its modes alone.
    - `aero`: aerodynamic panels and splines (`flexjax.aero.AeroModel`), or
      `None` for a structure-only model.
    - `stations`: monitoring stations (`flexjax.loads.Stations`) or `None`.
    - `control_setup`: which surfaces answer pitch, roll and yaw commands and
      where the engines are (`flexjax.ControlSetup`), for trim and maneuvers;
      `None` for a model that only flies free or with given loads.
    - `name`: a label.

    Every array is a pytree leaf, so `jax.grad` of a function of the model gives
    derivatives with respect to masses, offsets, inertias, mode shapes and
    element scale factors. Build derived models with `eqx.tree_at`.
    """

    structure: Structure
    modes: Modes
    stiffness: AbstractStiffness | None = None
    name: str = eqx.field(static=True, default="")
    aero: AeroModel | None = None
    stations: Stations | None = None
    control_setup: ControlSetup | None = None

    def __check_init__(self):
        if self.control_setup is not None:
            names = () if self.aero is None else self.aero.panels.control_names
            unknown = [s for s in self.control_setup.surfaces() if s not in names]
            if unknown:
                raise ModelError(
                    f"control_setup names control surfaces {unknown} that the model's panels do not have "
                    f"(aero/panels/control_names = {names})"
                )
        if self.modes.shapes.shape[0] != self.structure.n_grids:
            raise ModelError(
                f"modes/shapes has {self.modes.shapes.shape[0]} grids, "
                f"structure/grid_id has {self.structure.n_grids}: the modes "
                "must be given at every structural grid, in the same order"
            )
        # Values where they are concrete (not inside jit or grad): a model is
        # checked when it is built, not first in a solve. (`eqx.tree_at`
        # builds no new model: `save_model` checks again.)
        if _concrete(self):
            validate_model(self)

    @property
    def n_grids(self) -> int:
        return self.structure.n_grids

    @property
    def n_modes(self) -> int:
        return self.modes.n_modes

    def K_gg(self):
        """Grid stiffness matrix, or `None` for a modes-only model."""
        return None if self.stiffness is None else self.stiffness.matrix(self.n_grids)

    def summary(self) -> str:
        """A few lines a loads engineer reads first."""
        s = self.structure
        m = float(s.total_mass)
        cg = np.asarray(s.center_of_gravity)
        j = np.asarray(inertia_about_cg(s))
        f = np.asarray(self.modes.frequency_hz)
        stiff = "none (modes only)" if self.stiffness is None else type(self.stiffness).__name__
        shown = ", ".join(f"{x:.3f}" for x in f[:8]) + (" ..." if f.size > 8 else "")
        lines = [
            f"flexjax.Model {self.name!r}",
            f"  grids {self.n_grids}, elastic modes {self.n_modes}, stiffness {stiff}",
            f"  mass {m:,.1f} kg",
            f"  c.g. [m, body axes about origin] {np.array2string(cg, precision=4)}",
            "  inertia about c.g. [kg m^2]",
            f"    Ixx {j[0, 0]:.4e}  Iyy {j[1, 1]:.4e}  Izz {j[2, 2]:.4e}",
            f"    Ixy {j[0, 1]:.4e}  Ixz {j[0, 2]:.4e}  Iyz {j[1, 2]:.4e}",
            f"  first frequencies [Hz] {shown}",
        ]
        inertia = np.linalg.eigvalsh(np.asarray(s.inertia))[:, 0]
        massless = int(np.sum(inertia <= 1e-12 * max(float(np.abs(inertia).max()), 1e-300)))
        if massless and s.coupled_mass is None:
            lines.append(f"  grids with a singular rotary inertia {massless} (point masses; condensed)")
        if s.coupled_mass is not None:
            lines.append("  mass: a grid mass matrix that couples grids (theory §4b)")
        if self.aero is not None:
            p = self.aero.panels
            twist = "" if p.downwash is None else ", camber/twist downwash"
            lines.append(f"  aero panels {p.n_panels} on {len(p.surface_names)} surfaces{twist}; "
                         f"controls {', '.join(p.control_names) or 'none'}")
        if self.stations is not None:
            names = self.stations.names
            shown = ", ".join(names[:6]) + (" ..." if len(names) > 6 else "")
            lines.append(f"  stations {len(names)}: {shown}")
        if self.control_setup is not None:
            lines.append(f"  {self.control_setup!r}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return self.summary()

    __str__ = __repr__


def _concrete(tree) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def center_at_cg(structure: Structure) -> Structure:
    """The structure with its origin moved to the c.g. of the undeformed aircraft.

    [R] places the body frame at the c.g.; rigid-body modes, mode shapes
    (translations and rotations of grids) are unchanged by the shift.
    """
    return structure.translated(-structure.center_of_gravity)


def inertia_about_cg(structure: Structure) -> jnp.ndarray:
    """Inertia tensor of the undeformed aircraft about its c.g. [kg m^2]."""
    return center_at_cg(structure).inertia_about_origin
