"""Value checks of model data, with messages that name the field and the fix.

Shapes are checked when a Module is built; values here, on concrete arrays,
because a model may also be built from traced arrays inside `jit` or `grad`.
"""

import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from ._structure import DenseStiffness, ElementStiffness, SparseStiffness, mass_blocks, rigid_body_modes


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


def validate_model(model):
    """Check every value of `model` (a `flexjax.Model`); return it unchanged or raise `ModelError`."""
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
    elif isinstance(k, SparseStiffness):
        _finite("stiffness/values", k.values)
        if k.n_dof != 6 * s.n_grids:
            raise ModelError(f"stiffness/n_dof = {k.n_dof}, expected {6 * s.n_grids} for {s.n_grids} grids")
        for name in ("rows", "columns"):
            index = np.asarray(getattr(k, name))
            out = (index < 0) | (index >= k.n_dof)
            if out.any():
                i = _first_bad(out)
                raise ModelError(f"stiffness/{name}{_index(i)} = {index[i]}: DOF index out of range 0..{k.n_dof - 1}")
    if model.control_setup is not None:
        unknown = [g for g in model.control_setup.engine_grids if g not in set(grid_id.tolist())]
        if unknown:
            raise ModelError(
                f"control_setup/engine_grids names grid id {unknown[0]}, which is not in structure/grid_id"
            )
    if model.aero is not None:
        validate_aero(model.aero, s.n_grids)
    if model.stations is not None:
        validate_stations(model.stations, s.n_grids)
    return model


UNIT_TOLERANCE = 1e-6  # |n| = 1 and orthonormal station axes, to this (rounding of a written file is far below)


def validate_aero(aero, n_grids: int) -> None:
    """Panels: finite geometry, areas and chords > 0, unit normals, control
    lists of one 0/1 row per name with unit hinge axes; splines onto
    existing grids. Names the dataset, the index and the rule."""
    p = aero.panels
    for name in ("corners", "load_point", "control_point", "hinge_point"):
        _finite(f"aero/panels/{name}", getattr(p, name))
    for name in ("area", "chord"):
        a = _finite(f"aero/panels/{name}", getattr(p, name))
        if (a <= 0).any():
            i = _first_bad(a <= 0)
            raise ModelError(f"aero/panels/{name}{_index(i)} = {a[i]}: must be > 0 (a panel's "
                             f"{'area [m^2]' if name == 'area' else 'chord [m]'}; check the corner order)")
    for name, rows in (("normal", p.n_panels), ("hinge_axis", len(p.control_names))):
        v = _finite(f"aero/panels/{name}", getattr(p, name))
        norm = np.linalg.norm(v, axis=-1)
        bad = np.abs(norm - 1) > UNIT_TOLERANCE
        if bad.any():
            i = _first_bad(bad)
            raise ModelError(f"aero/panels/{name}{_index(i)} has length {norm[i]:.6g}: must be a unit vector")
    cp = _finite("aero/panels/control_panels", p.control_panels)
    if cp.shape[0] != len(p.control_names):
        raise ModelError(f"aero/panels/control_panels has {cp.shape[0]} rows, aero/panels/control_names "
                         f"{len(p.control_names)} names: one row per control surface")
    bad = (cp != 0) & (cp != 1)
    if bad.any():
        i = _first_bad(bad)
        raise ModelError(f"aero/panels/control_panels{_index(i)} = {cp[i]}: must be 0 or 1 (1 on the surface's "
                         "panels)")
    for name in ("surface_names", "control_names"):
        names = getattr(p, name)
        if len(set(names)) != len(names):
            raise ModelError(f"aero/panels/{name} repeats a name: {names}")
    surface = np.asarray(p.surface)
    if ((surface < 0) | (surface >= len(p.surface_names))).any():
        i = _first_bad((surface < 0) | (surface >= len(p.surface_names)))
        raise ModelError(f"aero/panels/surface{_index(i)} = {surface[i]}: not an index into "
                         f"aero/panels/surface_names (0..{len(p.surface_names) - 1})")
    if p.downwash is not None:
        _finite("aero/panels/downwash", p.downwash)
    for which in ("load", "control"):
        spline = getattr(aero, which)
        _finite(f"aero/spline/{which}_arm", spline.arm)
        g = np.asarray(spline.grid)
        if ((g < 0) | (g >= n_grids)).any():
            i = _first_bad((g < 0) | (g >= n_grids))
            raise ModelError(f"aero/spline/{which}_grid{_index(i)}: grid row {g[i]} out of range 0..{n_grids - 1}")


