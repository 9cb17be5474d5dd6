"""An example loads deck in Nastran's form: the generic transport as a loads
department would hand it over.

`write_example_deck(directory)` writes the generic transport's stick model
(with twice the grids) the way real loads decks look, so that the import
path (`flexjax.read_nastran`) can be shown and tested end to end without a
proprietary deck:

- bulk data in four files without executive or case control: `grids.bdf`
  (GRID, CORD2R), `mass.bdf` (CONM2, RBE2), `aero.bdf` (AEROS, PAERO1,
  CAERO1, AEFACT, AESURF, AELIST, SPLINE1, SET1, DMI W2GJ) and
  `monitors.bdf` (MONPNT1, AECOMP, SET1);
- the wing, HTP and VTP masses as pairs of point masses without rotary
  inertia on front- and rear-spar grids that RBE2s tie to the beam grids
  (the beam grids themselves carry no mass); fuselage and engine masses as
  CONM2 with inertia;
- the wing beam grids' displacements in wing-aligned systems (GRID CD), so
  the matrices are not in basic;
- the aerodynamic boxes as CAERO1 cards split at the control-surface edges,
  with non-uniform chordwise divisions (AEFACT) whose hinge line is a box
  edge; the wing's camber and washout as a W2GJ downwash;
- monitoring points at every wing element, pylon and tail root, the wing
  ones in wing axes;
- KGG, MGG and GM (g-set, in the grids' CD systems) in an MSC Nastran HDF5
  matrix file, as a SOL 103 run writes them.

It is an example, not the transport: the two-point masses have no roll
inertia about the spar line, so its modes differ a little, and its
aerodynamics are the wing and tails only (no fuselage plate, elevators
without the all-moving stabiliser, its own W2GJ camber).
"""

import json
from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .._model._controls import ControlSetup
from .._model._structure import mass_matrix
from ..nastran._compat import pynastran
from ..nastran._deck import BASIC_TO_BODY as C
from ..nastran._matrices import write_h5
from ..nastran._reduce import block_rotation, skew
from ..nastran._write import axes_with_y, card, conm2, cord2r, monpnt1
from ._transport import (
    DESIGN_SPEEDS,
    ENGINE_GRIDS,
    MAX_OPERATING_ALTITUDE_M,
    TRANSPORT_CL_MAX,
    TRANSPORT_LIFT_SLOPE,
    WEIGHTS_KG,
    _generic_transport,
)

CONTROL_SETUP = ControlSetup(
    pitch=("ELEVR", "ELEVL"),
    roll={"AILIR": -1.0, "AILOR": -1.0, "AILIL": 1.0, "AILOL": 1.0},
    yaw=("RUDDER",),
    engine_grids=ENGINE_GRIDS,
)
_LABELS = {"aileron_inboard_right": "AILIR", "aileron_outboard_right": "AILOR", "aileron_inboard_left": "AILIL",
           "aileron_outboard_left": "AILOL", "elevator_right": "ELEVR", "elevator_left": "ELEVL", "rudder": "RUDDER"}
# Boxes per surface: spanwise strips and chordwise boxes ahead of / aft of the hinge line.
_BOXES = {"fine": {"wing": (36, 7, 3), "htp": (12, 5, 3), "vtp": (12, 5, 3)},
          "coarse": {"wing": (10, 3, 1), "htp": (4, 2, 1), "vtp": (4, 2, 1)}}


@dataclass(frozen=True)
class ExampleDeck:
    """Where `write_example_deck` put the deck: `bulk` (the four bulk-data
    files), `matrices` (the HDF5 matrix file), the `control_setup` that
    names its AESURF labels, and `aircraft`, its aircraft file for a
    campaign (docs/aircraft.md)."""

    bulk: tuple[Path, ...]
    matrices: Path
    control_setup: ControlSetup
    aircraft: Path | None = None


def _surface_planforms(panels):
    """Per surface: left/right leading-edge points and chords (basic) and
    the strips' span fractions, recovered from the transport's panels."""
    corners = np.asarray(panels.corners) @ C
    surface = np.asarray(panels.surface)
    out = []
    for k in range(len(panels.surface_names)):
        idx = np.flatnonzero(surface == k)
        first = corners[idx[0], 0]
        nc = int(np.sum(np.all(np.abs(corners[idx, 0, 1:] - first[1:]) < 1e-9, axis=1)))
        le_l, te_l = corners[idx[0], 0], corners[idx[nc - 1], 1]
        le_r, te_r = corners[idx[-nc], 3], corners[idx[-1], 2]
        out.append((idx, nc, le_l, te_l[0] - le_l[0], le_r, te_r[0] - le_r[0]))
    return out


