"""Trim, maneuvers and force-summation loads."""

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax import loads

G = 9.80665


@pytest.mark.parametrize("n_z", [1.0, 1.67])
def test_trim_residual_and_load_factor(coarse, n_z):
    condition = flexjax.FlightCondition(coarse, 0.5, 0.0, load_factor=n_z,
                                        extra_loads=flexjax.models.transport_aero_correction(coarse, 0.5))
    tr = flexjax.trim(condition)
    assert tr.condition is condition
    assert tr.residual < 1e-8
    assert abs(tr.load_factor - n_z) < 1e-12
    # Independently: the accelerations of the trimmed state vanish and the
    # specific force along -z is n_z g.
    r = flexjax.simulate(flexjax.cases.roll_maneuver(tr, aileron_deg=0.0, duration=0.2), n_out=3,
                         integrator=flexjax.Adaptive(rtol=1e-10, atol=1e-10))
    assert float(jnp.abs(r.V_dot[0]).max()) < 1e-8 and float(jnp.abs(r.Omega_dot[0]).max()) < 1e-10
    assert float(jnp.abs(r.eta_ddot[0]).max()) < 1e-7
    g_b = flexjax.body_to_earth(r.quaternion[0]).T @ jnp.array([0.0, 0, G])
    specific = r.V_dot[0] + jnp.cross(r.Omega[0], r.V[0]) - g_b
    np.testing.assert_allclose(-specific[2] / G, n_z, rtol=1e-9)
    assert 0 < float(tr.thrust_N) < 0.4 * G * float(coarse.structure.total_mass)


def test_no_trim_raises_with_the_limit(coarse_condition):
    pull_up = flexjax.FlightCondition(coarse_condition.model, 0.5, 0.0, load_factor=1.67,
                                      extra_loads=coarse_condition.extra_loads)
    with pytest.raises(flexjax.TrimError, match=r"pitch command \[deg\] -\d+\.\d+ needed, limit \+-1"):
        flexjax.trim(pull_up, pitch_limit_deg=1.0)
    # The surfaces' own travel (ControlSetup.limits_deg): the elevator cannot push -1 g this slowly.
    with pytest.raises(flexjax.TrimError, match=r"elevator_right \d+\.\d+ deg needed, limits -30..15 deg"):
        model = coarse_condition.model
        push = flexjax.FlightCondition(model, 0.35, 6000.0, load_factor=-1.0,
                                       extra_loads=flexjax.models.transport_aero_correction(model, 0.35, 6000.0))
        flexjax.trim(push, pitch_limit_deg=90.0, alpha_limit_deg=30.0)
    slow = flexjax.FlightCondition(coarse_condition.model, 0.21, 0.0, load_factor=2.5)
    with pytest.raises(flexjax.TrimError, match=r"n_z = 2.5, U = 71.5 m/s"):
        flexjax.trim(slow)


def test_a_condition_at_another_load_factor_trims_as_one_built_for_it(coarse_condition):
    """`with_load_factor` keeps the systems (the campaign builds one
    condition per flight point and trims it at each load factor) and trims
    as a condition built afresh at that load factor."""
    model = coarse_condition.model
    fresh = flexjax.FlightCondition(model, 0.5, 0.0, load_factor=2.0, extra_loads=coarse_condition.extra_loads)
    kept = coarse_condition.with_load_factor(2.0)
    assert kept.aero is coarse_condition.aero and float(kept.load_factor) == 2.0
    a, b = flexjax.trim(fresh), flexjax.trim(kept)
    for x, y in ((a.alpha, b.alpha), (a.pitch, b.pitch), (a.thrust_N, b.thrust_N)):
        np.testing.assert_allclose(float(y), float(x), rtol=1e-10, atol=1e-12)
    with pytest.raises(flexjax.InputError, match="load_factor"):
        coarse_condition.with_load_factor(float("nan"))


