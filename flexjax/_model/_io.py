"""HDF5 model format (h5py).

Layout, format version 1 (file attributes `format = "flexjax.model"`,
`format_version = 1`, `name`, `units = "SI"`, `axes`):

    /structure/grid_id      (N,)        int64   user grid ids, unique
    /structure/position     (N, 3)      float64 grid positions, body axes [m]
    /structure/mass         (N,)        float64 element masses [kg], >= 0
    /structure/mass_offset  (N, 3)      float64 grid -> element c.g. [m]
    /structure/inertia      (N, 3, 3)   float64 inertia about element c.g. [kg m^2]
    /structure/coupled_mass (6N, 6N)    float64 optional general grid mass [SI]
    /modes/shapes           (N, 6, n)   float64 T1 T2 T3 [m] R1 R2 R3 [rad] per grid
    /modes/frequency_hz     (n,)        float64 [Hz]
    /modes/damping_ratio    (n,)        float64 [-]
    /stiffness              optional; attribute kind = "elements", "dense" or "sparse"
      kind = "elements":
      /stiffness/connectivity (E, 2)      int64   grid ids of the element nodes
      /stiffness/matrices     (E, 12, 12) float64 element K_e in body axes [SI]
      /stiffness/scale        (E,)        float64 scale factors p_e
      /stiffness/group        (E,)        int64   index into group_names
      /stiffness/group_names  (G,)        str     element group names
      kind = "dense":
      /stiffness/K_gg         (6N, 6N)    float64
      kind = "sparse" (K_gg[rows, columns] += values):
      /stiffness/rows         (nnz,)      int64   DOF index 6 i + c (grid row i, T1..R3)
      /stiffness/columns      (nnz,)      int64
      /stiffness/values       (nnz,)      float64 [SI]

    /aero                   optional; attributes area_m2, chord_m, span_m
      /aero/panels/{corners (P,4,3), load_point (P,3), control_point (P,3),
                    normal (P,3), area (P,), chord (P,), surface (P,),
                    surface_names (S,), control_panels (C,P), hinge_point (C,3),
                    hinge_axis (C,3), control_names (C,),
                    downwash (P,) optional camber/twist [rad]}      [m, m^2]
      /aero/spline/{load_grid (P,), control_grid (P,)}  grid ids carrying the
                    1/4- and 3/4-chord points; {load_arm, control_arm} (P,3) [m]
      /aero/aic/<i>/{k_per_m (K,), Q_real, Q_imag (K,P,P)}, attribute mach:
                    cached DLM influence matrices (flexjax.aero.with_aic)
      /aero/rfa/<i>/...     fitted RFAs (flexjax.aero.save_rfa, load_rfa); save_model
                    rewrites the file without them

    /stations               optional: monitoring stations
      /stations/{names (S,), point (S,3) [m], axes (S,3,3), outboard (S,N)}
                    outboard = 1 for grids whose loads the station sums

    /control_setup          optional: how the model is flown (ControlSetup)
      /control_setup/{pitch,roll,yaw}_surfaces (K,) str, {pitch,roll,yaw}_gains (K,),
                    engine_grids (E,) int64 grid ids

Body axes: x forward, y starboard, z down. A file with modes and no stiffness
is valid. Every array is written as float64/int64 and read back unchanged, so
`load_model(save_model(m, p))` equals `m` exactly.
"""

import os

import equinox as eqx
import h5py
import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from .._files import MODEL_GROUPS, atomic_path, check_overwrite, decoded
from ._aero import AeroModel, AICTable
from ._controls import ControlSetup
from ._model import Model
from ._modes import Modes
from ._panels import PanelGrid
from ._spline import RigidSpline
from ._stations import Stations
from ._structure import DenseStiffness, ElementStiffness, SparseStiffness, Structure
from ._validate import check_free_free_modes, check_grid_ids, validate_model

FORMAT = "flexjax.model"
FORMAT_VERSION = 1
AXES = "body axes: x forward, y starboard, z down; origin at the body-frame origin"


def _write(group: h5py.Group, name: str, data, dtype=np.float64) -> None:
    group.create_dataset(name, data=np.asarray(data, dtype=dtype))