def _family(name: str) -> str:
    return name.split("_")[0]


def write_example_deck(directory, *, boxes: str = "fine") -> ExampleDeck:
    """Write the example loads deck (see module docs) into `directory`.

    `boxes="fine"` gives 1048 aerodynamic boxes on 16 CAERO1 cards,
    `"coarse"` 124 (for tests). The structure has 113 independent grids,
    134 RBE2 mass grids and 55 monitoring points either way. Needs the
    nastran extra (pyNastran writes the large-field cards)."""
    pynastran("bdf.field_writer_16")  # fail early without the nastran extra
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    built = _generic_transport(6, 88_000.0, 40_000.0, 6_000.0, 0.02, 1.0, "default", "fine")
    model = built.model
    s = model.structure
    ids = np.asarray(s.grid_id)
    nose = np.asarray(s.position)[list(ids).index(1001)]
    basic = (np.asarray(s.position) - nose) @ C  # origin at the nose, x aft, z up
    mass, offset, inertia = (np.asarray(a) for a in (s.mass, s.mass_offset, s.inertia))
    family = ids // 1000
    surface_grid = np.isin(family, (2, 3, 5, 6, 7))

    # Wing-aligned displacement systems for the wing beam grids (CD): y along
    # the elastic axis outboard, z normal to the wing, up.
    grids, masses, rigid = [], [], []
    frames = {}
    for side, fam, cid in (("right", 2, 21), ("left", 3, 31)):
        rows = np.flatnonzero(family == fam)
        span_dir = basic[rows[-1]] - basic[rows[0]]
        frames[fam] = (cid, basic[rows[0]], axes_with_y(span_dir))
        grids.append(cord2r(cid, basic[rows[0]], frames[fam][2]))
    for i, g in enumerate(ids):
        cd = frames[family[i]][0] if family[i] in frames else None
        grids.append(card(["GRID", int(g), None, *map(float, basic[i]), cd]))
    # Masses: surface grids as two point masses on RBE2 spar grids, the rest as CONM2.
    eid, mass_grid = 1, 100_001
    M_extra = []  # (grid id, position in basic, mass) of the point masses
    for i, g in enumerate(ids):
        if surface_grid[i] and mass[i] > 0:
            # The pair keeps the mass, the c.g. and the pitch inertia about it.
            arm = np.sqrt(inertia[i][1, 1] / mass[i])
            cg = basic[i] + C @ offset[i]
            pair = []
            for sign in (-1.0, 1.0):
                p = cg + sign * arm * np.array([1.0, 0.0, 0.0])
                grids.append(card(["GRID", mass_grid, None, *map(float, p)]))
                masses.append(card(["CONM2", eid, mass_grid, 0, float(0.5 * mass[i])]))
                M_extra.append((mass_grid, p, 0.5 * mass[i]))
                pair.append(mass_grid)
                eid, mass_grid = eid + 1, mass_grid + 1
            rigid.append(card(["RBE2", 90_000 + i, int(g), 123456, *pair]))
        elif mass[i] > 0:
            masses.append(conm2(eid, g, mass[i], C @ offset[i], C @ inertia[i] @ C))
            eid += 1
    extra_ids = np.array([m[0] for m in M_extra], dtype=np.int64)
    owner = np.repeat(np.flatnonzero(surface_grid & (mass > 0)), 2)
    dependents = {int(g): int(ids[o]) for g, o in zip(extra_ids, owner)}

    # g-set: all grids by id; K on the beam grids, M on all, GM of the RBE2s.
    all_ids = np.concatenate([ids, extra_ids])
    order = np.argsort(all_ids)
    g_ids = all_ids[order]
    pos_all = np.concatenate([basic, np.array([m[1] for m in M_extra])])[order]
    n_g = len(g_ids)
    row = {int(g): k for k, g in enumerate(g_ids)}
    to_basic = np.kron(np.eye(2 * len(ids)), C)
    K_b = to_basic @ np.asarray(model.K_gg()) @ to_basic
    s_massless = s.__class__(s.grid_id, s.position, jnp.asarray(np.where(surface_grid, 0.0, mass)), s.mass_offset,
                             jnp.asarray(np.where(surface_grid[:, None, None], 0.0, inertia)))
    M_b = to_basic @ np.asarray(mass_matrix(s_massless)) @ to_basic
    place = np.concatenate([6 * row[int(g)] + np.arange(6) for g in ids])
    K = np.zeros((6 * n_g, 6 * n_g))
    M = np.zeros((6 * n_g, 6 * n_g))
    K[np.ix_(place, place)] = K_b
    M[np.ix_(place, place)] = M_b
    for g, _, m in M_extra:
        k = 6 * row[g]
        M[k:k + 3, k:k + 3] += m * np.eye(3)
    R_cd = np.broadcast_to(np.eye(3), (n_g, 3, 3)).copy()
    for k, g in enumerate(g_ids):
        fam = int(g) // 1000
        if int(g) in set(ids.tolist()) and fam in frames:
            R_cd[k] = frames[fam][2]
    G = block_rotation(R_cd)  # u_basic = G u_cd
    dep = [k for k, g in enumerate(g_ids) if int(g) in dependents]
    ind = [k for k, g in enumerate(g_ids) if int(g) not in dependents]
    col = {k: j for j, k in enumerate(ind)}
    GM_b = np.zeros((6 * len(dep), 6 * len(ind)))
    for a, k in enumerate(dep):
        n = row[dependents[int(g_ids[k])]]
        block = np.eye(6)
        block[:3, 3:] = -skew(pos_all[k] - pos_all[n])
        GM_b[6 * a:6 * a + 6, 6 * col[n]:6 * col[n] + 6] = block
    G_m = block_rotation(R_cd[dep])
    G_n = block_rotation(R_cd[ind])
    mats = {"KGG": G.T @ K @ G, "MGG": G.T @ M @ G, "GM": G_m.T @ GM_b @ G_n}
    write_h5(out / "example.mtx.h5", mats)

    aero = _aero_cards(model, ids, dependents, boxes)
    monitors = _monitor_cards(model, ids, dependents, nose, frames)
    files = []
    for name, lines in (("grids", grids), ("mass", masses + rigid), ("aero", aero), ("monitors", monitors)):
        path = out / f"{name}.bdf"
        path.write_text(f"$ flexjax example loads deck: {name}\n" + "".join(lines))
        files.append(path)
    aircraft = out / "example.toml"
    aircraft.write_text(aircraft_file_text(files, out / "example.mtx.h5", model))
    return ExampleDeck(tuple(files), out / "example.mtx.h5", CONTROL_SETUP, aircraft)


