"""Reading a Nastran bulk-data deck: one file, several files, `INCLUDE`s.

pyNastran parses the cards (its free, small and large field readers handle
Nastran's compact reals such as `-5.97-18`); flexjax only cross-references the
coordinate systems and the grids, because decks split for other tools
often miss cards that Nastran's own cross-reference wants (`PAERO1`, the
structural elements) and that a loads model does not need. Every other
reference is resolved here, with errors that name the card, its id and the
field.

Axes: Nastran's basic system (x aft, y right, z up) becomes flexjax's body
axes (x forward, y starboard, z down) by the half turn about y,
`x_body = C x_basic`, `C = diag(-1, 1, -1)`; `C` is its own inverse and a
proper rotation, so it turns rotations (axial vectors) like translations.
"""

import contextlib
import io
import json
import os
from pathlib import Path

import numpy as np

from .._errors import ModelError
from ._source import check_parse_errors, deck_text, safe_reader

BASIC_TO_BODY = np.diag([-1.0, 1.0, -1.0])
# Cards flexjax cannot do without: one that does not parse is an error. Any other card that does not parse
# is left out with a warning (the mass cards too, unless the mass comes from them: `read_nastran`).
STRICT_CARDS = frozenset({"GRID", "CORD1R", "CORD2R", "CORD1C", "CORD2C", "CORD1S", "CORD2S", "RBE2", "RBE3",
                          "CAERO1", "AEFACT", "AESURF", "AELIST", "SPLINE1", "SPLINE2", "SPLINE4", "SPLINE5", "SET1",
                          "AECOMP", "MONPNT1", "AEROS", "DMI"})
MASS_CARDS = frozenset({"CONM2", "CONM1", "CMASS2"})
METADATA_PREFIX = "$flexjax "


def _files(bdf) -> list[Path]:
    files = [bdf] if isinstance(bdf, (str, os.PathLike)) else list(bdf)
    if not files:
        raise ValueError("read_nastran: no bulk-data file given")
    paths = [Path(f).expanduser().resolve() for f in files]
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"Nastran deck {p} does not exist")
    return paths


def read_deck(bdf):
    """Parse the deck `bdf` (a path, or a list of paths whose bulk data are
    read as one deck) with pyNastran and cross-reference grids and
    coordinate systems. A single file may hold executive and case control
    (`BEGIN BULK`); files of a list hold bulk data only."""
    paths = _files(bdf)
    model = safe_reader()
    # The text of every file, INCLUDEs in line, pyNastran's directives dropped: pyNastran opens no file itself.
    origins: dict = {}
    text = deck_text(paths, origins)
    bulk_only = len(paths) > 1 or "BEGIN BULK" not in text.upper()
    printed = io.StringIO()  # pyNastran prints each card it cannot parse, with its fields
    try:
        with contextlib.redirect_stdout(printed):
            model.read_bdf(io.StringIO(text), punch=bulk_only, validate=False, xref=False)
    except (SyntaxError, RuntimeError, KeyError, ValueError) as e:
        raise ModelError(f"Nastran deck {', '.join(map(str, paths))}: pyNastran could not parse it: {e}") from e
    model.flexjax_dropped = check_parse_errors(model, origins, STRICT_CARDS, printed.getvalue())
    for gid, node in model.nodes.items():
        for field in ("cp", "cd"):
            cid = getattr(node, field)
            if cid not in (0, -1, None) and cid not in model.coords:
                raise ModelError(f"GRID {gid} field {field.upper()} = {cid}: coordinate system {cid} is not in the deck")
    try:
        model.cross_reference(xref_elements=False, xref_properties=False, xref_masses=False, xref_materials=False,
                              xref_loads=False, xref_constraints=False, xref_aero=False, xref_sets=False,
                              xref_optimization=False)
    except (KeyError, RuntimeError) as e:
        raise ModelError(f"Nastran deck: coordinate systems do not resolve: {e}") from e
    return model, metadata(paths)


def metadata(paths) -> dict:
    """flexjax's own comment lines (`$flexjax {json}`), merged: names longer
    than Nastran's 8 characters, the control setup, the model name."""
    out: dict = {}
    for p in paths:
        for line in Path(p).read_text(errors="replace").splitlines():
            if line.startswith(METADATA_PREFIX):
                out.update(json.loads(line[len(METADATA_PREFIX):]))
    return out


def coordinate_axes(model, cid: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Origin (3,) and axes `R (3, 3)` (columns: the system's x, y, z in
    basic) of rectangular system `cid`; 0 is basic."""
    if cid in (0, None):
        return np.zeros(3), np.eye(3)
    if cid not in model.coords:
        raise ModelError(f"{what}: coordinate system {cid} is not in the deck")
    coord = model.coords[cid]
    if coord.Type != "R":
        raise ModelError(f"{what}: coordinate system {cid} is {coord.type}; flexjax reads rectangular systems "
                         "(CORD1R, CORD2R) for output and mass axes")
    return np.asarray(coord.origin, float), np.asarray(coord.beta(), float).T


def to_basic(model, cid: int, xyz, what: str) -> np.ndarray:
    """Point `xyz` given in system `cid` in basic coordinates."""
    if cid in (0, None):
        return np.asarray(xyz, float)
    if cid not in model.coords:
        raise ModelError(f"{what}: coordinate system {cid} is not in the deck")
    return np.asarray(model.coords[cid].transform_node_to_global(np.asarray(xyz, float)), float)


def grid_table(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid ids (G,) ascending (the g-set order), positions in basic (G, 3)
    and the axes of their displacement systems `R_cd (G, 3, 3)`."""
    if model.spoints or model.epoints:
        raise ModelError("SPOINT/EPOINT cards: scalar points are not supported; flexjax models have 6 DOFs per grid")
    ids = np.array(sorted(model.nodes), dtype=np.int64)
    if ids.size == 0:
        raise ModelError("Nastran deck: no GRID cards")
    pos = np.array([model.nodes[int(g)].get_position() for g in ids], float)
    axes = np.array([coordinate_axes(model, model.nodes[int(g)].cd, f"GRID {g} field CD")[1] for g in ids])
    return ids, pos, axes


def set1_ids(model, sid: int, what: str) -> list[int]:
    """The ids of `SET1 sid` (THRU expanded by pyNastran)."""
    if sid not in model.sets:
        raise ModelError(f"{what}: SET1 {sid} is not in the deck")
    return [int(i) for i in model.sets[sid].ids]
