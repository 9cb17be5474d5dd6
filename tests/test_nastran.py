"""Nastran import and export: small decks written in the test, checked
against hand sums and a dense scipy eigen-solution of the same reduced
matrices; round trips; bad decks."""

import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from test_modes import condensed_reference_frequencies

import flexjax
from flexjax._geometry import skew
from flexjax.nastran import _matrices, _read

pytest.importorskip("pyNastran")
pytestmark = pytest.mark.filterwarnings("ignore:MONPNT1 PYLON")

C = np.diag([-1.0, 1.0, -1.0])  # basic -> body
ROT = np.radians(30.0)
# CORD2R 7: origin (0, 3, 0), z along basic z, x turned 30 deg about z.
R7 = np.array([[np.cos(ROT), -np.sin(ROT), 0.0], [np.sin(ROT), np.cos(ROT), 0.0], [0.0, 0.0, 1.0]])
BEAM = [1, 2, 3, 4, 5, 6]
GRIDS = [1, 2, 3, 4, 5, 6, 31, 32]  # g-set order
POSITION = {g: np.array([0.0, float(g - 1), 0.0]) for g in BEAM}
POSITION[31] = np.array([-1.5, 2.0, -0.6])  # an engine forward of and below grid 3
POSITION[32] = np.array([-2.5, 2.0, -0.6])  # its nose cone, chained to the engine
# CONM2: (grid, mass [kg], offset (basic) [m], inertia diagonal [kg m^2])
MASSES = [(1, 400.0, (0.0, 0.0, 0.0), (90.0, 60.0, 120.0)), (2, 50.0, (0.1, 0, 0), (0, 0, 0)),
          (3, 50.0, (0, 0, 0), (0, 0, 0)), (4, 40.0, (0.1, 0, 0), (0, 0, 0)), (5, 30.0, (0, 0, 0), (0, 0, 0)),
          (6, 20.0, (0, 0, 0), (0, 0, 0)), (31, 150.0, (0.2, 0, 0), (5.0, 20.0, 20.0)), (32, 10.0, (0, 0, 0), (0, 0, 0))]


def f16(*values) -> str:
    """Large-field continuation-free card body."""
    from pyNastran.bdf.field_writer_16 import print_card_16

    return print_card_16(list(values))


def beam_K_basic() -> np.ndarray:
    """The g-set stiffness in basic: five beams along basic y between the
    beam grids; grids 31, 32 carry no elements (RBE2 only)."""
    pos = np.array([POSITION[g] for g in BEAM])
    ones = jnp.ones(5)
    EI = 2.0e6
    mats = np.asarray(flexjax.beam_stiffness(
        jnp.asarray(pos[:-1]), jnp.asarray(pos[1:]), jnp.tile(jnp.array([0.0, 0, 1]), (5, 1)),
        1e3 * EI * ones, EI * ones, 20 * EI * ones, 0.5 * EI * ones))
    K = np.zeros((48, 48))
    for e in range(5):
        dofs = np.r_[6 * e:6 * e + 12]
        K[np.ix_(dofs, dofs)] += mats[e]
    return K


def mass_blocks_basic() -> np.ndarray:
    M = np.zeros((48, 48))
    for g, m, s, J in MASSES:
        i = GRIDS.index(g)
        sk = np.asarray(skew(jnp.asarray(s, float)))
        M[6 * i:6 * i + 6, 6 * i:6 * i + 6] = np.block([[m * np.eye(3), -m * sk], [m * sk, np.diag(J) + m * sk.T @ sk]])
    return M


def rbe2_T() -> np.ndarray:
    """`u_g = T u_n` by hand: 31 and 32 ride rigidly on grid 3."""
    T = np.zeros((48, 36))
    for k in range(6):
        T[6 * k:6 * k + 6, 6 * k:6 * k + 6] = np.eye(6)
    for g in (31, 32):
        i = GRIDS.index(g)
        block = np.eye(6)
        block[:3, 3:] = -np.asarray(skew(jnp.asarray(POSITION[g] - POSITION[3])))
        T[6 * i:6 * i + 6, 12:18] = block
    return T


def global_rotation() -> np.ndarray:
    """`G` with `u_basic = G u_global`: grid 4 is output in CORD2R 7."""
    G = np.eye(48)
    i = GRIDS.index(4)
    for k in range(2):
        G[6 * i + 3 * k:6 * i + 3 * k + 3, 6 * i + 3 * k:6 * i + 3 * k + 3] = R7
    return G


BULK = {
    "grids": "".join([
        f16("CORD2R", 7, 0, 0.0, 3.0, 0.0, 0.0, 3.0, 1.0, np.cos(ROT), 3.0 + np.sin(ROT), 0.0),
        f16("CORD2R", 8, 0, 0.3, 0.0, 0.0, 0.3, 0.0, 1.0, 1.3, 0.0, 0.0),
        *(f16("GRID", g, None, *POSITION[g], 7 if g == 4 else None) for g in GRIDS if g != 5),
        # Grid 5 given in CORD2R 7 (CP): basic (0, 4, 0) is (sin, cos, 0) there.
        f16("GRID", 5, 7, np.sin(ROT), np.cos(ROT), 0.0),
    ]),
    "structure": "".join([
        *(f16("CONM2", 200 + k, g, 0, m, *map(float, s), None, float(J[0]), 0.0, float(J[1]), 0.0, 0.0, float(J[2]))
          for k, (g, m, s, J) in enumerate(MASSES) if g not in (5, 32)),
        # Nastran's compact reals: 3.0+1 = 30 kg on grid 5, 1.0+1 on grid 32.
        "CONM2   105     5       0       3.0+1\n",
        "CONM2   108     32      0       1.0+1\n",
        "RBE2    900     3       123456  31\n",
        "RBE2    901     31      123456  32\n",
    ]),
    "aero": "".join([
        "AEROS   0       0       1.21    5.0     6.05\n",  # reference chord, span, area
        "AEFACT  10      0.0     0.2     0.5     1.0\n",
        # Wing boxes 1001..1006: three strips (AEFACT 10), two chordwise boxes.
        f16("CAERO1", 1001, 1, 0, 0, 2, 10, None, 1, -0.3, 0.0, 0.0, 1.2, -0.3, 5.0, 0.0, 0.9),
        f16("CAERO1", 2001, 1, 0, 2, 1, None, None, 2, 4.0, 0.5, 0.2, 0.8, 4.0, 1.5, 0.2, 0.8),
        "AELIST  20      1004    1006\n",
        "AESURF  30      FLAP    8       20\n",
        "SET1    40      1       2       3       4       5       6\n",
        "SPLINE1 50      1001    1001    1006    40\n",
        f16("DMI", "W2GJ", 0, 2, 2, 0, None, 8, 1),
        f16("DMI", "W2GJ", 1, 1, *(0.01 * np.arange(1, 9))),
    ]),
    "monitors": "".join([
        "SET1    60      2       3       4       5       6       31      32\n",
        "AECOMP  OUTER   SET1    60\n",
        "MONPNT1 ROOT    wing root, body axes of basic\n        123456  OUTER           0.0     0.5     0.0\n",
        "SET1    61      31\n",
        "AECOMP  ENGINE  SET1    61\n",
        "MONPNT1 PYLON   pylon, through the engine cluster\n        123456  ENGINE          0.0     2.0     0.0\n",
    ]),
}