def test_trim_needs_a_control_setup(coarse):
    bare = flexjax.Model(coarse.structure, coarse.modes, coarse.stiffness, "bare", aero=coarse.aero)
    with pytest.raises(ValueError, match="no ControlSetup"):
        flexjax.trim(flexjax.FlightCondition(bare, 0.5))
    with pytest.raises(flexjax.ModelError, match=r"\['flap'\] that the model's panels do not have"):
        flexjax.Model(coarse.structure, coarse.modes, aero=coarse.aero,
                      control_setup=flexjax.ControlSetup(pitch=["flap"], engine_grids=[4001]))


@pytest.fixture(scope="module")
def roll(coarse):
    condition = flexjax.FlightCondition(coarse, 0.5, 0.0, load_factor=1.67,
                                        extra_loads=flexjax.models.transport_aero_correction(coarse, 0.5))
    return {c: flexjax.run_case(flexjax.cases.roll_maneuver(flexjax.trim(condition, coupling=c), duration=5.0,
                                                            label=f"roll_{c}"), coupling=c, n_out=51)
            for c in ("full", "none")}


def test_force_summation_identities(coarse, roll):
    run = roll["full"]
    r = run.result
    eom = flexjax.EOMSystem.from_model(coarse)
    assert float(jnp.abs(r.Omega[:, 0]).max()) > 0.2  # a real roll
    assert run.loads_method == "fsm"
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
    # The same by the lower-level functions.
    case = flexjax.cases.roll_maneuver(flexjax.trim(flexjax.FlightCondition(coarse, 0.5, 0.0, load_factor=1.67,
                                       extra_loads=flexjax.models.transport_aero_correction(coarse, 0.5))),
                                       duration=5.0)
    ext = loads.external_nodal_loads(case.loads, eom, r)
    L = loads.nodal_loads(eom, r, ext)
    np.testing.assert_allclose(L, run.nodal_loads, rtol=1e-9, atol=1e-9 * float(jnp.abs(L).max()))
    conventional = loads.residuals(eom, r, loads.nodal_loads(eom, r, ext, method="conventional"))
    assert float(conventional["elastic"].max()) > 1e-4  # not consistent with the coupled EOM
    assert roll["none"].loads_method == "conventional"
    # Mode displacement: Phi_E' K_gg Phi eta = K_EE eta.
    mdm = loads.nodal_loads(eom, r, method="mdm", K_gg=coarse.K_gg())
    np.testing.assert_allclose(jnp.einsum("nka,tnk->ta", eom.shapes, mdm), r.eta @ eom.tensors.K_EE.T,
                               rtol=1e-9, atol=1e-6 * float(jnp.abs(r.eta @ eom.tensors.K_EE).max()))


def test_inertia_relief_wing_root_shear(coarse):
    """Rigid aircraft, no aero, a force n m g upward at the c.g.: it
    accelerates uniformly and the wing root carries the outboard mass times
    n g, downward (body z)."""
    rigid = flexjax.Model(coarse.structure, coarse.modes.truncated(0), coarse.stiffness, "rigid",
                          stations=coarse.stations)
    k = int(rigid.structure.index_of(flexjax.models.WING_ROOT_GRID)[0])
    m, n_z = float(rigid.structure.total_mass), 2.5
    F = jnp.array([0.0, 0.0, -n_z * m * G])
    r_k = rigid.structure.position[k]  # the c.g. is the origin
    P = jnp.zeros((rigid.n_grids, 6)).at[k, :3].set(F).at[k, 3:].set(-jnp.cross(r_k, F))
    case = flexjax.cases.FreeFlight([170.0, 0, 0], [0.0, 0, 0], jnp.zeros(0), jnp.zeros(0), 0.5,
                                    external=flexjax.NodalLoads(lambda t, y: P))
    run = flexjax.run_case(rigid, case, n_out=6)
    assert float(jnp.abs(run.result.Omega_dot).max()) < 1e-12
    for side in ("right", "left"):
        i = rigid.stations.index(f"wing_{side}_00")
        m_out = float(rigid.structure.mass @ rigid.stations.outboard[i])
        S = run.station(f"wing_{side}_00")
        np.testing.assert_allclose(S[:, 2], m_out * n_z * G, rtol=1e-10)
        np.testing.assert_allclose(S[:, :2], 0.0, atol=1e-6 * m_out * G)


