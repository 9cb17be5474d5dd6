"""Unsteady aerodynamics: RFA fit, time domain against the frequency-domain DLM."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import flexjax
from flexjax import aero

MACH, U = 0.5, 170.0


@pytest.fixture(scope="module")
def dlm(coarse):
    """DLM matrices of the coarse transport at the default reduced frequencies."""
    k_fit = aero.default_reduced_frequencies(1.2, 14)
    return k_fit, aero.dlm_aic(coarse.aero.panels, MACH,
                               k_fit / (0.5 * coarse.aero.chord_m))


@pytest.fixture(scope="module")
def unsteady(coarse, dlm):
    model = coarse
    system = aero.AeroSystem.from_model(model, MACH)
    k_fit, Q_k = dlm
    rfa = aero.fit_model_rfa(model, system, k_reduced=k_fit, n_poles=16, Q_k=Q_k)
    return model, system, rfa


@pytest.fixture(scope="module")
def input_states(unsteady, dlm):
    """The default nodal RFA: grid rows, 8 poles, lag states per input direction."""
    model, system, _ = unsteady
    k_fit, Q_k = dlm
    return aero.fit_model_rfa(model, system, k_reduced=k_fit, Q_k=Q_k, nodal=True)


def test_rfa_error_small_and_exact_at_zero(unsteady):
    model, system, rfa = unsteady
    assert rfa.error[0] < 1e-12
    assert float(np.max(rfa.error)) < 0.02, rfa.error
    np.testing.assert_allclose(rfa.A0, system.G @ system.Q, rtol=1e-10, atol=1e-10 * float(jnp.abs(rfa.A0).max()))
    assert rfa.A.shape == (16, 6 + model.n_modes, model.aero.panels.n_panels)  # lags per coordinate


@pytest.mark.parametrize("form", ["generalised rows", "input states"])
@pytest.mark.parametrize("k_reduced", [0.07, 0.3, 0.8])
def test_harmonic_motion_time_domain_matches_dlm(unsteady, input_states, k_reduced, form):
    """Prescribed harmonic elastic motion eta = Re(eta_hat e^{i w t}); the
    time-domain forces (RFA lag states integrated by diffrax) in periodic
    steady state against q G Q_jj(ik) w_hat from the DLM at that k, for
    the generalised-row RFA (16 poles) and the default nodal RFA with input
    states (8 poles; k = 0.07 and 0.8 lie between fitted frequencies)."""
    model, system, rfa = unsteady
    rfa = rfa if form == "generalised rows" else input_states
    n = model.n_modes
    b = 0.5 * model.aero.chord_m
    omega = k_reduced * U / b
    eta_hat = np.zeros(n, complex)
    eta_hat[0], eta_hat[2] = 1.0, 0.5j
    re, im = jnp.asarray(eta_hat.real), jnp.asarray(eta_hat.imag)
    loads = aero.UnsteadyAerodynamics(system, rfa, altitude_m=0.0)
    V = jnp.array([U, 0.0, 0.0])

    def motion(t):  # Re(eta_hat e^{i w t}) and its derivatives, in real arithmetic
        c, s = jnp.cos(omega * t), jnp.sin(omega * t)
        eta = re * c - im * s
        return eta, -omega * (re * s + im * c), -omega**2 * eta

    def state(t, x):
        eta, eta_d, _ = motion(t)
        return flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), V, jnp.zeros(3), eta, eta_d, aero=x)

    def rate(t, x, args):
        _, _, eta_dd = motion(t)
        return loads.state_rate(t, state(t, x), None, (jnp.zeros(3), jnp.zeros(3), eta_dd))

    period = 2 * np.pi / omega
    t_settle = 12.0 * b / (U * float(rfa.poles.min())) + 2 * period
    ts = t_settle + jnp.linspace(0.0, 2 * period, 257)[:-1]
    sol = diffrax.diffeqsolve(diffrax.ODETerm(rate), diffrax.Tsit5(), 0.0, float(ts[-1]), None,
                              loads.initial_state(None), saveat=diffrax.SaveAt(ts=ts),
                              stepsize_controller=diffrax.PIDController(rtol=1e-9, atol=1e-12), max_steps=200_000)

    def total(t, x):
        g = loads(t, state(t, x), None)
        acc = jnp.concatenate([jnp.zeros(6), motion(t)[2]])
        return jnp.concatenate([g.force, g.moment, g.modal]) - g.added_mass @ acc

    F = np.asarray(jax.vmap(total)(ts, sol.ys))
    F_hat = 2 * np.mean(F * np.exp(-1j * omega * np.asarray(ts))[:, None], axis=0)
    # Frequency domain: w_hat from the same kinematics, exact DLM matrix.
    theta_hat = np.einsum("pka,a->pk", np.asarray(system.theta_j), eta_hat)
    w_hat = (-np.cross(theta_hat, np.asarray(system.normal)) @ np.asarray(V)
             - np.asarray(system.n_dot_u) @ (1j * omega * eta_hat)) / U
    Q = aero.dlm_aic(model.aero.panels, MACH, [k_reduced / b])[0]
    q = 0.5 * float(aero.isa(0.0).density) * U**2
    F_dlm = q * (np.asarray(system.G) @ (Q @ np.asarray(w_hat)))
    err = np.linalg.norm(F_hat - F_dlm) / np.linalg.norm(F_dlm)
    assert err < 0.03, err


def test_quasi_steady_limit_equals_vlm(unsteady):
    """A steady state (no rates, lag states zero) gives the VLM loads."""
    model, system, rfa = unsteady
    n = model.n_modes
    y = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([U, 0.0, 8.0]), jnp.zeros(3),
                      jnp.zeros(n).at[0].set(3.0), jnp.zeros(n), aero=jnp.zeros(rfa.state_shape))
    qs = aero.QuasiSteadyAerodynamics(system, 0.0)(0.0, y, None)
    us = aero.UnsteadyAerodynamics(system, rfa, 0.0)(0.0, y, None)
    assert_close(us.force, qs.force, 1e-9)
    assert_close(us.moment, qs.moment, 1e-9)
    assert_close(us.modal, qs.modal, 1e-9)


def test_default_aircraft_flies_through_a_vertical_gust(unsteady):
    """The generic transport (coarse panels) through a CS-25 1-cos gust,
    H = 107 m at sea level, with unsteady aerodynamics and full coupling:
    incremental response (gravity balanced by the 1 g trim, not modelled
    here, so the wing's camber is left out too). The peak load factor lies
    near the rigid Pratt estimate and below the quasi-steady result, which
    lacks the lift lag."""
    model, system, rfa = unsteady
    system = system.with_camber_twist(jnp.zeros_like(system.camber_twist))
    n = model.n_modes
    H = 107.0
    u_ds = aero.design_gust_velocity(H, 0.0)
    x_front = float(model.aero.panels.control_point[:, 0].max()) + 5.0
    gust = aero.OneMinusCosineGust(H, u_ds, (0.0, 0.0, -1.0), x_front, U)

    def peak(loads):
        case = flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 2.0,
                                        gravity=False, external=loads)
        r = flexjax.simulate(model, case, n_out=201)
        nz = -(r.V_dot[:, 2] + r.Omega[:, 0] * r.V[:, 1] - r.Omega[:, 1] * r.V[:, 0]) / 9.80665
        return float(nz.max()), r

    dn_unsteady, r = peak(aero.UnsteadyAerodynamics(system, rfa, 0.0, gust=gust))
    dn_quasi, _ = peak(aero.QuasiSteadyAerodynamics(system, 0.0, gust=gust))
    assert r.states.aero.shape == (201,) + rfa.state_shape
    assert float(jnp.abs(r.states.aero[0]).max()) == 0.0
    # Pratt: dn = K_g rho U_ds U a / (2 W/S), K_g = 0.88 mu / (5.3 + mu),
    # mu = 2 (W/S) / (rho c a g), with the aircraft's own lift slope a.
    S, c, g = model.aero.area_m2, model.aero.chord_m, 9.80665
    a = -float(system.GQ[2] @ -system.normal[:, 2]) / S
    wing_loading = float(model.structure.total_mass) * g / S
    mu = 2 * wing_loading / (1.225 * c * a * g)
    pratt = 0.88 * mu / (5.3 + mu) * 1.225 * float(u_ds) * U * a / (2 * wing_loading)
    assert 0.8 * pratt < dn_unsteady < dn_quasi < 1.25 * pratt, (dn_unsteady, dn_quasi, pratt)
    # Elastic modes respond, wing bending first.
    assert float(jnp.abs(r.eta[:, 0]).max()) > 1.0


def test_input_state_rfa_fit(unsteady, input_states, dlm):
    """The default nodal RFA: exact at k = 0 on every panel pattern, below
    3 % of the grid-load matrix (on the input directions) over k = 0-1.2,
    16 minimum-state lags per pole, independent of grids, panels and inputs
    (6 + 3n + 2C + gust patterns), and the generalised matrices are the
    grid rows projected. With as many lags per pole as inputs the fit is
    Roger's on the inputs, and the alternating fit is no worse than the
    truncation of Roger's it starts from."""
    model, system, rfa = unsteady
    nodal = input_states
    assert nodal.error[0] < 1e-12
    assert float(np.max(nodal.error)) < 0.03, nodal.error
    T = aero.nodal_pressure_matrix(model)
    assert_close(nodal.A0, T @ system.Q, 1e-10)
    assert_close(nodal.projection @ nodal.A0, rfa.A0, 1e-10)
    m = nodal.basis.shape[1]
    n, C = model.n_modes, len(system.control_names)
    assert m > 6 + 3 * n + 2 * C and nodal.state_shape == (8 * 16,) and nodal.lag_inputs.shape == (128, m)
    gram = np.asarray(nodal.basis.T @ nodal.basis)  # orthonormal directions, padded with zeros
    assert_close(gram, np.diag(np.round(np.diag(gram))), 1e-12)
    g = nodal.generalised
    assert_close(g.G_lag, nodal.projection @ nodal.A, 1e-12)
    assert_close(g.F1, nodal.projection @ nodal.A1, 1e-12)
    K = aero.motion_patterns(system.normal, system.r_cross_n, system.n_dot_u, system.theta_j, system.control_rotation)
    assert_close(g.E_motion, nodal.lag_inputs @ (nodal.basis.T @ K), 1e-12)
    assert_close(g.F1_motion, g.F1 @ (nodal.basis.T @ K), 1e-12)
    # Roger's form on the inputs as the full-rank case; the alternation improves on its truncation.
    k_fit, Q_k = dlm
    H = np.asarray(aero.nodal_pressure_matrix(model)) @ (np.asarray(Q_k) @ np.asarray(nodal.basis))
    b = 0.5 * model.aero.chord_m
    poles = np.unique(np.asarray(nodal.poles))
    roger = aero.fit_rfa(H, k_fit, b, poles=poles)
    full = aero.fit_minimum_state(H, k_fit, b, poles, m)
    assert full.state_shape == (8 * m,)
    assert_close(full.evaluate(k_fit), roger.evaluate(k_fit), 1e-12)
    truncated = aero.fit_minimum_state(H, k_fit, b, poles, 16, iterations=0)
    alternated = aero.fit_minimum_state(H, k_fit, b, poles, 16, iterations=100)
    assert float(np.max(alternated.error)) < float(np.max(truncated.error))
    # The same fit (the same alternation, 100 steps): the alternation is still moving (about 1e-4 of the
    # error per step here) and amplifies round-off (the fixture's H is formed in another order, under
    # XLA's optimisation level: 0.1-0.25 of a step apart), so the fixture's fit is told apart from the
    # 99-step one by being nearer the 100-step fit than half a step, not by round-off.
    step = np.linalg.norm(np.asarray(alternated.error) - np.asarray(
        aero.fit_minimum_state(H, k_fit, b, poles, 16, iterations=99).error))
    assert np.linalg.norm(np.asarray(nodal.error) - np.asarray(alternated.error)) < 0.5 * step
    # The gust patterns: a vertical gust's delayed normalwash at the highest
    # fitted frequency lies in the span of the input directions.
    k = 1.2 / (0.5 * model.aero.chord_m)
    x = np.asarray(system.control_point[:, 0])
    g = np.asarray(system.normal[:, 2]) * np.exp(-1j * k * x)
    B = np.asarray(nodal.basis)
    assert np.linalg.norm(g - B @ (B.T @ g)) < 1e-5 * np.linalg.norm(g)


def test_input_state_equations_equal_the_panel_wise_normalwash(coarse_trim):
    """The input-state vector field (the motion through its coordinates and
    precomputed patterns, a 1-cos gust in closed form) against the same
    equations written on the panels: the normalwash and its rate from
    `AeroSystem.normalwash_rate`, `u_dot = B' w_dot`, forces `q (G0 w + (b/U)
    F1 u_dot + Phi' D x)` with the lift tilt, lag rates `-(U/b) beta x + E
    u_dot`; on a perturbed state, with accelerations, through the gust."""
    condition = coarse_trim.condition
    system = condition.aero
    rfa = aero.fit_model_rfa(condition.model, system, nodal=True)
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=20.0, rfa=rfa)
    eom = condition.eom
    model = case.aerodynamics.for_integration(eom)
    assert model.gust_sums is not None
    y = case.initial_state(eom)
    key1, key2, key3 = jax.random.split(jax.random.PRNGKey(1), 3)
    n = y.eta.shape[0]
    y = eqx.tree_at(lambda s: (s.V, s.Omega, s.eta, s.eta_dot, s.aero), y, (
        y.V + jnp.array([0.5, 1.0, -2.0]), jnp.array([0.01, -0.02, 0.005]),
        y.eta + 1e-3 * jax.random.normal(key1, (n,)), 1e-2 * jax.random.normal(key2, (n,)),
        1e-3 * jax.random.normal(key3, rfa.state_shape)), is_leaf=lambda x: x is None)
    acc = (jnp.array([0.3, -0.2, -1.0]), jnp.array([0.02, 0.1, -0.03]), 0.5 * jnp.ones(n))
    g, B = rfa.generalised, rfa.basis
    U = float(jnp.linalg.norm(y.V))
    q, b_U = 0.5 * model.density * U**2, rfa.semichord_m / U
    for t in (0.1, 0.2, 0.3):
        deflection = case.aerodynamics.controls(t, y)  # the trim's, held
        wind, wind_rate = case.gust.wind(t, system.control_point[:, 0])
        w, W, rest = system.normalwash_rate(y.V, y.Omega, y.eta, y.eta_dot, deflection, wind,
                                            jnp.zeros_like(deflection), wind_rate)
        w_dot = rest + W @ jnp.concatenate(acc)
        w_gust = system.normal @ case.gust.direction * case.gust.profile(t, system.control_point[:, 0])[0] / U
        assert float(jnp.abs(w_gust).max()) > 1e-3  # in the gust
        V_air = system.relative_velocity(y.V, wind)
        per_component = jnp.einsum("ckp,p->ck", system.tilt, w - w_gust) + g.gust_parts(g.gust_rows @ w_gust)[3]
        expected = (q * (g.G0 @ w + b_U * (g.F1 @ (B.T @ w_dot)) + g.G_lag @ y.aero)
                    + system.lift_tilt_of(q, per_component, V_air, U))
        expected_rate = -(U / rfa.semichord_m) * rfa.poles * y.aero + rfa.lag_inputs @ (B.T @ w_dot)
        loads, rate = model.loads_and_rate(t, y, eom)
        total = jnp.concatenate([loads.force, loads.moment, loads.modal]) - loads.added_mass @ jnp.concatenate(acc)
        assert_close(total, expected, 1e-10)
        assert_close(rate(acc), expected_rate, 1e-10)