def aircraft_file_text(bulk, matrices, model) -> str:
    """The example deck's aircraft file (docs/aircraft.md): the deck in one
    mass case (the transport's MTOW, mid c.g.), imported when first flown,
    with the transport's design speeds, weights and lift data; its stations
    along the right wing are the MONPNT1 points `WR00`-`WR11`."""
    q = json.dumps  # a TOML basic string is a JSON string for these names
    s = DESIGN_SPEEDS
    w = WEIGHTS_KG
    pairs = lambda items: "{" + ", ".join(f"{q(n)} = {g!r}" for n, g in items) + "}"
    setup = CONTROL_SETUP
    stations = [_short_name(n) for n in model.stations.names if n.startswith("wing_right")]
    return "\n".join([
        "# The example loads deck as an aircraft file (docs/aircraft.md), written by `flexjax example-deck`.",
        f"name = {q('example_deck')}",
        f"max_operating_altitude_m = {MAX_OPERATING_ALTITUDE_M!r}",
        f"cl_max = {TRANSPORT_CL_MAX!r}",
        f"lift_slope_per_rad = {TRANSPORT_LIFT_SLOPE!r}",
        "altitudes_m = [0.0, 4000.0, 8000.0, 12000.0]",
        f"stations = [{', '.join(q(n) for n in stations)}]",
        "",
        "[design_speeds]",
        f"vc_eas_m_s = {s.vc_eas_m_s!r}",
        f"mc = {s.mc!r}",
        f"vd_eas_m_s = {s.vd_eas_m_s!r}",
        f"md = {s.md!r}",
        "",
        "[weights_kg]",
        *(f"{k} = {float(w[k])!r}" for k in ("mtow", "mlw", "mzfw")),
        "",
        "[defaults.nastran]",
        f"bulk = [{', '.join(q(Path(b).name) for b in bulk)}]",
        f"matrices = {q(Path(matrices).name)}",
        "n_modes = 20",
        "",
        "[defaults.nastran.control_setup]",
        f"pitch = {pairs(setup.pitch)}",
        f"roll = {pairs(setup.roll)}",
        f"yaw = {pairs(setup.yaw)}",
        f"engine_grids = [{', '.join(str(g) for g in setup.engine_grids)}]",
        "",
        "[mass_cases.mtow.mid]   # the deck's one mass case",
        "nastran = {}",
        "",
    ])