def save_model(model: Model, path: str | os.PathLike, *, overwrite: bool = False) -> None:
    """Write `model` to an HDF5 file at `path` (see module docs).

    The file is written beside `path` and renamed over it when complete, so
    an interrupted save leaves the previous file. An existing file that holds
    other groups than a model's (results, a sweep) is refused with
    `FileConflictError` unless `overwrite=True`.
    """
    validate_model(model)
    check_overwrite(path, MODEL_GROUPS, overwrite=overwrite, writer="save_model")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        write_model(f, model)


def write_model(f: h5py.Group, model: Model, *, aic: bool = True) -> None:
    """Write `model` into the (empty) group `f` in the layout of the module
    docs: a file's root, or a group of a results file. `aic=False` leaves
    the cached DLM matrices out."""
    s, md = model.structure, model.modes
    f.attrs.update(
        format=FORMAT, format_version=FORMAT_VERSION, name=model.name,
        units="SI", axes=AXES,
    )
    g = f.create_group("structure")
    _write(g, "grid_id", s.grid_id, np.int64)
    for name in ("position", "mass", "mass_offset", "inertia"):
        _write(g, name, getattr(s, name))
    if s.coupled_mass is not None:
        _write(g, "coupled_mass", s.coupled_mass)
    g = f.create_group("modes")
    for name in ("shapes", "frequency_hz", "damping_ratio"):
        _write(g, name, getattr(md, name))
    k = model.stiffness
    if isinstance(k, ElementStiffness):
        g = f.create_group("stiffness")
        g.attrs["kind"] = "elements"
        ids = np.asarray(s.grid_id)
        _write(g, "connectivity", ids[np.asarray(k.connectivity)], np.int64)
        _write(g, "matrices", k.matrices)
        _write(g, "scale", k.scale)
        _write(g, "group", k.group, np.int64)
        g.create_dataset("group_names", data=list(k.group_names), dtype=h5py.string_dtype())
    elif isinstance(k, DenseStiffness):
        g = f.create_group("stiffness")
        g.attrs["kind"] = "dense"
        _write(g, "K_gg", k.K_gg)
    elif isinstance(k, SparseStiffness):
        g = f.create_group("stiffness")
        g.attrs["kind"] = "sparse"
        _write(g, "rows", k.rows, np.int64)
        _write(g, "columns", k.columns, np.int64)
        _write(g, "values", k.values)
    elif k is not None:
        raise TypeError(f"cannot write stiffness of type {type(k).__name__}")
    if model.aero is not None:
        _write_aero(f, model.aero if aic else eqx.tree_at(lambda a: a.aic, model.aero, ()), np.asarray(s.grid_id))
    if model.stations is not None:
        st = f.create_group("stations")
        for name in ("point", "axes", "outboard"):
            _write(st, name, getattr(model.stations, name))
        st.create_dataset("names", data=list(model.stations.names), dtype=h5py.string_dtype())
    if model.control_setup is not None:
        _write_control_setup(f, model.control_setup)


def _write_control_setup(f: h5py.Group, setup: ControlSetup) -> None:
    g = f.create_group("control_setup")
    for command in ("pitch", "roll", "yaw", "trim"):
        pairs = getattr(setup, command)
        g.create_dataset(f"{command}_surfaces", data=[n for n, _ in pairs], dtype=h5py.string_dtype())
        _write(g, f"{command}_gains", [gain for _, gain in pairs])
    _write(g, "engine_grids", list(setup.engine_grids), np.int64)
    if setup.limits_deg:
        g.create_dataset("limit_surfaces", data=[n for n, _, _ in setup.limits_deg], dtype=h5py.string_dtype())
        _write(g, "limits_deg", [[lo, hi] for _, lo, hi in setup.limits_deg])


def _read_control_setup(f: h5py.Group) -> ControlSetup:
    commands = {}
    for command in ("pitch", "roll", "yaw", "trim"):
        if command == "trim" and "control_setup/trim_surfaces" not in f:
            continue
        names = _strings(f, f"control_setup/{command}_surfaces")
        gains = _read(f, f"control_setup/{command}_gains", 1)
        if len(gains) != len(names):
            raise ModelError(f"control_setup/{command}_gains has {len(gains)} entries, "
                             f"control_setup/{command}_surfaces {len(names)}: give one gain per surface")
        commands[command] = tuple(zip(names, gains.tolist()))
    limits = {}
    if "control_setup/limit_surfaces" in f:
        names = _strings(f, "control_setup/limit_surfaces")
        values = _read(f, "control_setup/limits_deg", 2)
        if values.shape != (len(names), 2):
            raise ModelError(f"control_setup/limits_deg has shape {values.shape}, expected ({len(names)}, 2): "
                             "one (min, max) [deg] per name in control_setup/limit_surfaces")
        limits = {n: tuple(v) for n, v in zip(names, values.tolist())}
    return ControlSetup(**commands, engine_grids=_read(f, "control_setup/engine_grids", 1, "i"), limits_deg=limits)


