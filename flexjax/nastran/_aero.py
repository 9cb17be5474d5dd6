"""Aerodynamic boxes, control surfaces, splines and downwash from the deck.

Boxes. Each `CAERO1` is divided as Nastran divides it: `NSPAN`/`NCHORD`
equal divisions or the fractions of the `AEFACT`s named by `LSPAN`/`LCHORD`;
chords are along the x axis of basic (the aerodynamic system, `ACSID = 0`).
Box ids run from the card's `EID`, chordwise first; cards are taken in
ascending `EID`, so the panels are in Nastran's j-set order. The box corners
keep Nastran's sense (`P1 -> P4` is flexjax's "left to right"), so each
panel's normal is Nastran's box normal and a `W2GJ` downwash means here
what it means there. `PAERO1` is not needed.

Control surfaces. An `AESURF` is the boxes of its `AELIST`, hinged about
the y axis of its `CID1` system (through its origin); a positive
deflection is a positive rotation about that axis, as in Nastran (trailing
edge down for a hinge along +y). A second half (`CID2`/`ALID2`) is a second
flexjax surface named `<LABEL>_2`.

Surfaces. Each CAERO1 is a surface named `caero1_<EID>`, unless the deck's
`$flexjax` line groups cards into named surfaces (as `write_nastran` does).

Spline. Each box hangs on one structural grid through a rigid arm (see
`flexjax.aero`): the nearest grid to the box centre among the grids of the
spline card (`SPLINE1/2/4/5` field `SETG`) that covers the box, or among
all grids where no spline covers it. A grid that an RBE2 makes dependent is
replaced by its independent grid (the same rigid motion, a longer arm);
RBE3 reference grids are not candidates. Ties (coincident grids) go to the
lowest grid id, the same for every box, so both wings' root boxes on a
shared root grid hang on that one grid. This is a rigid-arm
approximation of Nastran's surface and beam splines; it transfers forces
and moments exactly.
"""

import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from .._model._aero import AeroModel
from .._model._panels import panels_from_corners
from .._model._spline import RigidSpline
from ._deck import BASIC_TO_BODY, coordinate_axes, set1_ids, to_basic
from ._reduce import carriers


def _divisions(deck, caero, n_field: str, l_field: str) -> np.ndarray:
    n, aefact = getattr(caero, n_field), getattr(caero, l_field)
    if n and n > 0:
        return np.linspace(0.0, 1.0, int(n) + 1)
    if not aefact or aefact not in deck.aefacts:
        raise ModelError(f"CAERO1 {caero.eid} field {l_field.upper()}: AEFACT {aefact} is not in the deck "
                         f"(and {n_field.upper()} is not > 0)")
    d = np.asarray(deck.aefacts[aefact].fractions, float)
    if d.size < 2 or np.any(np.diff(d) <= 0) or abs(d[0]) > 1e-12 or abs(d[-1] - 1) > 1e-12:
        raise ModelError(f"AEFACT {aefact} (CAERO1 {caero.eid} field {l_field.upper()}): divisions must rise "
                         f"from 0.0 to 1.0, got {d.tolist()}")
    return d


