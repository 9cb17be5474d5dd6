"""Trim, maneuvers and force-summation loads."""

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax import aero, loads

MACH, ALT = 0.5, 0.0


@pytest.fixture(scope="module")
def setup():
    model = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=12)
    system = aero.AeroSystem.from_model(model, MACH)
    eom = flexjax.EOMSystem.from_model(model)
    U = MACH * float(aero.isa(ALT).speed_of_sound)
    drag = flexjax.models.transport_aero_correction(model, MACH, ALT)
    return model, system, eom, U, drag


@pytest.mark.parametrize("n_z", [1.0, 1.67])
def test_trim_residual_and_load_factor(setup, n_z):
    model, system, eom, U, drag = setup
    tr = flexjax.trim(model, system, airspeed=U, altitude_m=ALT, load_factor=n_z, extra_loads=drag, eom_system=eom)
    assert tr.residual < 1e-8
    assert abs(tr.load_factor - n_z) < 1e-12
    # Independently: the accelerations of the trimmed state vanish and the
    # specific force along -z is n_z g.
    case = flexjax.cases.roll_maneuver(tr, system, model.aero.panels.control_names, aileron_deg=0.0, extra=drag,
                                       duration=0.2)
    r = flexjax.simulate(eom, case, n_out=3, rtol=1e-10, atol=1e-10)
    assert float(jnp.abs(r.V_dot[0]).max()) < 1e-8 and float(jnp.abs(r.Omega_dot[0]).max()) < 1e-10
    assert float(jnp.abs(r.eta_ddot[0]).max()) < 1e-7
    g_b = flexjax.body_to_earth(r.quaternion[0]).T @ jnp.array([0.0, 0, 9.80665])
    specific = r.V_dot[0] + jnp.cross(r.Omega[0], r.V[0]) - g_b
    np.testing.assert_allclose(-specific[2] / 9.80665, n_z, rtol=1e-9)
    assert 0 < float(tr.thrust_N) < 0.4 * 9.80665 * float(model.structure.total_mass)


def test_no_trim_raises_with_the_limit(setup):
    model, system, eom, U, drag = setup
    with pytest.raises(flexjax.TrimError, match=r"elevator \[deg\] -\d+\.\d+ needed, limit \+-5"):
        flexjax.trim(model, system, airspeed=U, load_factor=1.0, elevator_limit_deg=5.0, eom_system=eom)
    with pytest.raises(flexjax.TrimError, match=r"n_z = 2.5, U = 70.0 m/s"):
        flexjax.trim(model, system, airspeed=70.0, load_factor=2.5, eom_system=eom)


@pytest.fixture(scope="module")
def roll(setup):
    model, system, eom, U, drag = setup
    out = {}
    for coupling in ("full", "none"):
        tr = flexjax.trim(model, system, airspeed=U, altitude_m=ALT, load_factor=1.67, coupling=coupling,
                          extra_loads=drag, eom_system=eom)
        case = flexjax.cases.roll_maneuver(tr, system, model.aero.panels.control_names, extra=drag,
                                           duration=5.0, label=f"roll_{coupling}")
        r = flexjax.simulate(eom, case, coupling=coupling, n_out=51)
        out[coupling] = (case, r, loads.external_nodal_loads(case.loads, eom, r))
    return out


def test_force_summation_identities(setup, roll):
    model, system, eom, U, drag = setup
    case, r, ext = roll["full"]
    assert float(jnp.abs(r.Omega[:, 0]).max()) > 0.2  # a real roll
    L = loads.nodal_loads(eom, r, ext, method="fsm")
    res = loads.residuals(eom, r, L)
    assert float(res["elastic"].max()) < 1e-8 and float(res["rigid"].max()) < 1e-8
    conventional = loads.residuals(eom, r, loads.nodal_loads(eom, r, ext, method="conventional"))
    assert float(conventional["elastic"].max()) > 1e-4  # not consistent with the coupled EOM
    # Mode displacement: Phi_E' K_gg Phi eta = K_EE eta.
    mdm = loads.nodal_loads(eom, r, method="mdm", K_gg=model.K_gg())
    np.testing.assert_allclose(jnp.einsum("nka,tnk->ta", eom.shapes, mdm), r.eta @ eom.tensors.K_EE.T,
                               rtol=1e-9, atol=1e-6 * float(jnp.abs(r.eta @ eom.tensors.K_EE).max()))


