"""Linearisation of the vector field about a trim (issue 16, first part):
against the nonlinear simulation, and the rigid aircraft's flight modes
against a textbook linear model built by hand from the same derivatives."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import trapezoid

import flexjax
from flexjax.cases import gust_encounter

DT = 4e-3


@pytest.fixture(scope="module")
def linear(coarse_trim):
    return flexjax.linearize(coarse_trim)


def test_the_trim_is_an_equilibrium_and_the_names_fit(linear, coarse_trim):
    X = linear.A.shape[0]
    assert len(linear.state_names) == X and linear.B.shape == (X, 2 * linear.n_controls + 2 * linear.n_panels)
    assert len(linear.output_names) == linear.C.shape[0] == linear.y0.shape[0]
    assert linear.output_names[-1] == "nz"
    np.testing.assert_allclose(linear.y0[-1], 1.0, atol=1e-6)  # 1 g


# Unsteady aerodynamics (the RFA's lag states as states): test_flutter.py checks the linear model's roots
# against the nonlinear simulation; the second-order check here took 0.18 % and a ratio of 2.00 with them.
@pytest.mark.parametrize("lateral, unsteady", [(False, False), (True, False)], ids=["vertical", "lateral"])
def test_small_gust_response_equals_the_nonlinear_one_to_second_order(lateral, unsteady, coarse, coarse_trim):
    """A 1-cos gust of amplitude a: the nonlinear loads minus the trim's and
    the linear model's response differ by O(a^2), so the difference relative
    to the response halves when a halves. Unsteady: the nodal RFA's lag
    states are states of the linear model."""
    rfa = flexjax.aero.fit_model_rfa(coarse, coarse_trim.condition.aero, nodal=True) if unsteady else None
    linear = flexjax.linearize(coarse_trim, lateral=lateral, rfa=rfa)
    gust = gust_encounter(coarse_trim, gradient_m=40.0, lateral=lateral, duration=1.0, rfa=rfa)
    ts = jnp.linspace(0.0, 1.0, 51)
    errors = []
    for scale in (0.2, 0.1):
        case = eqx.tree_at(lambda c: c.gust.velocity, gust, scale * gust.gust.velocity)
        run = flexjax.run_case(case, t_out=ts, integrator=flexjax.FixedStep(DT))
        nonlinear = jnp.concatenate([run.station_loads.reshape(len(ts), -1), run.load_factor], axis=1)
        _, y = linear.gust_response(case.gust, ts, integrator=flexjax.FixedStep(DT))
        response = nonlinear - linear.y0[None, :]
        errors.append(float(jnp.linalg.norm(response - y) / jnp.linalg.norm(response)))
    assert errors[0] < 0.05  # the linear model is the response
    assert 1.6 < errors[0] / errors[1] < 2.4, errors  # and the difference is second order


def test_gust_transfer_with_exact_delays_equals_the_transform_of_the_time_response(linear, coarse_trim):
    """H(s) with the exact panel delays against the Laplace transform of the
    linear time response to a 1-cos gust in which each panel meets its own
    profile, at s = sigma + i omega: the weight exp(-sigma t) makes the 20 s
    window exact to exp(-sigma 20 s) = 5e-5 despite the slow phugoid, and
    the trapezoid rule on 5 ms steps is good to (omega dt)^2 / 12 = 4e-5."""
    gust = gust_encounter(coarse_trim, gradient_m=107.0, duration=20.0).gust
    ts = jnp.linspace(0.0, 20.0, 4001)
    _, y = linear.gust_response(gust, ts, integrator=flexjax.FixedStep(5e-3))
    s = 0.5 + 1j * np.array([0.0, 1.0, 2.0, 4.0])
    t = np.asarray(ts)
    # The gust at the reference point (the foremost control point), which H refers to.
    u_ref = np.asarray(gust.profile(ts, jnp.full_like(ts, jnp.max(linear.panel_x)))[0])
    transform = lambda f: trapezoid(f[None, :] * np.exp(-s[:, None] * t[None, :]), t, axis=1)
    rows = [linear.output_names.index(k) for k in ("wing_right_00.Mx", "wing_right_00.Fz", "nz")]
    H = np.asarray(linear.gust_transfer(s))[:, rows]
    expected = np.stack([transform(np.asarray(y[:, r])) for r in rows], axis=1) / transform(u_ref)[:, None]
    np.testing.assert_allclose(H, expected, rtol=1e-3)
    # The frequency response is the transfer function on the imaginary axis.
    np.testing.assert_allclose(linear.gust_frequency_response(np.array([2.0])), linear.gust_transfer(np.array([2j])))


def rigid_textbook_eigenvalues(trim):
    """Longitudinal (u, w, q, theta) and lateral (v, p, r, phi) body-axis
    equations at the c.g. (Etkin and Reid, ch. 4), level flight, with the
    dimensional derivatives of the case's external loads (aerodynamics,
    thrust, database) at the trim by autodiff, about the c.g."""
    case = gust_encounter(trim, gradient_m=107.0, duration=1.0)
    case = eqx.tree_at(lambda c: c.gust.velocity, case, 0.0)
    system = trim.condition.eom
    t = system.tensors
    m = float(t.mass)
    r_cg = t.c0 / t.mass
    J = np.asarray(t.J0 - t.mass * (jnp.dot(r_cg, r_cg) * jnp.eye(3) - jnp.outer(r_cg, r_cg)))  # about the c.g.
    y0 = trim.state
    loads = case.loads

    def forces(v_cg, omega):
        V = v_cg - jnp.cross(omega, r_cg)  # the origin's velocity
        f = loads(0.0, eqx.tree_at(lambda y: (y.V, y.Omega), y0, (V, omega)), system)
        return jnp.concatenate([f.force, f.moment - jnp.cross(r_cg, f.force)])

    V0 = y0.V + jnp.cross(y0.Omega, r_cg)
    dV, dO = jax.jacfwd(forces, argnums=(0, 1))(V0, y0.Omega)
    F = np.concatenate([np.asarray(dV), np.asarray(dO)], axis=1)  # (6 loads, u v w p q r)
    g = float(flexjax.STANDARD_GRAVITY)
    theta = float(trim.state.euler[1]) if hasattr(trim.state, "euler") else float(
        flexjax._kinematics.euler_from_quaternion(trim.state.quaternion)[1])
    U0, W0 = float(V0[0]), float(V0[2])
    X, Y, Z, L, M, N = F
    u, v, w, p, q, r = range(6)
    lon = np.array([
        [X[u] / m, X[w] / m, X[q] / m - W0, -g * np.cos(theta)],
        [Z[u] / m, Z[w] / m, Z[q] / m + U0, -g * np.sin(theta)],
        [M[u] / J[1, 1], M[w] / J[1, 1], M[q] / J[1, 1], 0.0],
        [0.0, 0.0, 1.0, 0.0]])
    # Lateral: m (v_dot + r U0 - p W0) = Y + m g cos(theta) phi; J [p, r]_dot = [L, N].
    inertia = np.array([[J[0, 0], J[0, 2]], [J[2, 0], J[2, 2]]])
    moments = np.linalg.solve(inertia, np.array([[L[v], L[p], L[r]], [N[v], N[p], N[r]]]))
    lat = np.array([
        [Y[v] / m, Y[p] / m + W0, Y[r] / m - U0, g * np.cos(theta)],
        [*moments[0], 0.0],
        [*moments[1], 0.0],
        [0.0, 1.0, np.tan(theta), 0.0]])
    return np.linalg.eigvals(lon), np.linalg.eigvals(lat)


def test_rigid_aircraft_flight_modes_match_the_textbook_model(coarse):
    rigid = eqx.tree_at(lambda m: m.modes, coarse, coarse.modes.truncated(0))
    condition = flexjax.FlightCondition(rigid, 0.5, 0.0, extra_loads=flexjax.models.transport_aero_correction(rigid, 0.5))
    trim = flexjax.trim(condition)
    linear = flexjax.linearize(trim)
    full = np.asarray(linear.eigenvalues())
    lon, lat = rigid_textbook_eigenvalues(trim)
    reference = np.concatenate([lon, lat])
    # The textbook model is exact at a trim without rotation; the trim flies
    # n_z = 1 in body axes with a pitch rate Omega_0 (1.5e-5 rad/s here),
    # whose couplings it leaves out: eigenvalues agree to a few Omega_0.
    omega0 = float(np.linalg.norm(trim.state.Omega))
    assert 0 < omega0 < 1e-4
    tolerance = 5 * omega0
    for ev in reference:
        assert np.min(np.abs(full - ev)) <= tolerance, (ev, full)
    # The 13 states: the textbook's 8, the position (3 zeros), the
    # quaternion's norm (pulled back at -2/s) and the heading (of order Omega_0).
    rest = [ev for ev in full if np.min(np.abs(reference - ev)) > tolerance]
    assert len(rest) == 5
    assert sum(abs(ev) < 1e-12 for ev in rest) == 3 and sum(abs(ev + 2.0) < 1e-6 for ev in rest) == 1
    assert sum(abs(ev) < tolerance for ev in rest) == 4
    modes = flexjax.flight_modes(linear)
    sp, ph, dr = modes["short_period"], modes["phugoid"], modes["dutch_roll"]
    assert 0.5 < sp["frequency_rad_s"] < 5.0 and 0.2 < sp["damping_ratio"] < 1.0
    assert 20.0 < ph["period_s"] < 200.0 and abs(ph["damping_ratio"]) < 0.3
    assert 0.3 < dr["frequency_rad_s"] < 3.0 and 0.0 < dr["damping_ratio"] < 0.5
    assert 0.2 < modes["roll"]["time_constant_s"] < 5.0
    assert abs(modes["spiral"]["eigenvalue"]) < 0.1


# Continuous turbulence, CS 25.341(b).
def test_von_karman_spectrum_has_unit_variance():
    from scipy.integrate import quad

    V = 170.0
    total = quad(lambda w: flexjax.aero.von_karman_psd(w, V), 0.0, np.inf, limit=500)[0]
    # CS 25.341(b)'s 1.339 rounds Gamma(1/3) / (sqrt(pi) Gamma(5/6)) = 1.33898: 1.6e-5 off unit variance.
    assert abs(total - 1.0) < 3e-5


def plunge(a: float, k: float) -> flexjax.StateSpace:
    """One degree of freedom: the plunge velocity x follows the gust u,
    `x_dot = a (u - x)`, and the load is `k (u - x)` (lift of the relative
    velocity); one panel, no delay: `H(i w) = k i w / (a + i w)`."""
    one = jnp.ones((1, 1))
    return flexjax.StateSpace(-a * one, jnp.array([[a, 0.0]]), -k * one, jnp.array([[k, 0.0]]), jnp.zeros(1),
                              jnp.zeros(1), jnp.zeros(1), jnp.array([0.0, 0.0, -1.0]), jnp.zeros(1), 0, ("x",),
                              ("load",))


def test_plunge_a_bar_and_n0_equal_the_closed_form_integrals():
    from scipy.integrate import quad

    a, k, V = 2.5, 3.0e5, 170.0
    result = flexjax.continuous_turbulence(plunge(a, k), airspeed=V)
    h2 = lambda w: k**2 * w**2 / (a**2 + w**2)  # |H|^2
    spectrum = lambda w: h2(w) * flexjax.aero.von_karman_psd(w, V)
    variance = quad(spectrum, 0.0, np.inf, limit=1000)[0]
    np.testing.assert_allclose(result.a_bar[0], np.sqrt(variance), rtol=1e-4)
    w_max = result.omega[-1]
    second = quad(lambda w: w**2 * spectrum(w), result.omega[0], w_max, limit=2000)[0]
    np.testing.assert_allclose(result.n0_hz[0], np.sqrt(second / variance) / (2 * np.pi), rtol=1e-3)
    assert result.correlation[0, 0] == pytest.approx(1.0)


def test_transport_turbulence_loads_and_correlations(linear):
    result = flexjax.continuous_turbulence(linear)
    root = result.names.index("wing_right_00.Mx")
    assert result.a_bar[root] > 0 and 0.05 < result.n0_hz[root] < 10.0
    np.testing.assert_allclose(np.diag(result.correlation), 1.0, atol=1e-9)
    assert np.all(np.abs(result.correlation) <= 1.0 + 1e-9)
    # The symmetric aircraft in vertical turbulence: both wing roots bend alike.
    left = result.names.index("wing_left_00.Mx")
    np.testing.assert_allclose(result.a_bar[left], result.a_bar[root], rtol=1e-6)
    assert result.correlation[root, left] < -0.999  # Mx of the left wing has the opposite sign
    U_sigma = float(flexjax.design_turbulence_intensity(0.0))
    assert U_sigma == pytest.approx(27.43)
    high, low = result.limit_loads(U_sigma)
    assert high[root] - low[root] == pytest.approx(2 * U_sigma * result.a_bar[root])
    np.testing.assert_allclose(result.correlated("wing_right_00.Mx", U_sigma)[root], high[root])


def test_the_differentiable_a_bar_equals_the_modal_one(linear):
    """Direct solves against the eigenvector path, the same quadrature."""
    omega = np.geomspace(1e-2, 100.0, 300)
    result = flexjax.continuous_turbulence(linear, omega=omega)
    np.testing.assert_allclose(flexjax.turbulence_a_bar(linear, omega=omega), result.a_bar, rtol=1e-8,
                               atol=1e-12 * result.a_bar.max())


@pytest.mark.slow
@pytest.mark.long  # 90 s; A-bar itself is checked by test_a_seeded_turbulence_time_series_has_the_rms_a_bar_predicts
def test_a_bar_derivatives_match_central_differences(coarse_condition):
    """dA/dp in forward mode through the modes, the trim and the
    linearisation, compiled as one function of the design (the linear model
    built inside the trace), against central differences, and its value
    against the eager analysis."""
    from flexjax.cases._trim import trim_solution

    model = coarse_condition.model
    omega = np.geomspace(1e-2, 100.0, 200)
    p0 = flexjax.Parameters.nominal(model)

    def a_bar(p):
        design = coarse_condition.with_model(flexjax.parametrized_model(model, p))
        trim = trim_solution(design, level=True)[0]  # 1 g: the stabiliser solve is the whole trim
        return flexjax.turbulence_a_bar(flexjax.linearize(trim), ["wing_right_00.Mx"], omega=omega)[0]

    derivative = jax.jit(lambda p, v: jax.jvp(a_bar, (p,), (v,)))
    a_bar = jax.jit(a_bar)
    eager = flexjax.turbulence_a_bar(flexjax.linearize(flexjax.trim(coarse_condition)), ["wing_right_00.Mx"],
                                     omega=omega)[0]
    assert float(a_bar(p0)) == pytest.approx(float(eager), rel=1e-10)
    rng = np.random.default_rng(5)
    # One direction of stiffness and mass together.
    v = eqx.tree_at(lambda p: (p.stiffness_scale, p.mass), jax.tree_util.tree_map(jnp.zeros_like, p0),
                    (jnp.asarray(rng.normal(size=p0.stiffness_scale.shape)),
                     jnp.asarray(rng.normal(size=p0.mass.shape)) * p0.mass))
    step = 1e-4
    shifted = lambda s: jax.tree_util.tree_map(lambda x, d: x + s * step * d, p0, v)
    fd = float(a_bar(shifted(1.0)) - a_bar(shifted(-1.0))) / (2 * step)
    value, ad = derivative(p0, v)
    assert abs(fd) > 1e-4 * float(value)
    assert float(ad) == pytest.approx(fd, rel=1e-4)


def test_a_seeded_turbulence_time_series_has_the_rms_a_bar_predicts():
    """The plunge flown through a seeded von Karman series (harmonics of
    0.05 rad/s in 0.1-30 rad/s, random Gaussian coefficients): over one full
    period its mean square is Parseval's sum of the realisation (to the time
    step), and that sum is sigma^2 A^2 of the band within its statistical
    error (each harmonic's power is exponentially distributed)."""
    a, k, V = 2.5, 3.0e5, 170.0
    linear = plunge(a, k)
    d_omega, band = 0.05, (0.1, 30.0)
    gust = flexjax.aero.VonKarmanGust.seeded(7, 1.0, V, band=band, d_omega=d_omega)
    period, warm = 2 * np.pi / d_omega, 10.0  # the plunge forgets its start in 1/a = 0.4 s
    ts = jnp.asarray(warm + np.arange(4000) * period / 4000)
    _, y = linear.gust_response(gust, jnp.concatenate([jnp.zeros(1), ts]), integrator=flexjax.FixedStep(5e-3))
    mean_square = float(jnp.mean(y[1:, 0] ** 2))
    H2 = np.abs(np.asarray(linear.gust_frequency_response(gust.omega))[:, 0]) ** 2
    c2 = np.asarray(gust.coefficient_real) ** 2 + np.asarray(gust.coefficient_imag) ** 2
    np.testing.assert_allclose(mean_square, np.sum(c2 * H2) / 2, rtol=1e-3)  # Parseval of the realisation
    band_grid = np.geomspace(*band, 4000)
    expected = flexjax.continuous_turbulence(linear, airspeed=V, omega=band_grid, tail=False).a_bar[0] ** 2
    w = H2 * flexjax.aero.von_karman_psd(np.asarray(gust.omega), V) * d_omega  # each harmonic's expected power
    sigma = np.sqrt(np.sum(w**2))  # standard deviation of the realisation's mean square
    assert abs(mean_square - expected) < 3 * sigma + 1e-3 * expected
    assert sigma < 0.1 * expected  # and the check means something


@pytest.mark.long  # 50 s; the turbulence sweep end to end: test_cli.py::test_turbulence_command_writes_limit_loads_and_figures
def test_turbulence_sweep_over_mass_cases_and_altitudes_equals_one_point_at_a_time():
    """One vmapped linearisation of two mass cases at two altitudes against
    each point linearised alone."""
    models = [flexjax.models.transport_mass_case(m, aero_mesh="coarse", n_modes=4) for m in ("mtow", "oew")]
    conditions = [flexjax.FlightCondition(m, 0.5, h, extra_loads=flexjax.models.transport_aero_correction(m, 0.5, h))
                  for m, h in zip(models, (0.0, 4000.0))]
    omega = np.geomspace(1e-2, 100.0, 300)
    swept = flexjax.turbulence_sweep(conditions, omega=omega)
    root = swept[0].names.index("wing_right_00.Mx")
    for condition, result in zip(conditions, swept):
        alone = flexjax.continuous_turbulence(flexjax.linearize(flexjax.trim(condition)), omega=omega)
        np.testing.assert_allclose(result.a_bar, alone.a_bar, rtol=1e-8, atol=1e-10 * alone.a_bar.max())
    assert len({round(float(r.a_bar[root]), 3) for r in swept}) == 2  # two distinct points


def test_n0_states_its_cut_off_and_whether_it_converged():
    """The plunge's load `k (u - x)` follows the gust at high frequency
    (`|H| -> k`), so `int omega^2 |H|^2 Phi` grows without bound (as
    omega^(4/3)) and N0 is the grid's: its change over the grid's upper half
    is the closed-form ratio of the integrals, and it is flagged. The
    plunge velocity's `|H| = a / |a + i omega|` falls, `omega^2 |H|^2 Phi`
    as omega^(-5/3): its N0 changes by 1.1 % over the default grid's upper
    half (not converged) and by a fifth of that, 10^(-2/3), over a grid ten
    times as wide (converged)."""
    from scipy.integrate import quad

    a, k, V = 2.5, 3.0e5, 170.0
    load = flexjax.continuous_turbulence(plunge(a, k), airspeed=V)
    w0, w_max = load.omega[0], load.omega[-1]
    w_half = load.omega[load.omega <= w_max / 2][-1]
    moment = lambda w1: quad(lambda w: w**2 * k**2 * w**2 / (a**2 + w**2) * flexjax.aero.von_karman_psd(w, V),
                             w0, w1, limit=2000)[0]
    assert load.n0_cutoff_rad_s == w_max
    np.testing.assert_allclose(load.n0_change[0], np.sqrt(moment(w_max) / moment(w_half)) - 1, rtol=1e-3)
    assert load.n0_change[0] > 0.2 and not load.n0_converged[0]
    one = jnp.ones((1, 1))
    velocity = flexjax.StateSpace(-a * one, jnp.array([[a, 0.0]]), one, jnp.zeros((1, 2)), jnp.zeros(1),
                                  jnp.zeros(1), jnp.zeros(1), jnp.array([0.0, 0.0, -1.0]), jnp.zeros(1), 0, ("x",),
                                  ("x",))
    motion = flexjax.continuous_turbulence(velocity, airspeed=V)
    wide = flexjax.continuous_turbulence(velocity, airspeed=V, omega=np.geomspace(1e-3, 3e3, 8000))
    assert not motion.n0_converged[0] and wide.n0_converged[0]
    np.testing.assert_allclose(wide.n0_change[0] / motion.n0_change[0], 10 ** (-2 / 3), rtol=0.05)


@pytest.mark.parametrize("call, message", [
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=-170.0), "airspeed"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=0.0), "airspeed"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0, scale_m=-762.0), "scale_m"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0, omega=np.geomspace(300.0, 1e-3, 100)), "ascending"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0, omega=np.linspace(-300.0, 300.0, 101)),
     "one-sided"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0, omega=[1.0]), "at least two"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0, omega=[1.0, np.inf]), "finite"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0).limit_loads(-27.0), "non-negative"),
    (lambda lin: flexjax.continuous_turbulence(lin, airspeed=170.0).correlated("load", 27.0, 0.5), "sign"),
    (lambda lin: flexjax.turbulence_a_bar(lin, scale_m=0.0), "scale_m"),
    (lambda lin: flexjax.turbulence_a_bar(lin, omega=np.geomspace(300.0, 1e-3, 100)), "ascending"),
    (lambda lin: flexjax.design_turbulence_intensity(0.0, alleviation=-0.5), "alleviation"),
    (lambda lin: flexjax.design_turbulence_intensity(0.0, alleviation=1.5), "alleviation"),
    (lambda lin: flexjax.design_turbulence_intensity(-100.0), "altitude"),
])
def test_turbulence_inputs_out_of_range_are_refused_by_name(call, message):
    """Each of these gave a swapped min and max, a NaN or a wrong A-bar."""
    with pytest.raises(flexjax.InputError, match=message):
        call(plunge(2.5, 3.0e5))


def test_a_minimum_state_fit_with_more_lags_than_inputs_is_refused():
    """A small wing whose input basis has 9 non-zero directions (of 17): 12
    lag states per pole made the alternation's normal equations singular
    and the RFA NaN, silently. Refused, naming the number to use, which
    fits."""
    model = flexjax.models.goland_wing(n_span=6, n_chord=3, n_modes=2)
    system = flexjax.aero.AeroSystem.from_model(model, 0.1)
    with pytest.raises(flexjax.InputError, match=r"states_per_pole <= 9"):
        flexjax.aero.fit_model_rfa(model, system, nodal=True, states_per_pole=12)
    fitted = flexjax.aero.fit_model_rfa(model, system, nodal=True, states_per_pole=9)
    assert np.all(np.isfinite(np.asarray(fitted.A))) and float(np.max(fitted.error)) < 0.03