_PANEL_FIELDS = ("corners", "load_point", "control_point", "normal", "area", "chord",
                 "control_panels", "hinge_point", "hinge_axis")


def _write_aero(f: h5py.Group, a, grid_id: np.ndarray) -> None:
    g = f.create_group("aero")
    g.attrs.update(area_m2=a.area_m2, chord_m=a.chord_m, span_m=a.span_m)
    p = g.create_group("panels")
    for name in _PANEL_FIELDS:
        _write(p, name, getattr(a.panels, name))
    _write(p, "surface", a.panels.surface, np.int64)
    if a.panels.downwash is not None:
        _write(p, "downwash", a.panels.downwash)
    for name in ("surface_names", "control_names"):
        p.create_dataset(name, data=list(getattr(a.panels, name)), dtype=h5py.string_dtype())
    sp = g.create_group("spline")
    for which in ("load", "control"):
        spline = getattr(a, which)
        _write(sp, f"{which}_grid", grid_id[np.asarray(spline.grid)], np.int64)
        _write(sp, f"{which}_arm", spline.arm)
    aic = g.create_group("aic")
    for i, table in enumerate(a.aic):
        t = aic.create_group(str(i))
        t.attrs["mach"] = table.mach
        _write(t, "k_per_m", table.k_per_m)
        _write(t, "Q_real", table.Q.real)
        _write(t, "Q_imag", table.Q.imag)


def _strings(f, path):
    if path not in f:
        raise ModelError(f"{path}: dataset missing from {f.file.filename}")
    return decoded(f[path][()])


def _read_aero(f: h5py.Group, grid_id: np.ndarray):
    ndims = {"corners": 3, "control_panels": 2, "area": 1, "chord": 1}
    data = {name: _read(f, f"aero/panels/{name}", ndims.get(name, 2)) for name in _PANEL_FIELDS}
    control_names = _strings(f, "aero/panels/control_names")
    for name in ("control_panels", "hinge_point", "hinge_axis"):
        if data[name].shape[0] != len(control_names):
            raise ModelError(f"aero/panels/{name} has {data[name].shape[0]} rows, aero/panels/control_names "
                             f"{len(control_names)} names: one row per control surface")
    P = data["area"].shape[0]
    for name, shape in {"corners": (P, 4, 3), "load_point": (P, 3), "control_point": (P, 3), "normal": (P, 3),
                        "chord": (P,), "control_panels": (len(control_names), P)}.items():
        _shaped(data[name], f"aero/panels/{name}", shape)
    panels = PanelGrid(
        **{name: jnp.asarray(a) for name, a in data.items()},
        surface=jnp.asarray(_read(f, "aero/panels/surface", 1, "i")),
        surface_names=_strings(f, "aero/panels/surface_names"),
        control_names=control_names,
        downwash=jnp.asarray(_read(f, "aero/panels/downwash", 1)) if "aero/panels/downwash" in f else None,
    )
    lookup = {int(g): i for i, g in enumerate(grid_id)}
    splines = []
    for which in ("load", "control"):
        ids = _read(f, f"aero/spline/{which}_grid", 1, "i")
        unknown = [int(g) for g in ids if int(g) not in lookup]
        if unknown:
            raise ModelError(f"aero/spline/{which}_grid names grid id {unknown[0]}, not in structure/grid_id")
        arm = _read(f, f"aero/spline/{which}_arm", 2)
        if arm.shape != (panels.n_panels, 3) or ids.shape != (panels.n_panels,):
            raise ModelError(f"aero/spline/{which}_*: expected {panels.n_panels} points, one per panel")
        splines.append(RigidSpline(jnp.asarray([lookup[int(g)] for g in ids]), jnp.asarray(arm)))
    tables = []
    for key in sorted(f["aero/aic"].keys(), key=int) if "aero/aic" in f else []:
        path = f"aero/aic/{key}"
        q = _read(f, f"{path}/Q_real", 3) + 1j * _read(f, f"{path}/Q_imag", 3)
        tables.append(AICTable(float(f[path].attrs["mach"]), _read(f, f"{path}/k_per_m", 1), q))
    attrs = f["aero"].attrs
    missing = [k for k in ("area_m2", "chord_m", "span_m") if k not in attrs]
    if missing:
        raise ModelError(f"aero: attribute {missing[0]} missing (the reference area [m^2], chord [m] and span [m] "
                         "of the aerodynamic coefficients)")
    return AeroModel(panels, splines[0], splines[1], float(attrs["area_m2"]), float(attrs["chord_m"]),
                     float(attrs["span_m"]), tuple(tables))