def test_inertia_relief_wing_root_shear(setup):
    """Rigid aircraft, no aero, a force n m g upward at the c.g.: it
    accelerates uniformly and the wing root carries the outboard mass times
    n g, downward (body z)."""
    model, system, eom, U, drag = setup
    rigid = flexjax.Model(model.structure, model.modes.truncated(0), model.stiffness, "rigid",
                          stations=model.stations)
    eom0 = flexjax.EOMSystem.from_model(rigid)
    k = int(rigid.structure.index_of(1009)[0])
    m, n_z = float(rigid.structure.total_mass), 2.5
    F = jnp.array([0.0, 0.0, -n_z * m * 9.80665])
    r_k = rigid.structure.position[k]  # the c.g. is the origin
    P = jnp.zeros((rigid.n_grids, 6)).at[k, :3].set(F).at[k, 3:].set(-jnp.cross(r_k, F))
    case = flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(0), jnp.zeros(0), 0.5,
                                    external=flexjax.NodalLoads(lambda t, y: P))
    r = flexjax.simulate(eom0, case, n_out=6)
    assert float(jnp.abs(r.Omega_dot).max()) < 1e-12
    L = loads.nodal_loads(eom0, r, jnp.broadcast_to(P, (6,) + P.shape), method="fsm")
    S = rigid.stations.history(eom0.grid_position, L)
    for side in ("right", "left"):
        i = rigid.stations.index(f"wing_{side}_00")
        m_out = float(rigid.structure.mass @ rigid.stations.outboard[i])
        np.testing.assert_allclose(S[:, i, 2], m_out * n_z * 9.80665, rtol=1e-10)
        np.testing.assert_allclose(S[:, i, :2], 0.0, atol=1e-6 * m_out * 9.80665)


def test_symmetric_gust_gives_mirror_loads_and_no_roll(setup):
    model, system, eom, U, drag = setup
    tr = flexjax.trim(model, system, airspeed=U, altitude_m=ALT, load_factor=1.0, extra_loads=drag, eom_system=eom)
    case = flexjax.cases.gust_encounter(tr, system, model.aero.panels.control_names, gradient_m=60.0, extra=drag)
    r = flexjax.simulate(eom, case, n_out=61)
    assert float(jnp.abs(r.Omega[:, [0, 2]]).max()) < 1e-9 and float(jnp.abs(r.euler[:, 0]).max()) < 1e-9
    L = loads.nodal_loads(eom, r, loads.external_nodal_loads(case.loads, eom, r))
    S = np.asarray(model.stations.history(eom.grid_position, L))
    mirror = np.array([1, -1, 1, -1, 1, -1])  # Fx Fy Fz Mx My Mz under y -> -y
    st = model.stations
    for k in range(12):
        a, b = S[:, st.index(f"wing_right_{k:02d}")], S[:, st.index(f"wing_left_{k:02d}")]
        np.testing.assert_allclose(a, b * mirror, rtol=1e-7, atol=1e-7 * np.abs(a).max())
    fz_root = S[:, st.index("wing_right_00"), 2]
    assert fz_root.min() < 1.3 * fz_root[0]  # the gust loads the wing up (Fz more negative)