def validate_stations(stations, n_grids: int) -> None:
    """Stations: finite points, orthonormal right-handed axes, `outboard`
    0 or 1 per grid, one name per station."""
    point = _finite("stations/point", stations.point)
    n = point.shape[0]
    if len(stations.names) != n:
        raise ModelError(f"stations/names has {len(stations.names)} names for {n} stations (stations/point): "
                         "give one name per station")
    if len(set(stations.names)) != n:
        raise ModelError("stations/names repeats a name: station names must be unique")
    axes = _finite("stations/axes", stations.axes)
    if axes.shape != (n, 3, 3):
        raise ModelError(f"stations/axes has shape {axes.shape}, expected ({n}, 3, 3)")
    error = np.abs(np.einsum("sij,skj->sik", axes, axes) - np.eye(3)).max(axis=(1, 2))
    bad = (error > UNIT_TOLERANCE) | (np.linalg.det(axes) < 0)
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(f"stations/axes[{i}] ({stations.names[i]!r}) is not a rotation (|T T' - I| = "
                         f"{error[i]:.3g}, det {np.linalg.det(axes[i]):.3g}): the rows must be orthonormal, "
                         "right-handed unit axes")
    out = _finite("stations/outboard", stations.outboard)
    if out.shape != (n, n_grids):
        raise ModelError(f"stations/outboard has shape {out.shape}, expected ({n}, {n_grids}) (stations x grids)")
    bad = (out != 0) & (out != 1)
    if bad.any():
        i = _first_bad(bad)
        raise ModelError(f"stations/outboard{_index(i)} = {out[i]} ({stations.names[i[0]]!r}): must be 0 or 1 "
                         "(1 for the grids whose loads the station sums)")


MODE_TOLERANCE = 1e-3
"""How free-free stored modes must be: the mass-weighted cosine between an
elastic and a rigid-body mode (mean axes) or between two elastic modes
(M-orthogonality), and the relative error of omega^2 against the Rayleigh
quotient of a stored stiffness, all below this. Modes of a modal analysis
are at round-off (1e-10); a row order that does not match the grids, a
rigid-body mode kept as elastic or frequencies of another model are O(1)."""


def check_free_free_modes(model, tolerance: float = MODE_TOLERANCE) -> None:
    """Check that `model`'s modes are free-free modes of its own mass (and
    stiffness, where it has one): M-orthogonal to the rigid-body modes and to
    each other, with frequencies equal to the Rayleigh quotients. Computed
    grid by grid (and element by element), never with a 6N x 6N matrix
    except a stored one."""
    s = model.structure
    phi = np.asarray(model.modes.shapes)  # (N, 6, n)
    blocks = np.asarray(mass_blocks(s))
    rigid = np.asarray(rigid_body_modes(s))  # (N, 6, 6)

    def product(a, b):
        out = np.einsum("iak,iab,ibl->kl", a, blocks, b)
        if s.coupled_mass is not None:
            out = out + a.reshape(-1, a.shape[2]).T @ np.asarray(s.coupled_mass) @ b.reshape(-1, b.shape[2])
        return out

    m_ee, m_re = product(phi, phi), product(rigid, phi)
    d_e = np.diag(m_ee)
    if (d_e <= 0).any():
        a = int(np.argmax(d_e <= 0))
        raise ModelError(f"modes/shapes[:, :, {a}] has no mass (generalised mass {d_e[a]:.3g}): the mode moves "
                         "no mass element")
    d_r = np.maximum(np.diag(product(rigid, rigid)), 1e-300)
    cos_r = np.abs(m_re) / np.sqrt(d_r[:, None] * d_e[None, :])
    r, a = np.unravel_index(np.argmax(cos_r), cos_r.shape)
    if cos_r[r, a] > tolerance:
        raise ModelError(
            f"modes/shapes[:, :, {a}] is not free-free: its mass-weighted cosine with the rigid-body "
            f"{('x', 'y', 'z', 'roll', 'pitch', 'yaw')[r]} mode is {cos_r[r, a]:.3g} (mean axes need < {tolerance:g}). "
            "Is it a rigid-body mode stored as elastic, or are the rows not in the order of structure/grid_id?")
    cos_e = np.abs(m_ee - np.diag(d_e)) / np.sqrt(np.outer(d_e, d_e))
    a, b = np.unravel_index(np.argmax(cos_e), cos_e.shape)
    if cos_e[a, b] > tolerance:
        raise ModelError(f"modes/shapes[:, :, {a}] and [:, :, {b}] are not M-orthogonal (cosine {cos_e[a, b]:.3g}, "
                         f"limit {tolerance:g}): modes of another mass distribution?")
    k = model.stiffness
    if k is None:
        return
    k_ee = np.diagonal(np.asarray(k.modal(jnp.asarray(phi.reshape(-1, phi.shape[2])))))
    omega2 = (2 * np.pi * np.asarray(model.modes.frequency_hz)) ** 2
    error = np.abs(k_ee / d_e - omega2) / omega2
    a = int(np.argmax(error))
    if error[a] > tolerance:
        raise ModelError(
            f"modes/frequency_hz[{a}] = {model.modes.frequency_hz[a]:.6g} Hz, but the stored stiffness gives "
            f"{np.sqrt(max(k_ee[a] / d_e[a], 0)) / (2 * np.pi):.6g} Hz for that mode shape (relative error of "
            f"omega^2 {error[a]:.3g}, limit {tolerance:g}): modes and stiffness belong to different models")