def test_nodal_rfa_gives_consistent_unsteady_loads(unsteady):
    """A nodal RFA (lag states per grid DOF): its generalised matrices are the
    projections of the generalised fit, and force summation with unsteady
    aerodynamics satisfies both identities."""
    model, system, rfa = unsteady
    k_fit = np.asarray(rfa.k_reduced)
    b = 0.5 * model.aero.chord_m
    Q_k = aero.dlm_aic(model.aero.panels, MACH, k_fit / b)
    nodal = aero.fit_model_rfa(model, system, k_reduced=k_fit, n_poles=16, Q_k=Q_k, nodal=True, states="rows")
    assert nodal.A.shape == (16, 6 * model.n_grids, model.aero.panels.n_panels)
    for a, g in ((nodal.A0, rfa.A0), (nodal.A1, rfa.A1), (nodal.A[3], rfa.A[3])):
        assert_close(nodal.projection @ a, g, 1e-10)
    eom = flexjax.EOMSystem.from_model(model)
    n = model.n_modes
    gust = aero.OneMinusCosineGust(30.0, 10.0, (0.0, 0.0, -1.0), float(model.aero.panels.control_point[:, 0].max()), U)
    loads_model = aero.UnsteadyAerodynamics(system, nodal, 0.0, gust=gust)
    case = flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 0.6, gravity=False,
                                    external=loads_model)
    # A fixed step, so that both RFA forms are integrated on the same steps.
    run = flexjax.run_case(eom, case, n_out=13, integrator=flexjax.FixedStep(2e-3))
    r = run.result
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
    # The generalised-row RFA flies the same trajectory: its matrices are the
    # nodal ones projected (to 1e-10 above), so the two differ by round-off
    # amplified by the response, far below 1e-8.
    generalised = aero.UnsteadyAerodynamics(system, rfa, 0.0, gust=gust)
    r_gen = flexjax.simulate(eom, flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 0.6,
                                                           gravity=False, external=generalised), n_out=13, integrator=flexjax.FixedStep(2e-3))
    assert_close(r.eta, r_gen.eta, 1e-8)
    with pytest.raises(NotImplementedError, match="nodal=True"):
        aero.UnsteadyAerodynamics(system, rfa, 0.0).nodal(0.0, r.states, eom, (r.V_dot[0], r.Omega_dot[0], r.eta_ddot[0]))