def boxes(deck) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Box ids `(P,)`, corners in basic `(P, 4, 3)` and the CAERO1 row of
    each box, over all `CAERO1` in ascending id."""
    ids, corners, owner = [], [], []
    cards = [c for _, c in sorted(deck.caeros.items()) if c.type == "CAERO1"]
    other = sorted({c.type for c in deck.caeros.values()} - {"CAERO1"})
    if other:
        raise ModelError(f"{other[0]} cards: flexjax reads CAERO1 lifting surfaces only")
    for k, c in enumerate(cards):
        what = f"CAERO1 {c.eid}"
        p1 = to_basic(deck, c.cp, c.p1, f"{what} field CP")
        p4 = to_basic(deck, c.cp, c.p4, f"{what} field CP")
        for field, value in (("X12", c.x12), ("X43", c.x43)):
            if not float(value) > 0:
                raise ModelError(f"{what} field {field} = {value:g}: the chord must be positive (a card written from its "
                                 "trailing edge, which Nastran refuses too: give the leading-edge points P1, P4 and "
                                 "positive chords)")
        if not np.linalg.norm((p4 - p1)[1:]) > 0:
            raise ModelError(f"{what}: P1 and P4 coincide across the flow (span 0): the card has no area")
        span = _divisions(deck, c, "nspan", "lspan")
        chord = _divisions(deck, c, "nchord", "lchord")
        s, x = np.meshgrid(span, chord, indexing="ij")
        le = p1[None, None] + s[..., None] * (p4 - p1)[None, None]
        length = c.x12 + s * (c.x43 - c.x12)
        pts = le + (x * length)[..., None] * np.array([1.0, 0.0, 0.0])  # (S+1, C+1, 3)
        quad = np.stack([pts[:-1, :-1], pts[:-1, 1:], pts[1:, 1:], pts[1:, :-1]], axis=2)
        n = quad.shape[0] * quad.shape[1]
        corners.append(quad.reshape(n, 4, 3))
        ids.append(c.eid + np.arange(n))
        owner.append(np.full(n, k))
    if not cards:
        return np.zeros(0, np.int64), np.zeros((0, 4, 3)), np.zeros(0, np.int64)
    return np.concatenate(ids), np.concatenate(corners), np.concatenate(owner)


def _aelist_rows(deck, alid, box_row, what) -> np.ndarray:
    if alid not in deck.aelists:
        raise ModelError(f"{what}: AELIST {alid} is not in the deck")
    rows = []
    for b in deck.aelists[alid].elements:
        if int(b) not in box_row:
            raise ModelError(f"AELIST {alid} ({what}): box {b} is not a box of any CAERO1")
        rows.append(box_row[int(b)])
    return np.array(rows, dtype=np.int64)


def controls(deck, box_ids, shift, names: dict):
    """`(masks (C, P), hinge_point (C, 3), hinge_axis (C, 3), names)` in
    body axes (shifted by `shift`) from the AESURF cards."""
    box_row = {int(b): i for i, b in enumerate(box_ids)}
    masks, points, axes, labels = [], [], [], []
    for sid, a in sorted(deck.aesurf.items()):
        halves = [(a.cid1, a.aelist_id1, a.label)]
        if a.aelist_id2:
            halves.append((a.cid2, a.aelist_id2, f"{a.label}_2"))
        for k, (cid, alid, label) in enumerate(halves, start=1):
            what = f"AESURF {sid} field ALID{k}"
            rows = _aelist_rows(deck, alid, box_row, what)
            origin, R = coordinate_axes(deck, cid, f"AESURF {sid} field CID{k}")
            mask = np.zeros(len(box_ids))
            mask[rows] = 1.0
            masks.append(mask)
            points.append(BASIC_TO_BODY @ origin + shift)
            axes.append(BASIC_TO_BODY @ R[:, 1])
            labels.append(names.get(f"AESURF {label}", label))
    return (np.array(masks).reshape(-1, len(box_ids)), np.array(points).reshape(-1, 3),
            np.array(axes).reshape(-1, 3), tuple(labels))


def downwash(deck, n_boxes: int, source) -> np.ndarray | None:
    """The per-box downwash [rad]: an array, the name of a DMI (column 1),
    None (a `W2GJ` DMI is used if the deck has one) or False (none)."""
    if source is False:
        return None
    if source is None:
        source = "W2GJ" if "W2GJ" in deck.dmi else None
        if source is None:
            return None
    if not isinstance(source, str):
        w = np.asarray(source, float)
        if w.shape != (n_boxes,):
            raise ModelError(f"downwash has shape {w.shape}, expected ({n_boxes},): one value [rad] per box")
        return w
    if source not in deck.dmi:
        raise ModelError(f"downwash = {source!r}: DMI {source} is not in the deck")
    d = deck.dmi[source]
    if int(d.nrows) != n_boxes:
        raise ModelError(f"DMI {source} field M = {d.nrows} rows, but the CAERO1 cards have {n_boxes} boxes")
    w = np.zeros(n_boxes)
    cols = np.asarray(d.GCj).reshape(-1)
    np.add.at(w, np.asarray(d.GCi).reshape(-1)[cols == 1] - 1, np.asarray(d.Real, float)[cols == 1])
    return w


def spline_rows(deck, box_ids, centres_basic, grid_ids, position_basic, dependents, model_rows):
    """Row (into the model grids, `model_rows` of the deck's) of the grid
    carrying each box: the nearest grid of its spline's set, or the grid
    that carries that one (`_reduce.carriers`)."""
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    carrier = carriers(grid_ids, dependents, model_rows)
    box_row = {int(b): i for i, b in enumerate(box_ids)}
    spline_of = np.full(len(box_ids), -1)  # the spline (index into `sets`) carrying each box; -1: all grids
    sets = []
    for eid, s in sorted(deck.splines.items()):
        what = f"{s.type} {eid}"
        if s.type in ("SPLINE1", "SPLINE2"):
            covered = [box_row.get(b) for b in range(int(s.box1), int(s.box2) + 1)]
            if any(c is None for c in covered):
                raise ModelError(f"{what} fields BOX1, BOX2 = {s.box1}, {s.box2}: boxes not in CAERO1 {s.caero}")
        elif s.type in ("SPLINE4", "SPLINE5"):
            covered = list(_aelist_rows(deck, s.aelist, box_row, f"{what} field AELIST"))
        else:
            raise ModelError(f"{what}: spline type not supported (SPLINE1, 2, 4, 5 are)")
        grids = set1_ids(deck, s.setg, f"{what} field SETG")
        unknown = [g for g in grids if g not in row]
        if unknown:
            raise ModelError(f"SET1 {s.setg} ({what} field SETG): grid {unknown[0]} is not a GRID of the deck")
        spline_of[covered] = len(sets)
        sets.append(grids)
    usable = [int(g) for g, c in zip(grid_ids, carrier) if c >= 0]  # not an RBE3's reference grid
    usable_set = set(usable)
    owner = np.empty(len(box_ids), dtype=np.int64)
    for key in np.unique(spline_of):
        sel = np.flatnonzero(spline_of == key)
        grids = sorted(usable if key < 0 else [g for g in sets[key] if g in usable_set])
        if not grids:
            raise ModelError(f"boxes {box_ids[sel[:3]].tolist()}...: their spline has no grid to hang on")
        rows = np.array([row[g] for g in grids])
        d = np.sum((centres_basic[sel, None, :] - position_basic[None, rows, :]) ** 2, axis=2)
        nearest = np.asarray(grids)[np.argmin(d, axis=1)]  # first minimum: lowest grid id
        owner[sel] = carrier[[row[int(g)] for g in nearest]]
    return owner


def aero_model(deck, grid_ids, position_basic, dependents, model_rows, shift, names, downwash_source,
               reference_chord_m=None):
    """The `AeroModel` of the deck's CAERO1 boxes in body axes (shifted by
    `shift` [m], the c.g. centring), or None without CAERO1 cards."""
    box_ids, corners_basic, owner = boxes(deck)
    if box_ids.size == 0:
        return None, box_ids
    corners = corners_basic @ BASIC_TO_BODY + shift
    masks, hinge_point, hinge_axis, control_names = controls(deck, box_ids, shift, names)
    caero_ids = sorted(c for c, card in deck.caeros.items() if card.type == "CAERO1")
    grouped = {e: name for name, runs in names.get("surfaces", {}).items() for a, b in runs for e in range(a, b + 1)}
    card_names = [grouped.get(e, f"caero1_{e}") for e in caero_ids]
    surface_names = tuple(dict.fromkeys(card_names))
    surface = np.array([surface_names.index(n) for n in card_names])[owner]
    panels = panels_from_corners(corners, surface, surface_names, masks, hinge_point, hinge_axis, control_names,
                                 downwash(deck, len(box_ids), downwash_source))
    centres = corners_basic.mean(axis=1)
    grid_rows = spline_rows(deck, box_ids, centres, grid_ids, position_basic, dependents, model_rows)
    n_pos = position_basic[model_rows] @ BASIC_TO_BODY + shift
    load = RigidSpline(jnp.asarray(grid_rows), jnp.asarray(np.asarray(panels.load_point) - n_pos[grid_rows]))
    control = RigidSpline(jnp.asarray(grid_rows), jnp.asarray(np.asarray(panels.control_point) - n_pos[grid_rows]))
    area, chord, span = _reference(deck, panels, reference_chord_m)
    return AeroModel(panels, load, control, area_m2=area, chord_m=chord, span_m=span), box_ids


def _reference(deck, panels, reference_chord_m=None) -> tuple[float, float, float]:
    """Reference area, chord and span [m^2, m, m]: the AEROS card; without
    one the chord must be given (`reference_chord_m`: the RFA's reduced
    frequencies and the coefficients are relative to it, and the boxes do
    not say it), and area and span are the horizontal boxes'."""
    if deck.aeros is not None and deck.aeros.cref and deck.aeros.bref and deck.aeros.sref:
        if reference_chord_m is not None:
            raise ModelError(f"reference_chord_m = {reference_chord_m}: the deck's AEROS gives the reference chord "
                             f"({float(deck.aeros.cref):g}); leave reference_chord_m out")
        return float(deck.aeros.sref), float(deck.aeros.cref), float(deck.aeros.bref)
    if reference_chord_m is None:
        raise ModelError("the deck has no AEROS card (reference chord, span and area): add one, or pass "
                         "read_nastran(..., reference_chord_m=...): the RFA's reduced frequencies and the "
                         "aerodynamic coefficients are relative to it")
    if not float(reference_chord_m) > 0:
        raise ModelError(f"reference_chord_m = {reference_chord_m}: a positive length [m]")
    area = np.asarray(panels.area)
    flat = np.abs(np.asarray(panels.normal)[:, 2]) > 0.5
    y = np.asarray(panels.corners)[flat][..., 1]
    s = float(area[flat].sum()) if flat.any() else float(area.sum())
    b = float(y.max() - y.min()) if flat.any() else 1.0
    return s, float(reference_chord_m), b
