"""Value checks of model data, with messages that name the field and the fix.

Shapes are checked when a Module is built; values here, on concrete arrays,
because a model may also be built from traced arrays inside `jit` or `grad`.
"""

import numpy as np

from .._errors import ModelError
from ._model import Model
from ._structure import DenseStiffness, ElementStiffness


def _first_bad(mask: np.ndarray) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _index(idx: tuple[int, ...]) -> str:
    return "[" + ", ".join(map(str, idx)) + "]"


def _finite(name: str, a) -> np.ndarray:
    a = np.asarray(a)
    bad = ~np.isfinite(a)
    if bad.any():
        i = _first_bad(bad)
        raise ModelError(
            f"{name}{_index(i)} = {a[i]}: values must be finite (no NaN or inf); "
            f"{int(bad.sum())} bad entries"
        )
    return a


def _symmetric(name: str, a: np.ndarray, rtol: float = 1e-9) -> None:
    """`a` (..., k, k) symmetric to `rtol` of its largest entry."""
    scale = np.max(np.abs(a), axis=(-2, -1), keepdims=True)
    asym = np.abs(a - np.swapaxes(a, -2, -1)) > rtol * np.maximum(scale, 1e-300)
    if asym.any():
        i = _first_bad(asym)
        raise ModelError(
            f"{name}{_index(i)} = {a[i]} but its transpose entry is "
            f"{a[i[:-2] + (i[-1], i[-2])]}: the matrix must be symmetric"
        )


def check_grid_ids(grid_id) -> np.ndarray:
    """Grid ids must be unique integers."""
    grid_id = np.asarray(grid_id)
    if not np.issubdtype(grid_id.dtype, np.integer):
        raise ModelError(f"structure/grid_id has dtype {grid_id.dtype}: ids must be integers")
    ids, counts = np.unique(grid_id, return_counts=True)
    if (counts > 1).any():
        raise ModelError(
            f"structure/grid_id: id {ids[counts > 1][0]} appears "
            f"{counts[counts > 1][0]} times; grid ids must be unique"
        )
    return grid_id


def validate_model(model: Model) -> Model:
    """Check every value of `model`; return it unchanged or raise `ModelError`."""
    s = model.structure
    grid_id = check_grid_ids(s.grid_id)
    _finite("structure/position", s.position)
    mass = _finite("structure/mass", s.mass)
    if (mass < 0).any():
        i = _first_bad(mass < 0)
        raise ModelError(
            f"structure/mass{_index(i)} = {mass[i]}: masses must be >= 0 kg "
            f"(grid id {grid_id[i[0]]})"
        )
    if mass.sum() <= 0 and s.coupled_mass is None:
        raise ModelError("structure/mass: every mass is zero; the aircraft needs mass")
    _finite("structure/mass_offset", s.mass_offset)
    inertia = _finite("structure/inertia", s.inertia)
    _symmetric("structure/inertia", inertia)
    # Point masses without rotary inertia are normal (free_free_modes
    # condenses massless DOFs); a negative principal inertia is not.
    eig = np.linalg.eigvalsh(inertia)
    scale = max(float(np.abs(eig).max(initial=0.0)), 1e-300)
    bad = eig[:, 0] < -1e-12 * scale
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(
            f"structure/inertia[{i}] has eigenvalues {eig[i]} (grid id "
            f"{grid_id[i]}): local inertias must be positive semi-definite "
            "(zero for a point mass)"
        )

    if s.coupled_mass is not None:
        M = _finite("structure/coupled_mass", s.coupled_mass)
        _symmetric("structure/coupled_mass", M)
        w = np.linalg.eigvalsh(0.5 * (M + M.T))
        if w[0] < -1e-10 * max(abs(w[-1]), 1e-300):
            raise ModelError(f"structure/coupled_mass has eigenvalue {w[0]:.3e} (largest {w[-1]:.3e}): a mass "
                             "matrix must be positive semi-definite")
    if float(s.total_mass) <= 0:
        raise ModelError("structure: the total mass is zero; the aircraft needs mass")

    _finite("modes/shapes", model.modes.shapes)
    f = _finite("modes/frequency_hz", model.modes.frequency_hz)
    if (f <= 0).any():
        i = _first_bad(f <= 0)
        raise ModelError(
            f"modes/frequency_hz{_index(i)} = {f[i]}: elastic frequencies must be "
            "> 0 (drop rigid-body modes; a zero elastic frequency means a "
            "mechanism or a disconnected part in the stiffness)"
        )
    z = _finite("modes/damping_ratio", model.modes.damping_ratio)
    if ((z < 0) | (z >= 1)).any():
        i = _first_bad((z < 0) | (z >= 1))
        raise ModelError(
            f"modes/damping_ratio{_index(i)} = {z[i]}: must be in [0, 1)"
        )

    k = model.stiffness
    if isinstance(k, ElementStiffness):
        conn = np.asarray(k.connectivity)
        out = (conn < 0) | (conn >= s.n_grids)
        if out.any():
            i = _first_bad(out)
            raise ModelError(
                f"stiffness/connectivity{_index(i)} = {conn[i]}: grid index out of "
                f"range 0..{s.n_grids - 1}"
            )
        _symmetric("stiffness/matrices", _finite("stiffness/matrices", k.matrices))
        scale = _finite("stiffness/scale", k.scale)
        if (scale < 0).any():
            i = _first_bad(scale < 0)
            raise ModelError(f"stiffness/scale{_index(i)} = {scale[i]}: must be >= 0")
        group = np.asarray(k.group)
        if ((group < 0) | (group >= len(k.group_names))).any():
            raise ModelError(
                f"stiffness/group has indices outside 0..{len(k.group_names) - 1} "
                "(stiffness/group_names)"
            )
    elif isinstance(k, DenseStiffness):
        _symmetric("stiffness/K_gg", _finite("stiffness/K_gg", k.K_gg))
    if model.control_setup is not None:
        unknown = [g for g in model.control_setup.engine_grids if g not in set(grid_id.tolist())]
        if unknown:
            raise ModelError(
                f"control_setup/engine_grids names grid id {unknown[0]}, which is not in structure/grid_id"
            )
    return model
