"""`write_nastran`: a flexjax `Model` as a Nastran deck plus its matrices.

The deck is bulk data in large field (15 significant digits), in basic
axes: `GRID`, `CONM2`, one `CAERO1` per panel (one box, so any panel
layout is exact) with `PAERO1`, a `SPLINE1` and `SET1` per box naming the
grid that carries it, `AESURF`/`AELIST`/`CORD2R` per control surface,
`MONPNT1`/`AECOMP`/`SET1`/`CORD2R` per station, `AEROS`, and the camber
and twist as `DMI W2GJ`. Names longer than Nastran's 8 characters, the
surfaces' grouping of the boxes, the control setup and the model name go
into one `$flexjax {json}` comment line, which Nastran ignores and
`read_nastran` reads. `KGG` and `MGG` (g-set, basic) go into an MSC HDF5
matrix file (exact) or DMIG punch cards.
"""

import json
import os
from pathlib import Path

import numpy as np

from .._errors import FileConflictError, ModelError
from .._files import atomic_path, written_file
from .._model._model import Model
from .._model._modes import unconnected_dofs
from .._model._structure import sparse_mass_matrix
from ._compat import pynastran
from ._deck import BASIC_TO_BODY, METADATA_PREFIX
from ._matrices import write_dmig, write_h5
from ._reduce import to_body

C = BASIC_TO_BODY
CAERO_BASE = 1_000_001
SPLINE_BASE = 2_000_001
SET_BASE = 3_000_001
CORD_BASE = 100


def card(fields) -> str:
    return pynastran("bdf.field_writer_16").print_card_16(list(fields))