def _read(f: h5py.Group, path: str, ndim: int, kind: str = "f") -> np.ndarray:
    if path not in f:
        raise ModelError(f"{path}: dataset missing from {f.file.filename}")
    d = f[path]
    if not isinstance(d, h5py.Dataset):
        raise ModelError(f"{path}: expected a dataset, found a group")
    if d.ndim != ndim:
        raise ModelError(f"{path} has shape {d.shape}: expected {ndim} dimensions")
    a = d[()]
    if kind == "i" and not np.issubdtype(a.dtype, np.integer):
        raise ModelError(f"{path} has dtype {a.dtype}: expected integers")
    if kind == "f" and not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
        raise ModelError(f"{path} has dtype {a.dtype}: expected real numbers"
                         + (" (complex values: store the real part, or fix the export)"
                            if np.issubdtype(a.dtype, np.complexfloating) else ""))
    return a.astype(np.int64 if kind == "i" else np.float64)


def _shaped(a: np.ndarray, path: str, shape: tuple[int, ...]) -> np.ndarray:
    if a.shape != shape:
        raise ModelError(f"{path} has shape {a.shape}, expected {shape} (sizes from structure/grid_id, "
                         "modes/shapes and aero/panels/area)")
    return a


def load_model(path: str | os.PathLike, group: str = "/", *, free_free: bool = True) -> Model:
    """Read and validate a model written in the flexjax HDF5 format (at the
    file's root, or in `group`, e.g. a sweep file's `sweep/models/0`).

    Raises `ModelError` naming the dataset for a missing dataset, a wrong shape
    or dtype, and every value `validate_model` rejects; naming the file for
    one that is not HDF5, truncated, or not a flexjax model. With
    `free_free` (default) the modes must also be free-free modes of the
    stored mass and stiffness (`check_free_free_modes`): a file whose mode
    rows are in another order than its grids, or whose frequencies belong to
    another stiffness, is refused. `free_free=False` reads other modes on
    purpose (the equations keep every mean-axes term, theory §4).
    """
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise ModelError(f"{path}: no such file") from None
    except OSError as error:
        raise ModelError(f"{path} is not a readable HDF5 file (truncated, or another format?): {error}") from None
    with f:
        if group not in f:
            raise ModelError(f"{path}: no group {group!r} (groups: {', '.join(f.keys())})")
        model = read_model(f[group])
    if free_free:
        try:
            check_free_free_modes(model)
        except ModelError as error:
            raise ModelError(f"{path}: {error} (load_model(..., free_free=False) reads such modes on purpose)"
                             ) from None
    return model