def test_coupled_and_uncoupled_agree_without_rates_or_deformation(setup):
    model, system, eom, U, drag = setup
    n = model.n_modes
    rng = np.random.default_rng(0)
    V = jnp.array([U, 3.0, 9.0])
    F, M = jnp.asarray(rng.normal(size=3)) * 1e5, jnp.asarray(rng.normal(size=3)) * 1e6
    Q = jnp.asarray(rng.normal(size=n)) * 1e4
    zero = jnp.zeros(n)
    full = flexjax.accelerations(eom, V, jnp.zeros(3), zero, zero, force=F, moment=M, modal_force=Q)
    none = flexjax.accelerations(eom, V, jnp.zeros(3), zero, zero, force=F, moment=M, modal_force=Q, coupling="none")
    for a, b in zip(full, none):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    g_b = jnp.array([0.0, 0.0, 9.80665])
    fsm = loads.inertial_nodal_loads(eom, V, jnp.zeros(3), zero, zero, *full, g_b, coupled=True)
    conv = loads.inertial_nodal_loads(eom, V, jnp.zeros(3), zero, zero, *full, g_b, coupled=False)
    np.testing.assert_allclose(fsm, conv, rtol=1e-10, atol=1e-9)


def test_roll_differences_follow_the_seed(setup, roll):
    """Lateral loads at pylons and on the fuselage change with coupling much
    more than the vertical wing shear does (seed, section V)."""
    model, system, eom, U, drag = setup
    peaks = {}
    for c, method in (("full", "fsm"), ("none", "conventional")):
        case, r, ext = roll[c]
        L = loads.nodal_loads(eom, r, ext, method=method)
        peaks[c] = np.abs(np.asarray(model.stations.history(eom.grid_position, L))).max(axis=0)
    rel = np.abs(peaks["full"] - peaks["none"]) / peaks["none"]
    st = model.stations
    fz_wing = max(rel[st.index(f"wing_right_{k:02d}"), 2] for k in range(8))
    fy_lateral = max(rel[st.index(n), 1] for n in ("pylon_right_inner", "pylon_left_inner", "fuselage_09"))
    assert fz_wing < 0.01 < fy_lateral


def test_results_file_is_self_contained(setup, roll, tmp_path):
    model, system, eom, U, drag = setup
    case, r, ext = roll["full"]
    L = loads.nodal_loads(eom, r, ext)
    S = model.stations.history(eom.grid_position, L)
    path = tmp_path / "results.h5"
    flexjax.save_model(model, path)
    controls = jax.vmap(case.controls)(r.t)
    r.save(path, "roll", controls=controls, control_names=model.aero.panels.control_names,
           station_loads=S, station_names=model.stations.names, nodal_loads=L, loads_method="fsm")
    again = flexjax.load_model(path)
    system2 = flexjax.EOMSystem.from_model(again)
    with h5py.File(path) as f:
        g = f["cases/roll"]
        assert g.attrs["coupling"] == "full" and g.attrs["loads_method"] == "fsm"
        eta, eta_dot, nodal = g["states/eta"][()], g["states/eta_dot"][()], g["nodal_loads"][()]
        assert g["stations/loads"].shape == (51, model.stations.n_stations, 6)
        assert g["controls/deflection"].shape == (51, len(model.aero.panels.control_names))
    t = system2.tensors
    lhs = np.einsum("nka,tnk->ta", np.asarray(system2.shapes), nodal)
    rhs = eta @ np.asarray(t.K_EE).T + eta_dot @ np.asarray(t.B_EE).T
    assert np.linalg.norm(lhs - rhs) / np.linalg.norm(rhs) < 1e-8


def test_maneuver_cases_run(setup):
    model, system, eom, U, drag = setup
    tr = flexjax.trim(model, system, airspeed=U, altitude_m=ALT, load_factor=1.0, extra_loads=drag, eom_system=eom)
    names = model.aero.panels.control_names
    pitch = flexjax.simulate(eom, flexjax.cases.checked_pitch_maneuver(tr, system, names, extra=drag, duration=3.0), n_out=31)
    assert float(pitch.Omega[:, 1].max()) > 0.02  # nose-up pitch rate
    yaw = flexjax.simulate(eom, flexjax.cases.yaw_maneuver(tr, system, names, extra=drag, duration=3.0), n_out=31)
    assert float(yaw.Omega[:, 2].min()) < -0.01  # rudder trailing edge left: nose left
    lateral = flexjax.simulate(eom, flexjax.cases.gust_encounter(tr, system, names, gradient_m=30.0, lateral=True,
                                                                 extra=drag), n_out=31)
    assert float(jnp.abs(lateral.V[:, 1]).max()) > 0.01