def test_input_states_agree_with_row_state_roger(coarse_trim, dlm):
    """A trimmed 1-cos gust with the default nodal RFA (8 poles, input
    states) against the nodal Roger RFA with 16 poles and row states (about
    40x the states): peak wing-root shear and bending within 1 %, and the
    loads identities to 1e-8 with unsteady aerodynamics."""
    trim = coarse_trim
    model, system = trim.condition.model, trim.condition.aero
    k_fit, Q_k = dlm
    fast = aero.fit_model_rfa(model, system, k_reduced=k_fit, Q_k=Q_k, nodal=True)
    roger = aero.fit_model_rfa(model, system, k_reduced=k_fit, Q_k=Q_k, nodal=True, n_poles=16, states="rows")
    assert np.prod(roger.state_shape) > 3 * np.prod(fast.state_shape)
    peaks = []
    for rfa in (fast, roger):
        run = flexjax.run_case(flexjax.cases.gust_encounter(trim, gradient_m=40.0, rfa=rfa, duration=0.8),
                               n_out=81, integrator=flexjax.FixedStep(4e-3))
        assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
        root = np.asarray(run.station("wing_right_00"))
        peaks.append(np.abs(root - root[0]).max(axis=0))  # the gust increment, per component
    fz_mx = [2, 3]
    np.testing.assert_allclose(peaks[0][fz_mx], peaks[1][fz_mx], rtol=0.01)