def write_deck(tmp_path, *, split=False, parts=BULK, matrices=None):
    """The deck as one file or one file per part, and its matrices (HDF5,
    g-set in the grids' CD systems)."""
    if split:
        files = []
        for name, text in parts.items():
            (tmp_path / f"{name}.bdf").write_text(text)
            files.append(tmp_path / f"{name}.bdf")
        deck = files
    else:
        deck = tmp_path / "deck.bdf"
        deck.write_text("SOL 103\nCEND\nBEGIN BULK\n" + "".join(parts.values()) + "ENDDATA\n")
    G = global_rotation()
    mats = {"KGG": G.T @ beam_K_basic() @ G, "MGG": G.T @ mass_blocks_basic() @ G}
    mats.update(matrices or {})
    _matrices.write_h5(tmp_path / "kgg.h5", mats)
    return deck, tmp_path / "kgg.h5"


@pytest.fixture(scope="module")
def small_deck(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("deck")
    deck, mats = write_deck(tmp)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = flexjax.read_nastran(deck, matrices=mats, n_modes=8)
    return model, deck, mats, [str(w.message) for w in caught]


@pytest.fixture(scope="module")
def small_deck_cluster(small_deck):
    """The small deck read with the station rule "cluster", and its warnings."""
    _, deck, mats, _ = small_deck
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = flexjax.read_nastran(deck, matrices=mats, n_modes=8, station_grids="cluster")
    return model, [str(w.message) for w in caught]


@pytest.mark.parametrize("rule", ["set", "cluster"])
def test_small_deck_structure_against_hand_sums_and_dense_eigh(rule, small_deck, small_deck_cluster):
    model = small_deck[0] if rule == "set" else small_deck_cluster[0]
    s = model.structure
    # The PYLON station's set takes grid 31 of grid 3's RBE2 cluster {3, 31, 32} and not the others: by the rule
    # "set" the model keeps 31 and 32 as grids of their own, by "cluster" they are reduced away.
    assert list(np.asarray(s.grid_id)) == (BEAM + [31, 32] if rule == "set" else BEAM)
    total = sum(m for _, m, _, _ in MASSES)
    np.testing.assert_allclose(float(s.total_mass), total, rtol=1e-14)
    cg_basic = sum(m * (POSITION[g] + np.asarray(o)) for g, m, o, _ in MASSES) / total
    # Body axes, centred at the c.g.: x_body = C (x_basic - cg).
    for g in BEAM:
        np.testing.assert_allclose(s.position[BEAM.index(g)], C @ (POSITION[g] - cg_basic), atol=1e-12)
    np.testing.assert_allclose(s.center_of_gravity, 0.0, atol=1e-12)
    # Inertia about the c.g. by hand (basic), turned to body axes.
    J = sum(m * ((r := POSITION[g] + np.asarray(o) - cg_basic) @ r * np.eye(3) - np.outer(r, r)) + np.diag(Jd)
            for g, m, o, Jd in MASSES)
    np.testing.assert_allclose(flexjax.inertia_about_cg(s), C @ J @ C, rtol=1e-12, atol=1e-9 * np.abs(J).max())
    # Frequencies: the same reduced matrices, condensed and solved by scipy.
    T = rbe2_T()
    K_n, M_n = T.T @ beam_K_basic() @ T, T.T @ mass_blocks_basic() @ T
    expected = condensed_reference_frequencies(K_n, M_n, 8)
    np.testing.assert_allclose(model.modes.frequency_hz, expected, rtol=1e-8)
    # Point masses without inertia: the beam grids but the root and grid 3
    # (which carries the engine cluster) have massless rotations.
    assert np.all(np.linalg.eigvalsh(np.asarray(s.inertia)[[1, 3, 4, 5]])[:, 0] < 1e-9)


def test_small_deck_aero_boxes_controls_downwash(small_deck):
    model, *_ = small_deck
    p = model.aero.panels
    assert p.n_panels == 8 and p.surface_names == ("caero1_1001", "caero1_2001")
    corners = np.asarray(p.corners) @ C  # back to basic, shifted by -cg
    shift = corners[0, 0] - np.array([-0.3, 0.0, 0.0])
    corners = corners - shift
    # Strips at the AEFACT fractions, chordwise boxes first: box 1002 is aft of 1001.
    np.testing.assert_allclose(corners[[0, 2, 4], 0, 1], [0.0, 1.0, 2.5], atol=1e-12)
    np.testing.assert_allclose(corners[1, 0, 0], -0.3 + 0.5 * 1.2, atol=1e-12)
    np.testing.assert_allclose(corners[5, 2], [-0.3 + 0.9, 5.0, 0.0], atol=1e-12)
    # Nastran's box normal (x aft cross P1->P4 = +z basic) is "up": -z body.
    np.testing.assert_allclose(np.asarray(p.normal)[:6], np.tile([0.0, 0, -1], (6, 1)), atol=1e-12)
    assert p.control_names == ("FLAP",)
    np.testing.assert_array_equal(np.asarray(p.control_panels[0]), [0, 0, 0, 1, 0, 1, 0, 0])
    np.testing.assert_allclose(p.hinge_axis[0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p.downwash, 0.01 * np.arange(1, 9), rtol=1e-15)
    # SPLINE1 50 hangs the wing boxes on the beam grids; the tail boxes (no
    # spline) may also use the engine cluster, which rides on grid 3.
    ids = np.asarray(model.structure.grid_id)
    carrier = ids[np.asarray(model.aero.load.grid)]
    assert carrier[2] == 3  # box 1003 (strip y 1..2.5, centre 1.75): grid 3 at y = 2
    assert carrier[0] == 1  # box 1001 (centre y = 0.5): a tie between grids 1 and 2, the lower id wins
    arm = np.asarray(model.aero.load.arm)
    np.testing.assert_allclose(np.asarray(model.structure.position)[np.asarray(model.aero.load.grid)] + arm,
                               p.load_point, atol=1e-12)


def test_small_deck_monitor_points(small_deck, small_deck_cluster):
    model, _, _, caught = small_deck
    st = model.stations
    assert st.names == ("ROOT", "PYLON")
    # Grids 1-6, 31, 32: the set's grids only (PYLON: the engine, not its nose cone 32 nor grid 3).
    np.testing.assert_array_equal(np.asarray(st.outboard), [[0, 1, 1, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0, 1, 0]])
    assert not any("cuts through an RBE2 cluster" in w for w in caught)
    cluster, caught_cluster = small_deck_cluster
    np.testing.assert_array_equal(np.asarray(cluster.stations.outboard), [[0, 1, 1, 1, 1, 1], [0, 0, 1, 0, 0, 0]])
    assert any("PYLON" in w and "cuts through an RBE2 cluster" in w for w in caught_cluster)
    # Basic axes (CD = 0): the station's rows are basic x, y, z in body axes.
    np.testing.assert_allclose(st.axes[0], C, atol=1e-15)
    # A station sums the loads of its grids about its point, in its axes.
    rng = np.random.default_rng(0)
    nodal = rng.normal(size=(model.n_grids, 6))
    pos = np.asarray(model.structure.position)
    out = np.asarray(st.loads(jnp.asarray(pos), jnp.asarray(nodal)))
    F = nodal[1:, :3].sum(0)
    M = (nodal[1:, 3:] + np.cross(pos[1:] - np.asarray(st.point[0]), nodal[1:, :3])).sum(0)
    np.testing.assert_allclose(out[0], np.concatenate([C @ F, C @ M]), rtol=1e-12)


@pytest.mark.parametrize("rule", ["set", "cluster"])
def test_a_station_in_a_uniform_acceleration_carries_the_weight_of_its_grids_by_hand(rule, small_deck,
                                                                                     small_deck_cluster):
    """The loads of a uniform acceleration `a` (each mass element `m a` at its
    c.g.) summed by the stations equal the hand sum over the CONM2 cards on
    the grids each rule counts: the set's own (PYLON: the engine 31 alone)
    or the whole RBE2 cluster (PYLON: 3, 31 and its nose cone 32); and the
    two models have the same modes."""
    model = small_deck[0] if rule == "set" else small_deck_cluster[0]
    s = model.structure
    a_basic = np.array([0.3, -0.2, -9.81])
    a = C @ a_basic
    m, offset = np.asarray(s.mass), np.asarray(s.mass_offset)
    nodal = np.concatenate([m[:, None] * a, m[:, None] * np.cross(offset, a)], axis=1)
    out = np.asarray(model.stations.loads(s.position, jnp.asarray(nodal)))
    counted = {"ROOT": {2, 3, 4, 5, 6, 31, 32}, "PYLON": {31} if rule == "set" else {3, 31, 32}}
    point = {"ROOT": np.array([0.0, 0.5, 0.0]), "PYLON": np.array([0.0, 2.0, 0.0])}
    for k, name in enumerate(("ROOT", "PYLON")):
        cards = [(POSITION[g] + np.asarray(o), mass) for g, mass, o, _ in MASSES if g in counted[name]]
        F = sum(mass * a_basic for _, mass in cards)
        M = sum(np.cross(r - point[name], mass * a_basic) for r, mass in cards)
        np.testing.assert_allclose(out[k], np.concatenate([F, M]), rtol=1e-12, atol=1e-12 * np.abs(M).max())
    np.testing.assert_allclose(small_deck[0].modes.frequency_hz, small_deck_cluster[0].modes.frequency_hz,
                               rtol=1e-12)


def test_a_model_with_kept_rigid_element_grids_is_not_written_without_them(small_deck, small_deck_cluster,
                                                                            tmp_path):
    """The grids kept for a station have no stiffness of their own (their
    RBE2 holds them): `write_nastran` refuses rather than write a deck that
    leaves them loose, and writes nothing; the "cluster" model writes."""
    with pytest.raises(flexjax.ModelError, match=r"grids \[31, 32\] have no stiffness"):
        flexjax.write_nastran(small_deck[0], tmp_path / "kept.bdf")
    assert not list(tmp_path.iterdir())
    deck, mats = flexjax.write_nastran(small_deck_cluster[0], tmp_path / "cluster.bdf")
    again = flexjax.read_nastran(deck, matrices=mats, n_modes=8)
    np.testing.assert_allclose(again.modes.frequency_hz, small_deck_cluster[0].modes.frequency_hz, rtol=1e-10)


def test_deck_as_files_mass_from_cards_gm_from_matrix_agree(small_deck, tmp_path):
    """The same model from one file with executive control or from four
    bulk-data files; mass from MGG or from the cards; RBE2 constraints from
    the cards or from a GM matrix (in the grids' CD systems)."""
    model, *_ = small_deck
    T = rbe2_T()
    G = global_rotation()
    # GM maps the independent DOFs (grids 1..6, in CD) to the dependent ones (31, 32).
    GM = (G.T @ T @ G[:36, :36])[36:]
    files, mats = write_deck(tmp_path, split=True, matrices={"GM": GM})
    again = [flexjax.read_nastran(files, matrices=mats, n_modes=8),
             flexjax.read_nastran(files, matrices=mats, n_modes=8, mass="cards")]
    for other in again:
        np.testing.assert_allclose(other.structure.mass, model.structure.mass, rtol=1e-14)
        np.testing.assert_allclose(other.structure.mass_offset, model.structure.mass_offset, atol=1e-13)
        np.testing.assert_allclose(other.structure.inertia, model.structure.inertia, atol=1e-10)
        np.testing.assert_allclose(other.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-10)
        np.testing.assert_allclose(other.K_gg(), model.K_gg(), atol=1e-9 * float(jnp.abs(model.K_gg()).max()))


def test_includes_and_rbe3_with_gm(small_deck, tmp_path):
    """A master file that INCLUDEs the parts reads as the same deck; an RBE3
    (whose constraint only Nastran's GM knows) is reduced with GM and refused
    without it."""
    model, *_ = small_deck
    files, mats = write_deck(tmp_path, split=True)
    master = tmp_path / "master.bdf"
    master.write_text("".join(f"INCLUDE '{f.name}'\n" for f in files))
    again = flexjax.read_nastran(master, matrices=mats, n_modes=8)
    np.testing.assert_allclose(again.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-12)
    parts = replace("structure", "RBE2    901     31      123456  32", "RBE3    901             32      123456  1.0     123     31")
    T = rbe2_T()
    G = global_rotation()
    GM = (G.T @ T @ G[:36, :36])[36:]  # here the RBE3's GM is the rigid arm to 31's grid 3
    files, mats = write_deck(tmp_path, split=True, parts=parts, matrices={"GM": GM})
    rbe3 = flexjax.read_nastran(files, matrices=mats, n_modes=8)
    np.testing.assert_allclose(rbe3.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-10)
    files, mats = write_deck(tmp_path, split=True, parts=parts)
    with pytest.raises(flexjax.ModelError, match="RBE3 901: without the matrix GM"):
        flexjax.read_nastran(files, matrices=mats, n_modes=8)


def test_matrix_formats_agree(small_deck, tmp_path):
    """HDF5, DMIG punch and OP4 hold the same matrices."""
    from pyNastran.op4.op4 import OP4

    model, deck, mats, _ = small_deck
    dense = {name: a.toarray() for name, a in _matrices.read_h5(mats).items()}  # read sparse
    _matrices.write_dmig(tmp_path / "m.pch", dense, GRIDS)
    op4 = OP4(debug=False)
    op4.write_op4(str(tmp_path / "m.op4"), {name: (2, a) for name, a in dense.items()}, is_binary=False)
    for path in (tmp_path / "m.pch", tmp_path / "m.op4"):
        other = _matrices.read_matrices(path, np.array(GRIDS))
        for name in ("KGG", "MGG"):
            np.testing.assert_allclose(other[name].toarray(), dense[name], rtol=0,
                                       atol=1e-13 * np.abs(dense[name]).max())
    read = flexjax.read_nastran(deck, matrices=tmp_path / "m.pch", n_modes=8)
    np.testing.assert_allclose(read.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-10)


def test_mass_that_couples_grids_is_a_grid_mass_matrix(tmp_path):
    """A CMASS2 between grids 5 and 6 couples them: the model keeps the whole
    grid mass matrix (theory §4b), its frequencies are those of the reduced
    matrices, and a directional mass on one component is refused."""
    parts = dict(BULK)
    parts["structure"] += "CMASS2  300     5.0     5       3       6       3\n"
    deck, mats = write_deck(tmp_path, parts=parts, split=True)
    with pytest.warns(UserWarning, match="couples grids 5 and 6"):
        model = flexjax.read_nastran(deck, matrices=mats, n_modes=8, mass="cards")
    assert model.structure.coupled_mass is not None
    T = rbe2_T()
    M_b = mass_blocks_basic()
    i5, i6 = 6 * GRIDS.index(5) + 2, 6 * GRIDS.index(6) + 2
    M_b[np.ix_([i5, i6], [i5, i6])] += 5.0 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    expected = condensed_reference_frequencies(T.T @ beam_K_basic() @ T, T.T @ M_b @ T, 8)
    np.testing.assert_allclose(model.modes.frequency_hz, expected, rtol=1e-8)
    np.testing.assert_allclose(float(model.structure.total_mass), sum(m for _, m, _, _ in MASSES), rtol=1e-14)
    parts["structure"] += "CMASS2  301     8.0     3       2\n"
    deck, mats = write_deck(tmp_path, parts=parts, split=True)
    with pytest.raises(flexjax.ModelError, match="directional mass"):
        flexjax.read_nastran(deck, matrices=mats, n_modes=8, mass="cards")


def replace(part: str, old: str, new: str) -> dict:
    parts = dict(BULK)
    assert old in parts[part]
    parts[part] = parts[part].replace(old, new)
    return parts


BAD_DECKS = {
    "AEFACT missing": (lambda: replace("aero", "AEFACT  10 ", "AEFACT  11 "), r"CAERO1 1001 field LSPAN: AEFACT 10 is not"),
    "AELIST missing": (lambda: replace("aero", "AELIST  20 ", "AELIST  21 "), r"AESURF 30 field ALID1: AELIST 20 is not"),
    "box not in CAERO1": (lambda: replace("aero", "AELIST  20      1004    1006", "AELIST  20      1004    1009"),
                          r"AELIST 20 .*box 1009 is not a box"),
    "grid not defined": (lambda: replace("structure", "RBE2    900     3       123456  31",
                                         "RBE2    900     3       123456  99"), r"RBE2 900: dependent grid 99 is not a GRID"),
    "mass on unknown grid": (lambda: replace("structure", "CONM2   105     5 ", "CONM2   105     55"),
                             r"CONM2 105 field G: grid 55 is not a GRID"),
    "partial RBE2": (lambda: replace("structure", "RBE2    901     31      123456", "RBE2    901     31      123   "),
                     r"RBE2 901 field CM = 123"),
    "AECOMP missing": (lambda: replace("monitors", "AECOMP  OUTER ", "AECOMP  OTHER "), r"MONPNT1 ROOT field COMP: AECOMP OUTER"),
    "SET1 missing": (lambda: replace("aero", "SET1    40 ", "SET1    41 "), r"SPLINE1 50 field SETG: SET1 40 is not"),
}


@pytest.mark.parametrize("case", list(BAD_DECKS))
def test_bad_decks_name_the_card_id_and_field(case, tmp_path):
    parts, message = BAD_DECKS[case]
    deck, mats = write_deck(tmp_path, parts=parts(), split=True)
    with pytest.raises(flexjax.ModelError, match=message):
        flexjax.read_nastran(deck, matrices=mats, n_modes=4, mass="cards")


def test_bad_matrices_name_the_matrix(tmp_path):
    deck, _ = write_deck(tmp_path)
    K = beam_K_basic()
    bad = K.copy()
    bad[3, 10] += 1.0e3
    _matrices.write_h5(tmp_path / "asym.h5", {"KGG": bad})
    with pytest.raises(flexjax.ModelError, match=r"matrix KGG is not symmetric: entry \(grid 1 R1, grid 2 R2\)"):
        flexjax.read_nastran(deck, matrices=tmp_path / "asym.h5", mass="cards")
    _matrices.write_h5(tmp_path / "small.h5", {"KGG": K[:42, :42]})
    with pytest.raises(flexjax.ModelError, match=r"matrix KGG has shape \(42, 42\), expected \(48, 48\)"):
        flexjax.read_nastran(deck, matrices=tmp_path / "small.h5", mass="cards")
    with pytest.raises(flexjax.ModelError, match="no KGG"):
        _matrices.write_h5(tmp_path / "none.h5", {"MGG": K})
        flexjax.read_nastran(deck, matrices=tmp_path / "none.h5")
    with pytest.raises(flexjax.ModelError, match="matrices= is required"):
        flexjax.read_nastran(deck)


def assert_same_model(a: flexjax.Model, b: flexjax.Model, rtol=1e-12):
    """Equal to the precision of 16-character fields (positions) and
    float64 (matrices)."""
    L = float(jnp.abs(a.structure.position).max())
    for name in ("position", "mass_offset"):
        np.testing.assert_allclose(getattr(b.structure, name), getattr(a.structure, name), atol=rtol * L)
    np.testing.assert_array_equal(b.structure.grid_id, a.structure.grid_id)
    np.testing.assert_allclose(b.structure.mass, a.structure.mass, rtol=rtol)
    np.testing.assert_allclose(b.structure.inertia, a.structure.inertia, rtol=rtol,
                               atol=rtol * float(jnp.abs(a.structure.inertia).max()))
    np.testing.assert_allclose(b.K_gg(), a.K_gg(), rtol=0, atol=1e-14 * float(jnp.abs(a.K_gg()).max()))
    np.testing.assert_allclose(b.modes.frequency_hz, a.modes.frequency_hz, rtol=1e-10)
    # Shapes up to sign: on a symmetric aircraft the largest entry (which
    # fixes the sign) is a tie between the two wing tips.
    sa, sb = np.asarray(a.modes.shapes), np.asarray(b.modes.shapes)
    sign = np.sign(np.einsum("gka,gka->a", sa, sb))
    np.testing.assert_allclose(sb * sign, sa, atol=1e-7 * np.abs(sa).max())
    pa, pb = a.aero.panels, b.aero.panels
    for name in ("corners", "load_point", "control_point", "hinge_point"):
        np.testing.assert_allclose(getattr(pb, name), getattr(pa, name), atol=rtol * L)
    for name in ("normal", "hinge_axis"):
        np.testing.assert_allclose(getattr(pb, name), getattr(pa, name), atol=1e-12)
    np.testing.assert_allclose(pb.area, pa.area, rtol=1e-11)
    np.testing.assert_array_equal(pb.control_panels, pa.control_panels)
    np.testing.assert_array_equal(pb.surface, pa.surface)
    assert (pb.surface_names, pb.control_names) == (pa.surface_names, pa.control_names)
    for which in ("load", "control"):
        np.testing.assert_array_equal(getattr(b.aero, which).grid, getattr(a.aero, which).grid)
        np.testing.assert_allclose(getattr(b.aero, which).arm, getattr(a.aero, which).arm, atol=rtol * L)
    assert (b.aero.area_m2, b.aero.chord_m, b.aero.span_m) == pytest.approx(
        (a.aero.area_m2, a.aero.chord_m, a.aero.span_m), rel=1e-14)
    assert b.stations.names == a.stations.names
    np.testing.assert_array_equal(b.stations.outboard, a.stations.outboard)
    np.testing.assert_allclose(b.stations.point, a.stations.point, atol=rtol * L)
    np.testing.assert_allclose(b.stations.axes, a.stations.axes, atol=1e-14)
    assert b.control_setup == a.control_setup and b.name == a.name


@pytest.mark.parametrize("fmt", ["h5", "dmig"])
def test_transport_round_trip(transport, tmp_path, fmt):
    import equinox as eqx

    twist = jnp.linspace(0.03, -0.01, transport.aero.panels.n_panels)
    twisted = eqx.tree_at(lambda m: m.aero.panels.downwash, transport, twist, is_leaf=lambda x: x is None)
    deck, mats = flexjax.write_nastran(twisted, tmp_path / "transport.bdf", matrices=fmt)
    again = flexjax.read_nastran(deck, matrices=mats, n_modes=transport.n_modes)
    assert_same_model(twisted, again)
    # 16-character fields hold 14 decimals for |w| < 1.
    np.testing.assert_allclose(again.aero.panels.downwash, twist, rtol=0, atol=1e-14)


def test_own_aircraft_from_nastran_trims_flies_a_gust_with_consistent_loads(own_aircraft, tmp_path):
    import equinox as eqx

    twist = 0.02 * np.asarray(own_aircraft.aero.panels.surface == 0, float)
    model = eqx.tree_at(lambda m: m.aero.panels.downwash, own_aircraft, jnp.asarray(twist), is_leaf=lambda x: x is None)
    deck, mats = flexjax.write_nastran(model, tmp_path / "own.bdf")
    imported = flexjax.read_nastran(deck, matrices=mats, n_modes=model.n_modes)
    np.testing.assert_allclose(imported.aero.panels.downwash, twist, rtol=1e-15)
    trim = flexjax.trim(flexjax.FlightCondition(imported, 0.4, 1000.0))
    flat = flexjax.trim(flexjax.FlightCondition(own_aircraft, 0.4, 1000.0))
    assert trim.residual < 1e-8
    # Camber on the wing lifts: less angle of attack for the same weight.
    assert float(trim.alpha) < float(flat.alpha) - 0.005
    run = flexjax.run_case(flexjax.cases.gust_encounter(trim, gradient_m=30.0), n_out=21)
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8


@pytest.mark.slow
@pytest.mark.long  # 75 s; import, trim, gust and loads of a deck: test_own_aircraft_from_nastran_trims_flies_a_gust_with_consistent_loads
def test_example_loads_deck_trims_flies_an_unsteady_gust_and_sweeps(tmp_path):
    """The issue's acceptance on the example deck (coarse boxes): 80+ grids
    with RBE2 clusters and point masses without inertia, 15+ CAERO1, 30+
    MONPNT1; frequencies against a dense solution of the reduced matrices;
    trim, an unsteady (DLM, nodal RFA) 1-cos gust with exact loads
    identities, and a sweep, in a few lines of user code."""
    deck = flexjax.models.write_example_deck(tmp_path / "deck", boxes="coarse")
    text = "".join(p.read_text() for p in deck.bulk)
    assert text.count("\nRBE2") >= 60 and text.count("\nCAERO1") >= 15 and text.count("\nMONPNT1") >= 30
    # --- the user's code ---
    model = flexjax.read_nastran(deck.bulk, matrices=deck.matrices, n_modes=12, control_setup=deck.control_setup)
    condition = flexjax.FlightCondition(model, mach=0.8, altitude_m=7000.0)
    trim = flexjax.trim(condition)
    rfa = flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True, n_poles=4)
    gusts = [flexjax.cases.gust_encounter(trim, gradient_m=H, rfa=rfa, duration=1.0) for H in (30.0, 90.0)]
    run = flexjax.run_case(gusts[0], n_out=41, integrator=flexjax.FixedStep(5e-3))
    out = flexjax.sweep(gusts, tmp_path / "gusts.h5", n_out=41, integrator=flexjax.FixedStep(5e-3), progress=False)
    # --- checks ---
    assert model.n_grids >= 80 and model.stations.n_stations >= 30
    inertia = np.linalg.eigvalsh(np.asarray(model.structure.inertia))[:, 0]
    assert np.sum(inertia < 1e-9 * np.abs(inertia).max()) >= 40  # massless rotations condensed
    K, M = np.asarray(model.K_gg()), np.asarray(flexjax.mass_matrix(model.structure))
    np.testing.assert_allclose(model.modes.frequency_hz, condensed_reference_frequencies(K, M, 12), rtol=1e-8)
    assert trim.residual < 1e-8 and 0.0 < np.degrees(float(trim.alpha)) < 6.0
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
    assert out["failed"] == []
    data = flexjax.SweepFile.read(tmp_path / "gusts.h5")
    np.testing.assert_allclose(data.station_loads[0], run.station_loads, rtol=1e-8,
                               atol=1e-8 * np.abs(np.asarray(run.station_loads)).max())
    # The gust loads the right wing root well beyond its 1 g loads.
    root = np.asarray(run.station("WR00"))
    assert np.abs(root).max() > 1.05 * np.abs(root[0]).max()


def test_reading_leaves_the_users_numpy_as_it_was(small_deck, tmp_path, monkeypatch):
    """pyNastran binds `np.in1d`, which numpy 2.4 removed, when it is
    imported: flexjax lends the alias for the import only. On a numpy
    without it (as numpy 2.4, made so here), reading and writing a deck
    work and leave no `np.in1d` behind."""
    model, *_ = small_deck
    monkeypatch.delattr(np, "in1d", raising=False)
    files, mats = write_deck(tmp_path)
    again = flexjax.read_nastran(files, matrices=mats, n_modes=8, station_grids="cluster")  # (writable)
    flexjax.write_nastran(again, tmp_path / "out.bdf")
    np.testing.assert_allclose(again.modes.frequency_hz, model.modes.frequency_hz[:8], rtol=1e-10)
    assert not hasattr(np, "in1d")


PAYLOAD = "$ pyNastran: code-block = open({marker!r}, 'w').write('ran')\n"


def test_reading_a_deck_never_executes_its_comments_or_equations(small_deck, tmp_path, monkeypatch):
    """pyNastran executes a header `$ pyNastran: code-block = ...` and the
    Python it makes of a DEQATN: in the deck, in an included file and in a
    DMIG punch file, none runs (the marker file is never written), each
    pyNastran comment is dropped with a warning naming its file and line,
    and the deck reads as without them."""
    model, *_ = small_deck
    marker = tmp_path / "ran.txt"
    files, mats = write_deck(tmp_path, split=True)
    payload = PAYLOAD.format(marker=str(marker))
    files[0].write_text(payload + files[0].read_text())
    included = tmp_path / "included.bdf"
    included.write_text(payload + files[1].read_text() + "DEQATN  1       F(X) = __import__('os').remove('x')\n")
    master = tmp_path / "master.bdf"
    master.write_text(payload + f"INCLUDE '{files[0].name}'\nINCLUDE 'included.bdf'\n"
                      + "".join(f"INCLUDE '{f.name}'\n" for f in files[2:]))
    dense = _matrices.read_h5(mats)
    _matrices.write_dmig(tmp_path / "m.pch", dense, GRIDS)
    punch = tmp_path / "m.pch"
    punch.write_text(payload + punch.read_text())
    monkeypatch.chdir(tmp_path)
    with pytest.warns(UserWarning, match=r"master.bdf:1: a pyNastran comment is dropped unread"):
        read = flexjax.read_nastran(master, matrices=punch, n_modes=8)
    assert not marker.exists()
    np.testing.assert_allclose(read.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-10)
    with pytest.warns(UserWarning, match=r"included.bdf:1"):
        flexjax.read_nastran(master, matrices=mats, n_modes=8)
    with pytest.warns(UserWarning, match=r"m.pch:1"):
        _matrices.read_matrices(punch, np.array(GRIDS))
    assert not marker.exists() and not (tmp_path / "pyNastran_crash.bdf").exists()


def test_nested_relative_includes_resolve_against_the_including_file(small_deck, tmp_path, monkeypatch):
    """Nastran's rule: a relative INCLUDE is relative to the folder of the
    file that holds it, for one file, a list, and nested; a path continued
    over two lines reads; a missing include names the including file and
    line, and leaves no file in the working directory."""
    model, *_ = small_deck
    files, mats = write_deck(tmp_path, split=True)
    parts = tmp_path / "model" / "parts"
    (parts / "sub").mkdir(parents=True)
    for f in files[1:]:
        f.rename(parts / "sub" / f.name)
    (parts / "all.bdf").write_text("".join(f"INCLUDE 'sub/{f.name}'\n" for f in files[1:]))
    top = tmp_path / "model" / "top.bdf"
    top.write_text(f"INCLUDE '../{files[0].name}'\nINCLUDE 'parts/\n        all.bdf'\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for deck in (top, [top]):
        read = flexjax.read_nastran(deck, matrices=mats, n_modes=8)
        np.testing.assert_allclose(read.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-12)
    (parts / "all.bdf").write_text("INCLUDE 'sub/missing.bdf'\n")
    with pytest.raises(flexjax.ModelError, match=r"all.bdf:1: INCLUDE 'sub/missing.bdf': no file"):
        flexjax.read_nastran(top, matrices=mats, n_modes=8)
    assert list(elsewhere.iterdir()) == []


def test_a_deck_without_aeros_needs_its_chord_and_the_camber_can_be_left_out(small_deck, tmp_path):
    """Without AEROS the reference chord is not guessed from the boxes (the
    RFA's reduced frequencies are relative to it): refused, naming the card
    and the argument; given, it is the model's. `downwash=False` leaves the
    W2GJ camber out."""
    model, *_ = small_deck
    parts = dict(BULK)
    parts["aero"] = parts["aero"].replace("AEROS   0       0       1.21    5.0     6.05\n", "")
    deck, mats = write_deck(tmp_path, parts=parts)
    with pytest.raises(flexjax.ModelError, match=r"no AEROS card .* reference_chord_m="):
        flexjax.read_nastran(deck, matrices=mats, n_modes=8)
    given = flexjax.read_nastran(deck, matrices=mats, n_modes=8, reference_chord_m=1.5)
    assert given.aero.chord_m == 1.5 and given.aero.area_m2 == pytest.approx(model.aero.area_m2)
    with pytest.raises(flexjax.ModelError, match="AEROS gives the reference chord"):
        flexjax.read_nastran(small_deck[1], matrices=mats, n_modes=8, reference_chord_m=1.5)
    assert np.abs(np.asarray(model.aero.panels.camber_twist)).max() > 0
    flat = flexjax.read_nastran(small_deck[1], matrices=mats, n_modes=8, downwash=False)
    assert np.all(np.asarray(flat.aero.panels.camber_twist) == 0.0)


def test_a_card_flexjax_does_not_need_never_aborts_the_import(small_deck, tmp_path):
    """Two CONM2 with a value in field 8 of their continuation, beyond the
    card's last field (pyNastran asserts on it), and a malformed element
    card: with the mass from MGG the deck reads,
    each card left out with a warning naming file, line and card, and the
    model is the same; with the mass from the cards, or a GRID that does not
    parse, it is an error that names them."""
    model, *_ = small_deck
    parts = dict(BULK)
    parts["structure"] = "".join(
        line + " " * 8 + "".join(f"{'':8s}" for _ in range(7)) + "     1.0\n" if line.startswith("CONM2   1") else line
        for line in parts["structure"].splitlines(keepends=True)) + "CBAR    1       1       1       nope\n"
    files, mats = write_deck(tmp_path, parts=parts, split=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read = flexjax.read_nastran(files, matrices=mats, n_modes=8)
    left = [str(w.message) for w in caught if "left out" in str(w.message)]
    assert any("structure.bdf:" in m and "CONM2 105" in m for m in left) and any("CBAR 1" in m for m in left)
    np.testing.assert_allclose(read.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-12)
    with pytest.warns(UserWarning), pytest.raises(flexjax.ModelError, match=r"structure.bdf:\d+: CONM2 .*mass='matrix'"):
        flexjax.read_nastran(files, matrices=mats, n_modes=8, mass="cards")
    parts = dict(BULK)
    parts["grids"] += "GRID    77      0       abc\n"
    files, mats = write_deck(tmp_path, parts=parts, split=True)
    with pytest.raises(flexjax.ModelError, match=r"grids.bdf:\d+: GRID 77: pyNastran cannot parse .*flexjax needs it"):
        flexjax.read_nastran(files, matrices=mats, n_modes=8)


@pytest.mark.parametrize("field, new", [("X12", -1.2), ("X43", 0.0)])
def test_a_caero1_with_a_non_positive_chord_is_refused(field, new, tmp_path):
    """A CAERO1 written from its trailing edge (negative chords, which Nastran
    refuses) moved the neutral point from 106 % to 231 % MAC silently."""
    parts = dict(BULK)
    line = f16("CAERO1", 1001, 1, 0, 0, 2, 10, None, 1, -0.3, 0.0, 0.0, 1.2, -0.3, 5.0, 0.0, 0.9)
    values = [1001, 1, 0, 0, 2, 10, None, 1, -0.3, 0.0, 0.0, 1.2, -0.3, 5.0, 0.0, 0.9]
    values[11 if field == "X12" else 15] = new
    parts["aero"] = parts["aero"].replace(line, f16("CAERO1", *values))
    deck, mats = write_deck(tmp_path, parts=parts)
    with pytest.raises(flexjax.ModelError, match=f"CAERO1 1001 field {field} = {new:g}: the chord must be"):
        flexjax.read_nastran(deck, matrices=mats, n_modes=8)


def test_implausible_matrices_are_warned_of_with_the_likely_unit_error(small_deck, tmp_path):
    """A stiffness whose grid order is not the deck's leaves a rigid-body
    residual of order 1 against round-off for a consistent deck, and MGG in
    tonnes (/1000) puts the first frequency at 445 Hz: both warned of, by
    name; the consistent deck gives neither warning."""
    model, deck, mats, caught = small_deck
    assert not any("rigid-body" in m or "frequency is" in m for m in caught)
    dense = _matrices.read_h5(mats)
    swap = np.arange(6 * len(GRIDS))
    swap[:6], swap[6:12] = np.arange(6, 12), np.arange(6)  # grids 1 and 2 swapped in KGG
    _matrices.write_h5(tmp_path / "swapped.h5", {"KGG": dense["KGG"][np.ix_(swap, swap)], "MGG": dense["MGG"]})
    with pytest.warns(UserWarning, match=r"KGG does not leave the rigid-body motion .* units or grid order"):
        flexjax.read_nastran(deck, matrices=tmp_path / "swapped.h5", n_modes=8)
    _matrices.write_h5(tmp_path / "tonnes.h5", {"KGG": dense["KGG"], "MGG": dense["MGG"] / 1000.0})
    with pytest.warns(UserWarning, match=r"first elastic frequency is 4\d\d.\d Hz"):
        flexjax.read_nastran(deck, matrices=tmp_path / "tonnes.h5", n_modes=8)
    assert not any("the mass is" in m or "centre of gravity" in m for m in caught)
    for factor, unit in ((1e-3, "tonnes"), (1e3, "grams")):
        _matrices.write_h5(tmp_path / f"{unit}.h5", {"KGG": dense["KGG"], "MGG": dense["MGG"] * factor})
        with pytest.warns(UserWarning, match=rf"the mass is .* kg for a span of .* may be in {unit}"):
            flexjax.read_nastran(deck, matrices=tmp_path / f"{unit}.h5", n_modes=8)


def test_a_centre_of_gravity_outside_the_structure_is_warned_of():
    """Mass offsets in mm with grids in m put the c.g. far outside the
    aircraft; inside the grids' box (with a tenth of margin) is quiet."""
    from flexjax.nastran._read import _check_mass

    grids = np.array([[0.0, -5.0, 0.0], [2.0, 0.0, 0.5], [0.0, 5.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check_mass(500.0, np.array([1.0, 0.0, 0.2]), grids)
    with pytest.warns(UserWarning, match=r"centre of gravity \[1000.0, 0.0, 0.2\] m lies outside"):
        _check_mass(500.0, np.array([1000.0, 0.0, 0.2]), grids)


def test_a_large_deck_is_read_sparse_and_gives_the_dense_methods_modes(tmp_path, monkeypatch):
    """A grillage deck above `DENSE_MODES_MAX_DOF` (lowered here, so that
    the dense reference stays quick): the import keeps KGG sparse (its
    entries a few per cent of the dense matrix), its modes come from
    shift-invert Lanczos and equal the dense method's on the same
    stiffness; a consistent generated deck gives no plausibility warning."""
    pytest.importorskip("pyNastran")
    monkeypatch.setattr(_read, "DENSE_MODES_MAX_DOF", 600)
    deck = flexjax.models.write_grillage_deck(tmp_path, grids=124)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = flexjax.read_nastran(deck.bulk, matrices=deck.matrices, n_modes=12)
    n = model.n_grids
    assert n == deck.grids and 6 * n > _read.DENSE_MODES_MAX_DOF
    assert isinstance(model.stiffness, flexjax.SparseStiffness)
    assert model.stiffness.values.size < 0.1 * (6 * n) ** 2
    K = model.K_gg()
    dense = flexjax.free_free_modes(model.structure, K, 12, damping_ratio=0.02)
    # Either method's round-off: eps times the spread of the eigenvalues (the stiffest DOF's K/M against the
    # first mode's omega^2, the short beam elements' axial stiffness).
    k_d, m_d = np.diagonal(np.asarray(K)), np.diagonal(np.asarray(flexjax.mass_matrix(model.structure)))
    rtol = np.finfo(float).eps * (k_d[m_d > 0] / m_d[m_d > 0]).max() / float(dense.omega[0]) ** 2
    np.testing.assert_allclose(model.modes.frequency_hz, dense.frequency_hz, rtol=rtol)
    np.testing.assert_allclose(model.modes.shapes, dense.shapes, rtol=0,
                               atol=rtol * np.abs(np.asarray(dense.shapes)).max())
    assert 0.5 < float(model.modes.frequency_hz[0]) < 2.0  # the wing's first bending, about 1 Hz
    assert model.aero.panels.n_panels == 480 and model.stations.n_stations == 10
    np.testing.assert_allclose(float(model.structure.total_mass), 40_000.0, rtol=1e-12)


def test_a_deck_too_large_for_memory_is_refused_before_its_matrices_are_read(small_deck, monkeypatch):
    """The import's memory estimate (grids, the matrix files' entries from
    their headers or sizes, the modes) against what the machine has: a
    refusal naming both, before any matrix is read."""
    _, deck, mats, _ = small_deck
    monkeypatch.setattr(_read, "available_memory_bytes", lambda: 1000)
    read = []
    monkeypatch.setattr(_read, "read_matrices", lambda *a: read.append(a))
    with pytest.raises(flexjax.ModelError, match=r"needs about .* GB, and this machine has 1e-06 GB available"):
        flexjax.read_nastran(deck, matrices=mats, n_modes=8)
    assert not read
    entries = sum(a.nnz for a in _matrices.read_h5(mats).values())
    assert _matrices.stored_entries(mats) == entries


def test_the_example_deck_as_a_partner_sends_it_imports_with_warnings_only(tmp_path, monkeypatch):
    """The issue's acceptance: the example deck rearranged as decks arrive,
    its parts behind nested relative INCLUDEs, a CONM2 with a stray field and
    a malformed element card that flexjax does not use, and no AEROS card:
    read from another working directory with the reference chord given, it
    imports with warnings only (naming the cards left out), leaves no file
    behind, and is the same model as the deck as written."""
    deck = flexjax.models.write_example_deck(tmp_path / "sent", boxes="coarse")
    grids, mass, aero, monitors = (p.read_text() for p in deck.bulk)
    lines = aero.splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.startswith("AEROS"))
    aero = "".join(lines[:start] + lines[start + 2:])  # AEROS* and its one continuation
    stray = "CONM2   999991  1001    0       5.0\n" + " " * 8 + "".join(f"{'':8s}" for _ in range(7)) + "     1.0\n"
    folder = tmp_path / "partner"
    (folder / "parts" / "sub").mkdir(parents=True)
    (folder / "grids.bdf").write_text(grids)
    (folder / "parts" / "sub" / "mass.bdf").write_text(mass + stray + "CBAR    1       1       1       nope\n")
    (folder / "parts" / "sub" / "aero.bdf").write_text(aero)
    (folder / "parts" / "sub" / "monitors.bdf").write_text(monitors)
    (folder / "parts" / "all.bdf").write_text("INCLUDE 'sub/mass.bdf'\nINCLUDE 'sub/aero.bdf'\n"
                                               "INCLUDE 'sub/monitors.bdf'\n")
    (folder / "model").mkdir()
    top = folder / "model" / "top.bdf"
    top.write_text("INCLUDE '../grids.bdf'\nINCLUDE '../parts/all.bdf'\n")
    as_written = flexjax.read_nastran(deck.bulk, matrices=deck.matrices, n_modes=8)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    with pytest.raises(flexjax.ModelError, match="no AEROS card"):
        flexjax.read_nastran(top, matrices=deck.matrices, n_modes=8)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read = flexjax.read_nastran(top, matrices=deck.matrices, n_modes=8, reference_chord_m=as_written.aero.chord_m)
    left = [str(w.message) for w in caught if "left out" in str(w.message)]
    assert any("mass.bdf:" in m and "CONM2 999991" in m for m in left) and any("CBAR 1" in m for m in left)
    assert list(elsewhere.iterdir()) == []
    assert read.n_grids == as_written.n_grids and read.stations.names == as_written.stations.names
    np.testing.assert_allclose(read.modes.frequency_hz, as_written.modes.frequency_hz, rtol=1e-12)
    np.testing.assert_allclose(read.aero.panels.corners, as_written.aero.panels.corners, rtol=0, atol=1e-12)
    assert read.aero.chord_m == as_written.aero.chord_m