def _aero_cards(model, ids, dependents, boxes) -> list[str]:
    """AEROS, PAERO1 and per surface CAERO1 cards cut at the control-surface
    edges, AEFACT chord divisions with the hinge line on a box edge, SPLINE1
    on the surface's beam and spar grids, one AESURF per control, W2GJ."""
    p = model.aero.panels
    lines = [card(["AEROS", 0, 0, model.aero.chord_m, model.aero.span_m, model.aero.area_m2]), card(["PAERO1", 1])]
    shift = np.asarray(model.structure.position)[list(ids).index(1001)] @ C  # nose in the c.g. frame (basic)
    masks = np.asarray(p.control_panels)
    control_of = {}
    for c, name in enumerate(p.control_names):
        if name not in _LABELS:  # the all-moving stabiliser: the deck keeps elevators only
            continue
        control_of.setdefault(int(np.asarray(p.surface)[np.flatnonzero(masks[c])[0]]), []).append(c)
    eid, aefact, alist, spline, spline_card, cord = 1001, 10, 20_001, 30_001, 40_001, 500
    downwash = []
    boxes_of, hinge_line = {}, {}
    for k, (idx, nc, le_l, ch_l, le_r, ch_r) in enumerate(_surface_planforms(p)):
        name = p.surface_names[k]
        fam = _family(name)
        if fam not in _BOXES[boxes]:  # the fuselage plate: the deck has lifting surfaces only
            continue
        n_span, n_fore, n_aft = _BOXES[boxes][fam]
        le_l, le_r = le_l - shift, le_r - shift
        L = np.linalg.norm(le_r - le_l)
        strips = np.asarray(p.corners)[idx[::nc], 0] @ C - shift
        eta_strip = np.linalg.norm(strips - le_l, axis=1) / L
        # Cards end at the control-surface edges and at the inboard engine
        # (wing) or mid-span (tails), as a loads deck splits its surfaces.
        tip_first = abs(le_l[1]) > abs(le_r[1])  # the left wing runs tip to root
        cuts = {0.0, 1.0, (0.65 if tip_first else 0.35) if fam == "wing" else 0.5}
        hinge = {}
        for c in control_of.get(k, []):
            on = np.flatnonzero(masks[c][idx].reshape(-1, nc).any(axis=1))
            eta = np.append(eta_strip, 1.0)
            e0, e1 = eta[on.min()], eta[on.max() + 1]
            cuts |= {float(e0), float(e1)}
            hp = np.asarray(p.hinge_point[c]) @ C - shift
            e_mid = 0.5 * (e0 + e1)
            le = le_l + e_mid * (le_r - le_l)
            hinge[(round(float(e0), 9), round(float(e1), 9))] = (c, (hp[0] - le[0]) / (ch_l + e_mid * (ch_r - ch_l)))
        edges = sorted(cuts)
        # The spline set: the beam grids that carry this surface in the
        # transport, with their RBE2 mass grids.
        carriers = set(int(g) for g in ids[np.unique(np.asarray(model.aero.load.grid)[idx])])
        setg = sorted(carriers | {g for g, n in dependents.items() if n in carriers})
        semi_span = max(abs(le_l[1]), abs(le_r[1]))
        lines.append(card(["SET1", spline, *setg]))
        set_id = spline
        for e0, e1 in zip(edges[:-1], edges[1:]):
            p1 = le_l + e0 * (le_r - le_l)
            p4 = le_l + e1 * (le_r - le_l)
            c1, c4 = ch_l + e0 * (ch_r - ch_l), ch_l + e1 * (ch_r - ch_l)
            n_s = max(1, int(round(n_span * (e1 - e0))))
            key = next((kk for kk in hinge if kk[0] <= round(e0, 9) and round(e1, 9) <= kk[1]), None)
            h = hinge[key][1] if key is not None else 0.75
            fore = 0.5 * (1 - np.cos(np.linspace(0.0, np.pi, n_fore + 1))) * h  # finer at the leading edge
            chord = np.concatenate([fore, np.linspace(h, 1.0, n_aft + 1)[1:]])
            lines.append(card(["AEFACT", aefact, *map(float, chord)]))
            lines.append(card(["CAERO1", eid, 1, 0, n_s, None, None, aefact, 1, *map(float, p1), float(c1),
                                *map(float, p4), float(c4)]))
            n_box = n_s * (len(chord) - 1)
            lines.append(card(["SPLINE1", spline_card, eid, eid, eid + n_box - 1, set_id]))
            spline_card += 1
            if key is not None:
                c = hinge[key][0]
                boxes_of.setdefault(c, []).extend(
                    eid + strip * (len(chord) - 1) + j for strip in range(n_s) for j in range(n_fore, n_fore + n_aft))
                hinge_line.setdefault(c, []).extend([p1 + h * c1 * np.array([1.0, 0, 0]),
                                                     p4 + h * c4 * np.array([1.0, 0, 0])])
            # Camber and washout: 0.035 rad at the wing root to 0.0 at the tip.
            y_box = np.repeat(p1[1] + (np.arange(n_s) + 0.5) / n_s * (p4[1] - p1[1]), len(chord) - 1)
            downwash.append(0.035 * (1 - np.abs(y_box) / semi_span) if fam == "wing" else np.zeros(n_box))
            eid += n_box
            aefact += 1
        spline += 1
    for c, box in sorted(boxes_of.items()):
        # One AESURF per control: its boxes on every card, hinged about the
        # straight hinge line from its first to its last card.
        lines.append(card(["AELIST", alist, *box]))
        origin, end = hinge_line[c][0], hinge_line[c][-1]
        y = end - origin
        y = y if np.dot(y, C @ np.asarray(p.hinge_axis[c])) > 0 else -y  # the transport's sign
        lines.append(cord2r(cord, origin, axes_with_y(y)))
        lines.append(card(["AESURF", alist, _LABELS[p.control_names[c]], cord, alist]))
        alist, cord = alist + 1, cord + 1
    w = np.concatenate(downwash)
    lines.append(card(["DMI", "W2GJ", 0, 2, 2, 0, None, w.size, 1]))
    lines.append(card(["DMI", "W2GJ", 1, 1, *map(float, w)]))
    return lines