def test_symmetric_gust_gives_mirror_loads_and_no_roll(coarse_trim):
    run = flexjax.run_case(flexjax.cases.gust_encounter(coarse_trim, gradient_m=60.0), n_out=61)
    r = run.result
    assert float(jnp.abs(r.Omega[:, jnp.array([0, 2])]).max()) < 1e-9 and float(jnp.abs(r.euler[:, 0]).max()) < 1e-9
    mirror = np.array([1, -1, 1, -1, 1, -1])  # Fx Fy Fz Mx My Mz under y -> -y
    for k in range(12):
        a, b = np.asarray(run.station(f"wing_right_{k:02d}")), np.asarray(run.station(f"wing_left_{k:02d}"))
        np.testing.assert_allclose(a, b * mirror[None, :], rtol=1e-7, atol=1e-7 * np.abs(a).max())
    fz_root = np.asarray(run.station("wing_right_00"))[:, 2]
    assert fz_root.min() < 1.3 * fz_root[0]  # the gust loads the wing up (Fz more negative)


def test_coupled_and_uncoupled_agree_without_rates_or_deformation(coarse):
    eom = flexjax.EOMSystem.from_model(coarse)
    n = coarse.n_modes
    rng = np.random.default_rng(0)
    V = jnp.array([170.0, 3.0, 9.0])
    F, M = jnp.asarray(rng.normal(size=3)) * 1e5, jnp.asarray(rng.normal(size=3)) * 1e6
    Q = jnp.asarray(rng.normal(size=n)) * 1e4
    zero = jnp.zeros(n)
    full = flexjax.accelerations(eom, V, jnp.zeros(3), zero, zero, force=F, moment=M, modal_force=Q)
    none = flexjax.accelerations(eom, V, jnp.zeros(3), zero, zero, force=F, moment=M, modal_force=Q, coupling="none")
    for a, b in zip(full, none):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    g_b = jnp.array([0.0, 0.0, G])
    fsm = loads.inertial_nodal_loads(eom, V, jnp.zeros(3), zero, zero, *full, g_b, coupled=True)
    conv = loads.inertial_nodal_loads(eom, V, jnp.zeros(3), zero, zero, *full, g_b, coupled=False)
    np.testing.assert_allclose(fsm, conv, rtol=1e-10, atol=1e-9)


def test_roll_differences_follow_the_seed(roll):
    """Lateral loads at pylons and on the fuselage change with coupling much
    more than the vertical wing shear does ([R] section V)."""
    peaks = {c: np.abs(np.asarray(run.station_loads)).max(axis=0) for c, run in roll.items()}
    rel = np.abs(peaks["full"] - peaks["none"]) / peaks["none"]
    names = roll["full"].station_names
    fz_wing = max(rel[names.index(f"wing_right_{k:02d}"), 2] for k in range(8))
    fy_lateral = max(rel[names.index(n), 1] for n in ("pylon_right_inner", "pylon_left_inner", "fuselage_09"))
    assert fz_wing < 0.01 < fy_lateral


