"""Design parameters of a model and the differentiable map to a new `Model`.

`Parameters` holds what sizing changes: the element stiffness scale factors
`p_e` (`K_gg = sum_e p_e K_e`), the lumped mass and its offset per grid, and
scale factors on `MassItems`, concentrated masses that move with the design
(e.g. the wing structure of each beam element, which scales with its skin
thickness). `parametrized_model(model, parameters)` rebuilds the structure,
the stiffness and the free-free modes (`free_free_modes`, derivatives safe
with the six rigid-body modes) as JAX operations, so every later stage
(coupling tensors, aerodynamic projection, trim, simulation, loads) can be
differentiated with respect to the parameters.

Decisions. The body-frame origin stays where it is (the nominal c.g.): a
design change that moves the c.g. gives `c0 != 0`, which the equations of
motion, the trim and the loads handle exactly, and the grids, panels and
stations keep their coordinates. Local inertias of the lumped masses stay
fixed when `mass` changes; a `MassItems` entry carries its own inertia,
scaled with its mass.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._model._model import Model
from .._model._modes import free_free_modes
from .._model._structure import ElementStiffness, Structure, combine_mass_elements


class MassItems(eqx.Module):
    """Concentrated masses (CONM2-like) that a design scales.

    **Arguments:**

    - `grid`: row of the grid each item is attached to, `(I,)`.
    - `mass`: nominal mass [kg], `(I,)`; already part of the model's lumped
      masses (a scale of 1 changes nothing).
    - `cg`: c.g. of each item in body axes [m], `(I, 3)`.
    - `inertia`: inertia about its own c.g. [kg m^2], `(I, 3, 3)`.
    - `element`: the stiffness element the item belongs to (e.g. the wing
      box segment), `(I,)`, or -1.
    """

    grid: Int[Array, " I"]
    mass: Float[Array, " I"]
    cg: Float[Array, "I 3"]
    inertia: Float[Array, "I 3 3"]
    element: Int[Array, " I"]

    @property
    def n_items(self) -> int:
        return self.mass.shape[0]


class Parameters(eqx.Module):
    """Design parameters (see module docs); `nominal(model)` reproduces it.

    - `stiffness_scale`: element scale factors `p_e` [-], `(E,)`.
    - `mass`: lumped mass per grid [kg], `(N,)`.
    - `mass_offset`: its offset from the grid [m], `(N, 3)`.
    - `item_scale`: scale factor on each of `items` [-], `(I,)`.
    """

    stiffness_scale: Float[Array, " E"]
    mass: Float[Array, " N"]
    mass_offset: Float[Array, "N 3"]
    item_scale: Float[Array, " I"]

    @classmethod
    def nominal(cls, model: Model, items: MassItems | None = None) -> "Parameters":
        if not isinstance(model.stiffness, ElementStiffness):
            raise ValueError(
                f"model {model.name!r}: design parameters need element stiffness (model.stiffness is "
                f"{type(model.stiffness).__name__}); build the model with an ElementStiffness"
            )
        s = model.structure
        n_items = 0 if items is None else items.n_items
        return cls(model.stiffness.scale, s.mass, s.mass_offset, jnp.ones(n_items))


def parametrized_model(model: Model, parameters: Parameters, items: MassItems | None = None) -> Model:
    """`model` with the structure, stiffness and modes of `parameters`.

    The number of modes and their damping ratios stay those of `model`.
    Traceable: use inside `jax.grad`, `jax.jvp` or `jit`. Derivatives of the
    modes hold while the retained frequencies stay distinct (`flexjax._modes`).
    """
    s = model.structure
    n_items = 0 if items is None else items.n_items
    if parameters.item_scale.shape != (n_items,):
        raise ValueError(
            f"Parameters.item_scale has shape {parameters.item_scale.shape}, expected ({n_items},) "
            "for the mass items given"
        )
    mass, offset, inertia = parameters.mass, parameters.mass_offset, s.inertia
    if n_items:
        # The lumped element plus the change of each item, combined exactly
        # (mass, first and second moments are linear in the items).
        extra = parameters.item_scale - 1.0
        rows = jnp.concatenate([jnp.arange(s.n_grids), items.grid])
        mass, offset, inertia = combine_mass_elements(
            s.position, rows,
            jnp.concatenate([mass, extra * items.mass]),
            jnp.concatenate([s.position + offset, items.cg]),
            jnp.concatenate([inertia, extra[:, None, None] * items.inertia]),
        )
    structure = Structure(s.grid_id, s.position, mass, offset, inertia, s.coupled_mass)
    stiffness = model.stiffness.with_scale(parameters.stiffness_scale)
    modes = free_free_modes(structure, stiffness.matrix(s.n_grids), model.n_modes,
                            damping_ratio=model.modes.damping_ratio)
    return Model(structure, modes, stiffness, name=model.name, aero=model.aero, stations=model.stations)