def _monitor_cards(model, ids, dependents, nose, frames) -> list[str]:
    st = model.stations
    lines = []
    keep = [k for k, n in enumerate(st.names) if not n.startswith("fuselage")]
    for k in keep:
        name = st.names[k]
        short = _short_name(name)
        outboard = set(int(g) for g in ids[np.asarray(st.outboard[k]) > 0])
        members = sorted(outboard | {g for g, n in dependents.items() if n in outboard})
        lines.append(card(["SET1", 60_000 + k, *members]))
        lines.append(card(["AECOMP", short, "SET1", 60_000 + k]))
        point = (np.asarray(st.point[k]) - nose) @ C
        fam = 2 if name.startswith("wing_right") else 3 if name.startswith("wing_left") else None
        cd = frames[fam][0] if fam else 0
        lines.append(monpnt1(short, name, point, cd=cd))
    return lines


def _short_name(name: str) -> str:
    """Eight characters for MONPNT1: `wing_right_03` -> `WR03`,
    `pylon_left_outer` -> `PYLO`, `htp_right_root` -> `HTPR`."""
    part = name.split("_")
    if part[0] == "wing":
        return f"W{part[1][0].upper()}{part[2]}"
    if part[0] == "pylon":
        return f"PY{part[1][0].upper()}{part[2][0].upper()}"
    if part[0] == "htp":
        return f"HTP{part[1][0].upper()}"
    return part[0].upper()[:8]