def test_rfa_saved_in_and_loaded_from_the_model_file(unsteady, input_states, tmp_path):
    """A fitted nodal RFA round-trips through the model file exactly, is
    projected on the loading model's modes, and a Mach number without one is
    refused by name."""
    model, system, rfa = unsteady
    path = tmp_path / "model.h5"
    flexjax.save_model(model, path)
    aero.save_rfa(path, input_states, MACH)
    aero.save_rfa(path, rfa, MACH)  # the generalised rows beside it
    loaded = aero.load_rfa(path, flexjax.load_model(path), system)
    for name in ("A0", "A1", "A", "poles", "basis", "projection"):
        np.testing.assert_array_equal(np.asarray(getattr(loaded, name)), np.asarray(getattr(input_states, name)))
    for a, b in zip(jax.tree_util.tree_leaves(loaded.generalised), jax.tree_util.tree_leaves(input_states.generalised)):
        assert_close(a, b, 1e-12)
    assert loaded.semichord_m == input_states.semichord_m
    assert aero.load_rfa(path, model, system, nodal=False).A.shape == rfa.A.shape
    other = aero.AeroSystem.from_model(model, 0.7, Q=system.Q)
    with pytest.raises(flexjax.ModelError, match="no nodal RFA at Mach 0.7"):
        aero.load_rfa(path, model, other)