def read_model(f: h5py.Group) -> Model:
    """The model in group `f` of an open file (layout of the module docs)."""
    path = f.file.filename + ("" if f.name == "/" else f":{f.name}")
    fmt = f.attrs.get("format")
    if fmt != FORMAT:
        raise ModelError(f"{path}: attribute format = {fmt!r}, expected {FORMAT!r}")
    version = f.attrs.get("format_version", None)
    if not isinstance(version, (int, np.integer)):
        raise ModelError(f"{path}: attribute format_version = {version!r}, expected an integer "
                         f"(this flexjax writes {FORMAT_VERSION})")
    version = int(version)
    if version > FORMAT_VERSION:
        raise ModelError(
            f"{path}: format_version {version} is newer than this flexjax "
            f"reads ({FORMAT_VERSION}); upgrade flexjax"
        )
    name = str(f.attrs.get("name", ""))
    grid_id = check_grid_ids(_read(f, "structure/grid_id", 1, "i"))
    N = len(grid_id)
    structure = Structure(
        jnp.asarray(grid_id),
        jnp.asarray(_shaped(_read(f, "structure/position", 2), "structure/position", (N, 3))),
        jnp.asarray(_shaped(_read(f, "structure/mass", 1), "structure/mass", (N,))),
        jnp.asarray(_shaped(_read(f, "structure/mass_offset", 2), "structure/mass_offset", (N, 3))),
        jnp.asarray(_shaped(_read(f, "structure/inertia", 3), "structure/inertia", (N, 3, 3))),
        jnp.asarray(_shaped(_read(f, "structure/coupled_mass", 2), "structure/coupled_mass", (6 * N, 6 * N)))
        if "structure/coupled_mass" in f else None,
    )
    shapes = _read(f, "modes/shapes", 3)
    if shapes.shape[:2] != (N, 6):
        raise ModelError(f"modes/shapes has {shapes.shape[0]} grids, structure/grid_id has {N}: the modes "
                         "must be given at every structural grid, in the same order, with 6 DOFs each")
    n = shapes.shape[2]
    modes = Modes(
        jnp.asarray(shapes),
        jnp.asarray(_shaped(_read(f, "modes/frequency_hz", 1), "modes/frequency_hz", (n,))),
        jnp.asarray(_shaped(_read(f, "modes/damping_ratio", 1), "modes/damping_ratio", (n,))),
    )
    stiffness = None
    if "stiffness" in f:
        kind = f["stiffness"].attrs.get("kind")
        if kind == "elements":
            ids = _read(f, "stiffness/connectivity", 2, "i")
            lookup = {int(g): i for i, g in enumerate(grid_id)}
            unknown = [int(g) for g in ids.ravel() if int(g) not in lookup]
            if unknown:
                raise ModelError(
                    f"stiffness/connectivity names grid id {unknown[0]}, which "
                    "is not in structure/grid_id"
                )
            conn = np.vectorize(lookup.__getitem__, otypes=[np.int64])(ids)
            if "stiffness/group_names" not in f:
                raise ModelError("stiffness/group_names: dataset missing")
            names = tuple(
                x.decode() if isinstance(x, bytes) else str(x)
                for x in f["stiffness/group_names"][()]
            )
            stiffness = ElementStiffness(
                jnp.asarray(conn.reshape(ids.shape)),
                jnp.asarray(_read(f, "stiffness/matrices", 3)),
                jnp.asarray(_read(f, "stiffness/scale", 1)),
                jnp.asarray(_read(f, "stiffness/group", 1, "i")),
                names,
            )
        elif kind == "dense":
            stiffness = DenseStiffness(jnp.asarray(_read(f, "stiffness/K_gg", 2)))
        elif kind == "sparse":
            rows, columns = (_read(f, f"stiffness/{name}", 1, "i") for name in ("rows", "columns"))
            values = _read(f, "stiffness/values", 1)
            if not rows.shape == columns.shape == values.shape:
                raise ModelError(f"stiffness/rows, columns and values have lengths {len(rows)}, {len(columns)}, "
                                 f"{len(values)}: one entry each")
            stiffness = SparseStiffness(jnp.asarray(rows), jnp.asarray(columns), jnp.asarray(values), 6 * len(grid_id))
        else:
            raise ModelError(
                f"stiffness: attribute kind = {kind!r}, expected 'elements', 'dense' or 'sparse'"
            )
    aero = _read_aero(f, grid_id) if "aero" in f else None
    stations = None
    if "stations" in f:
        outboard = _read(f, "stations/outboard", 2)
        if outboard.shape[1] != len(grid_id):
            raise ModelError(
                f"stations/outboard has {outboard.shape[1]} columns, structure/grid_id has {len(grid_id)}"
            )
        stations = Stations(jnp.asarray(_read(f, "stations/point", 2)), jnp.asarray(_read(f, "stations/axes", 3)),
                            jnp.asarray(outboard), _strings(f, "stations/names"))
    control_setup = _read_control_setup(f) if "control_setup" in f else None
    # Building the model checks its values (validate_model).
    return Model(structure, modes, stiffness, name, aero=aero, stations=stations, control_setup=control_setup)