def test_results_file_is_self_contained(coarse, roll, tmp_path):
    run = roll["full"]
    path = tmp_path / "results.h5"
    flexjax.save_model(coarse, path)
    assert run.save(path, "roll") == "/cases/roll"
    again = flexjax.load_model(path)
    system = flexjax.EOMSystem.from_model(again)
    n_t, n_s, n_c = len(run.t), len(run.station_names), len(run.control_names)
    with h5py.File(path) as f:
        g = f["cases/roll"]
        assert g.attrs["coupling"] == "full" and g.attrs["loads_method"] == "fsm"
        eta, eta_dot, nodal = g["states/eta"][()], g["states/eta_dot"][()], g["nodal_loads"][()]
        assert g["stations/loads"].shape == (n_t, n_s, 6) and n_s == coarse.stations.n_stations
        assert g["controls/deflection"].shape == (n_t, n_c) and n_c == len(coarse.aero.panels.control_names)
        assert float(g["residuals/elastic"][()].max()) < 1e-8
    t = system.tensors
    lhs = np.einsum("nka,tnk->ta", np.asarray(system.shapes), nodal)
    rhs = eta @ np.asarray(t.K_EE).T + eta_dot @ np.asarray(t.B_EE).T
    assert np.linalg.norm(lhs - rhs) / np.linalg.norm(rhs) < 1e-8


def test_checked_pitch_maneuver_pitches_nose_up(coarse_trim):
    # (Yaws both ways and lateral gusts: test_cli_campaign.py::test_campaign_command_flies_every_dimension.)
    pitch = flexjax.simulate(flexjax.cases.checked_pitch_maneuver(coarse_trim, duration=3.0), n_out=31)
    assert float(pitch.Omega[:, 1].max()) > 0.02  # nose-up pitch rate


def test_a_trimmed_case_flies_only_on_its_own_model(coarse_trim, transport):
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.2)
    with pytest.raises(ValueError, match="not the model given"):
        flexjax.simulate(transport, case)


def test_load_factor_in_every_result(coarse_trim, tmp_path):
    """n_z = 1 in the 1 g trim, rises in an upward gust, stored in the case
    file, the sweep file and the envelope; n = 0 in free fall."""
    gust = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=1.0)
    run = flexjax.run_case(gust, n_out=41, integrator=flexjax.FixedStep(5e-3))
    n = np.asarray(run.load_factor)
    # The trim flies n_z = 1 in body axes at pitch attitude alpha with the
    # pitch rate that keeps it: the force balances m (g + Omega x V), n_x = tan(alpha).
    np.testing.assert_allclose(n[0], [np.tan(float(coarse_trim.alpha)), 0.0, 1.0], atol=1e-6)
    assert n[:, 2].max() > 1.2
    run.save(tmp_path / "case.h5")
    with h5py.File(tmp_path / "case.h5") as f:
        np.testing.assert_array_equal(f[f"cases/{gust.name}/load_factor"][()], n)
    flexjax.sweep([gust], tmp_path / "sweep.h5", n_out=41, integrator=flexjax.FixedStep(5e-3), progress=False)
    data = flexjax.SweepFile.read(tmp_path / "sweep.h5")
    np.testing.assert_allclose(data.load_factor[0], n, rtol=1e-9, atol=1e-12)
    env = data.envelope()
    s, c = 0, 2
    case, t = env["max"]["case"][s, c], np.argmin(np.abs(data.time[0] - env["max"]["time"][s, c]))
    np.testing.assert_allclose(env["max"]["load_factor"][s, c], data.load_factor[case, t])
    model = coarse_trim.condition.model
    fall = flexjax.cases.FreeFlight([150.0, 0, 0], [0.0, 0, 0], jnp.zeros(model.n_modes), jnp.zeros(model.n_modes), 0.5)
    free = flexjax.run_case(model, fall, n_out=5)
    np.testing.assert_allclose(free.load_factor, 0.0, atol=1e-9)


def test_rigid_trim_says_what_it_leaves_out(coarse_condition, coarse_trim):
    """A flexible trim balances the elastic equations too (elastic residual
    ~0); a rigid trim leaves them out and reports how far off they are."""
    rigid = flexjax.trim(coarse_condition, flexible=False)
    assert rigid.residual < 1e-8 and float(jnp.abs(rigid.state.eta).max()) == 0.0
    scale = float(rigid.elastic_residual)
    assert float(coarse_trim.elastic_residual) < 1e-8 * scale
    assert scale > 1e-3