def axes_with_y(y_axis, x_hint=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Axes `R (3, 3)` (columns x, y, z) with the given y axis and x as close
    to `x_hint` as orthogonality allows."""
    y = np.asarray(y_axis, float) / np.linalg.norm(y_axis)
    x = np.asarray(x_hint, float) - np.dot(x_hint, y) * y
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - y[2] * y
    x /= np.linalg.norm(x)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def monpnt1(name: str, label: str, point, *, cp: int = 0, cd: int = 0) -> str:
    """MONPNT1 `name` on the AECOMP of the same name, all six components,
    at `point` (X, Y, Z in CP), in the axes of CD. Small field: Nastran
    defines no large-field MONPNT1."""
    print_float_8 = pynastran("bdf.field_writer_8").print_float_8
    return (f"MONPNT1 {name:<8s}{label[:56]}\n        123456  {name:<8s}{cp:>8d}"
            + "".join(print_float_8(float(v)) for v in point) + f"{cd:>8d}\n")


def cord2r(cid, origin, R) -> str:
    """CORD2R `cid` with `origin` and axes `R` (columns x, y, z), in basic."""
    origin = np.asarray(origin, float)
    return card(["CORD2R", cid, 0, *map(float, origin), *map(float, origin + R[:, 2]), *map(float, origin + R[:, 0])])


def conm2(eid, grid, mass, offset, inertia) -> str:
    """CONM2 in basic: `offset (3,)` [m] and `inertia (3, 3)` about the c.g.
    [kg m^2], with Nastran's signs of the products of inertia."""
    J = np.asarray(inertia, float)
    return card(["CONM2", eid, int(grid), 0, float(mass), *map(float, offset), None, float(J[0, 0]),
                 float(-J[1, 0]), float(J[1, 1]), float(-J[2, 0]), float(-J[2, 1]), float(J[2, 2])])


def write_nastran(model: Model, path: str | os.PathLike, *, matrices: str = "h5") -> tuple[Path, Path]:
    """Write `model` as a bulk-data deck `path` and its matrices next to it
    (`.h5`, MSC Nastran's HDF5 matrix layout, for `matrices="h5"`, or
    `.pch` DMIG cards for `"dmig"`); returns `(deck, matrices)`.
    `read_nastran(deck, matrices=...)` reads it back to the same model
    (grids, masses, stiffness, panels, controls, splines, stations,
    downwash, control setup; modes recomputed)."""
    path = Path(path)
    if matrices not in ("h5", "dmig"):
        raise ValueError(f"matrices = {matrices!r}: must be 'h5' or 'dmig'")
    out = path.with_suffix(".h5" if matrices == "h5" else ".pch")
    if out == path:
        raise FileConflictError(f"write_nastran: the deck {path} would be its own matrix file; name the deck .bdf")
    if path.exists() and path.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n":
        raise FileConflictError(f"write_nastran: {path} is an HDF5 file (a model, results or a sweep), not a deck; "
                                "it is left as it is: write the deck to another name (e.g. model.bdf)")
    for file in (path, out):
        written_file(file)  # a read-only deck or matrix file refused before either is written
    if model.stiffness is None:
        raise ValueError("write_nastran: the model has no stiffness (modes only); Nastran needs KGG")
    s = model.structure
    ids = np.asarray(s.grid_id)
    names: dict[str, str] = {}
    lines = []
    pos = np.asarray(s.position) @ C  # basic = C body
    for g, x in zip(ids, pos):
        lines.append(card(["GRID", int(g), None, *map(float, x)]))
    mass, offset, inertia = (np.asarray(a) for a in (s.mass, s.mass_offset, s.inertia))
    for i, g in enumerate(ids):
        if mass[i] == 0 and not inertia[i].any():
            continue
        lines.append(conm2(i + 1, g, mass[i], C @ offset[i], C @ inertia[i] @ C))
    if model.aero is not None:
        lines += _aero_cards(model, ids, names)
    if model.stations is not None:
        lines += _station_cards(model, ids, names)
    meta = {"name": model.name, "names": names}
    if model.control_setup is not None:
        cs = model.control_setup
        meta["control_setup"] = {"pitch": [list(p) for p in cs.pitch], "roll": [list(p) for p in cs.roll],
                                 "yaw": [list(p) for p in cs.yaw], "engine_grids": list(cs.engine_grids),
                                 "trim": [list(p) for p in cs.trim],
                                 "limits_deg": {n: [lo, hi] for n, lo, hi in cs.limits_deg}}
    header = [f"$ flexjax model {model.name!r}: bulk data in basic axes (x aft, z up), SI units\n",
              METADATA_PREFIX + json.dumps(meta) + "\n"]
    K = model.stiffness.to_scipy(model.n_grids)
    loose = np.unique(unconnected_dofs(K) // 6)  # what read_nastran would refuse as unconnected
    if loose.size:
        raise ModelError(f"write_nastran: grids {ids[loose][:6].tolist()} have no stiffness: the model moves them "
                         "by its modes alone (the rigid-element grids read_nastran keeps for a station, "
                         "station_grids='set'), and a deck without their rigid elements would leave them loose; "
                         "write the original deck's rigid elements, or read it with station_grids='cluster'")
    mats = {"KGG": to_body(K), "MGG": to_body(sparse_mass_matrix(s))}
    if matrices == "h5":
        write_h5(out, mats)
    else:
        write_dmig(out, mats, ids)
    with atomic_path(path) as partial:  # the deck last, whole or not at all
        partial.write_text("".join(header + lines))
    return path, out


def _aero_cards(model, ids, names) -> list[str]:
    a = model.aero
    p = a.panels
    corners = np.asarray(p.corners) @ C
    surface = np.asarray(p.surface)
    lines = [card(["PAERO1", 1]), card(["AEROS", 0, 0, a.chord_m, a.span_m, a.area_m2])]
    if a.load.grid.shape != a.control.grid.shape or np.any(np.asarray(a.load.grid) != np.asarray(a.control.grid)):
        raise ValueError("write_nastran: the load and control points of a panel hang on different grids; "
                         "a Nastran spline carries a box on one set of grids")
    carrier = np.asarray(a.load.grid)
    for k, c in enumerate(corners):
        eid = CAERO_BASE + k
        chord12, chord43 = c[1] - c[0], c[2] - c[3]
        if np.abs(chord12[1:]).max() > 1e-9 * np.abs(chord12).max() or np.abs(chord43[1:]).max() > 1e-9 * np.abs(chord43).max():
            raise ValueError(f"write_nastran: panel {k}: its side edges are not along x, so no CAERO1 box")
        lines.append(card(["CAERO1", eid, 1, 0, 1, 1, None, None, 1, *map(float, c[0]), float(chord12[0]),
                            *map(float, c[3]), float(chord43[0])]))
        lines.append(card(["SPLINE1", SPLINE_BASE + k, eid, eid, eid, SET_BASE + k]))
        lines.append(card(["SET1", SET_BASE + k, int(ids[carrier[k]])]))
    names["surfaces"] = {name: _runs(CAERO_BASE + np.flatnonzero(surface == i)) for i, name in enumerate(p.surface_names)}
    masks = np.asarray(p.control_panels)
    for c, label in enumerate(p.control_names):
        short = f"CS{c + 1}"
        names[f"AESURF {short}"] = label
        cid = CORD_BASE + c
        lines.append(cord2r(cid, C @ np.asarray(p.hinge_point[c]), axes_with_y(C @ np.asarray(p.hinge_axis[c]))))
        boxes = [CAERO_BASE + int(k) for k in np.flatnonzero(masks[c])]
        lines.append(card(["AELIST", 10_000 + c, *boxes]))
        lines.append(card(["AESURF", 10_000 + c, short, cid, 10_000 + c]))
    if p.downwash is not None:
        w = np.asarray(p.downwash)
        lines.append(card(["DMI", "W2GJ", 0, 2, 2, 0, None, w.size, 1]))
        lines.append(card(["DMI", "W2GJ", 1, 1, *map(float, w)]))
    return lines


def _runs(ids) -> list[list[int]]:
    """Consecutive ids as `[first, last]` runs."""
    out = []
    for i in map(int, ids):
        if out and out[-1][1] == i - 1:
            out[-1][1] = i
        else:
            out.append([i, i])
    return out


def _station_cards(model, ids, names) -> list[str]:
    st = model.stations
    lines = []
    base = CORD_BASE + (0 if model.aero is None else model.aero.panels.n_controls)
    for k, label in enumerate(st.names):
        short = f"M{k + 1}"
        names[f"MONPNT1 {short}"] = label
        cid = base + k
        axes = np.asarray(st.axes[k])  # rows: station axes in body
        R = C @ axes.T  # columns: station axes in basic
        origin = C @ np.asarray(st.point[k])
        lines.append(cord2r(cid, origin, R))
        grids = [int(g) for g in ids[np.asarray(st.outboard[k]) > 0]]
        lines.append(card(["SET1", 4_000_001 + k, *grids]))
        lines.append(card(["AECOMP", short, "SET1", 4_000_001 + k]))
        # MONPNT1 is small field only: the point is the origin of its own
        # system, written in large field, so it loses no digits.
        lines.append(monpnt1(short, label, (0.0, 0.0, 0.0), cp=cid, cd=cid))
    return lines
