"""A Nastran deck of any size, for the import at scale: a flying wing as a
grillage of beams.

`write_grillage_deck(directory, grids=5000)` writes a rectangular wing of
40 m span and 4 m chord whose structure is a lattice of `n_chord` spanwise
beam lines (the spars and stringers of a wing box) joined at every span
station by a chordwise beam (a rib): one grid per crossing, a point mass
(CONM2, no rotary inertia) on each, 40 t in all. Its KGG and MGG (g-set,
basic axes, in MSC Nastran's HDF5 matrix layout) are assembled sparse from
the beams' element matrices, as a SOL 103 run writes them; the bulk data
has AEROS, two CAERO1 (one per half wing, 40 x 6 boxes each) splined to
their half's grids, and ten MONPNT1 along the right wing. It is a scale
test, not an aircraft: it flies no control surface.

The lattice's bending stiffness `EI` (out of plane), `EI` in plane and
`GJ` are split evenly over the spanwise lines, so the wing's first
bending frequency (about 2 Hz) barely changes with the grid count.
"""

from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import scipy.sparse

from .._model._beam import beam_stiffness
from ..nastran._compat import pynastran
from ..nastran._deck import BASIC_TO_BODY as C
from ..nastran._matrices import write_h5
from ..nastran._write import card, monpnt1

SPAN_M, CHORD_M, MASS_KG = 40.0, 4.0, 40_000.0
# The wing box as a whole [N m^2]: out-of-plane and in-plane bending, torsion; the ribs' stiffness.
WING_EI, WING_EI_INPLANE, WING_GJ, RIB_EI = 2.0e8, 2.0e9, 1.0e8, 1.0e8
AERO_BOXES = (40, 6)  # per half wing: spanwise, chordwise
MONITORS = 10


@dataclass(frozen=True)
class GrillageDeck:
    """Where `write_grillage_deck` put the deck: `bulk` (the bulk-data
    file), `matrices` (the HDF5 matrix file) and its `grids` count."""

    bulk: Path
    matrices: Path
    grids: int


def grillage_shape(grids: int) -> tuple[int, int]:
    """`(n_chord, n_span)`: about `grids` grids, `n_span` odd (a station at
    the centre line), `n_chord` growing with the square root of the count."""
    if grids < 20:
        raise ValueError(f"grids = {grids}: a grillage deck needs at least 20 grids")
    n_chord = max(4, int(round(np.sqrt(grids / 50.0))))
    n_span = max(5, grids // n_chord) | 1
    return n_chord, n_span


def write_grillage_deck(directory, *, grids: int = 5000) -> GrillageDeck:
    """Write the grillage wing (see module docs) with about `grids` grids
    into `directory`: `wing.bdf` and `wing.mtx.h5`. Needs the nastran extra."""
    pynastran("bdf.field_writer_16")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    n_chord, n_span = grillage_shape(grids)
    x = np.linspace(0.0, CHORD_M, n_chord)
    y = np.linspace(-0.5 * SPAN_M, 0.5 * SPAN_M, n_span)
    index = np.arange(n_span * n_chord).reshape(n_span, n_chord)  # grid row = span station x chord line
    basic = np.stack(np.broadcast_arrays(x[None, :], y[:, None], 0.0 * x[None, :]), axis=-1).reshape(-1, 3)
    ids = 1 + np.arange(len(basic))
    spanwise = np.stack([index[:-1].ravel(), index[1:].ravel()], axis=1)
    chordwise = np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], axis=1)
    elements = np.concatenate([spanwise, chordwise])
    n_sw = len(spanwise)
    ei = np.where(np.arange(len(elements)) < n_sw, WING_EI / n_chord, RIB_EI)
    ei_inplane = np.where(np.arange(len(elements)) < n_sw, WING_EI_INPLANE / n_chord, RIB_EI * 10)
    gj = np.where(np.arange(len(elements)) < n_sw, WING_GJ / n_chord, RIB_EI)
    body = basic @ C
    normal = np.broadcast_to([0.0, 0.0, -1.0], (len(elements), 3))  # body z down: the surface normal
    ea = ei_inplane / (0.25 * CHORD_M) ** 2  # EA r^2 = EI, r a quarter chord
    k_e = np.asarray(beam_stiffness(jnp.asarray(body[elements[:, 0]]), jnp.asarray(body[elements[:, 1]]),
                                    jnp.asarray(normal), jnp.asarray(ea), jnp.asarray(ei),
                                    jnp.asarray(ei_inplane), jnp.asarray(gj)))
    flip = np.tile(np.diag(C), 4)
    k_e = k_e * flip[None, :, None] * flip[None, None, :]  # body to basic: C on each 3-block
    dofs = (6 * elements[:, :, None] + np.arange(6)).reshape(-1, 12)
    rows, cols = np.broadcast_arrays(dofs[:, :, None], dofs[:, None, :])
    n_dof = 6 * len(ids)
    K = scipy.sparse.csc_array((k_e.ravel(), (rows.ravel(), cols.ravel())), shape=(n_dof, n_dof))
    m = MASS_KG / len(ids)
    translations = (6 * np.arange(len(ids))[:, None] + np.arange(3)).ravel()
    M = scipy.sparse.csc_array((np.full(translations.size, m), (translations, translations)), shape=(n_dof, n_dof))
    write_h5(out / "wing.mtx.h5", {"KGG": K, "MGG": M})

    lines = [f"$ flexjax grillage wing: {len(ids)} grids ({n_span} span stations x {n_chord} chord lines)\n"]
    lines += [card(["GRID", int(g), None, *map(float, p)]) for g, p in zip(ids, basic)]
    lines += [card(["CONM2", int(g), int(g), 0, m]) for g in ids]
    lines.append(card(["AEROS", 0, 0, CHORD_M, SPAN_M, SPAN_M * CHORD_M]))
    lines.append(card(["PAERO1", 1]))
    n_s, n_c = AERO_BOXES
    centre = n_span // 2
    for half, (y0, y1, stations) in enumerate(((-0.5 * SPAN_M, 0.0, index[:centre + 1]),
                                               (0.0, 0.5 * SPAN_M, index[centre:]))):
        eid = 1001 + half * 1000
        lines.append(card(["CAERO1", eid, 1, 0, n_s, n_c, None, None, 1, 0.0, y0, 0.0, CHORD_M,
                           0.0, y1, 0.0, CHORD_M]))
        lines.append(card(["SET1", 100 + half, *map(int, ids[stations.ravel()])]))
        lines.append(card(["SPLINE1", eid, eid, eid, eid + n_s * n_c - 1, 100 + half]))
    for k, eta in enumerate(np.linspace(0.0, 0.9, MONITORS)):
        station = centre + int(round(eta * (n_span - 1 - centre)))
        members = ids[index[station:].ravel()]
        name = f"WR{k:02d}"
        lines.append(card(["SET1", 200 + k, *map(int, members)]))
        lines.append(card(["AECOMP", name, "SET1", 200 + k]))
        point = [0.25 * CHORD_M, float(y[station]), 0.0]
        lines.append(monpnt1(name, f"right wing {eta:.2f}", point))
    (out / "wing.bdf").write_text("".join(lines))
    return GrillageDeck(out / "wing.bdf", out / "wing.mtx.h5", len(ids))
