"""Aerodynamics: panelaero VLM, spline, sign conventions, gusts."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax import aero


def rectangular_wing(n_span, n_chord, span=10.0, chord=1.0):
    return aero.build_panels([aero.SurfaceSpec("wing", (0.0, -span / 2, 0.0), chord, (0.0, span / 2, 0.0), chord,
                                               n_span, n_chord)])


def lift_slope(panels):
    Q = aero.vlm_aic(panels, 0.0)
    cp = Q @ np.ones(panels.n_panels)  # w = 1 rad everywhere
    lift = -np.sum(np.asarray(panels.area) * cp * np.asarray(panels.normal)[:, 2])
    return lift / float(np.sum(panels.area))


def test_vlm_lift_slope_of_rectangular_aspect_ratio_10_wing():
    """Reference: Helmbold's lifting-surface formula CL_a = 2 pi A / (2 + sqrt(A^2 + 4))
    = 5.151 /rad for A = 10. The VLM converges under mesh refinement (spanwise
    x2 and chordwise x2 per step) to a value a few per cent below it."""
    slopes = [lift_slope(rectangular_wing(ns, nc)) for ns, nc in ((10, 2), (20, 4), (40, 8))]
    diffs = np.abs(np.diff(slopes))
    assert diffs[1] < 0.6 * diffs[0]  # converging
    # Richardson extrapolation with the observed order.
    order = np.log(diffs[0] / diffs[1]) / np.log(2)
    converged = slopes[-1] + (slopes[-1] - slopes[-2]) / (2**order - 1)
    helmbold = 2 * np.pi * 10 / (2 + np.sqrt(104))
    assert abs(slopes[-1] - converged) / converged < 0.02
    assert 0.92 < converged / helmbold < 0.99, (converged, helmbold)


def test_panelaero_error_state_is_contained():
    before = np.geterr()
    aero.dlm_aic(rectangular_wing(4, 2), 0.5, [0.1])
    assert np.geterr() == before


def test_dlm_in_threads_equals_one_thread_and_keeps_the_error_state(recwarn):
    """The frequencies shared among threads give the same matrices bit for
    bit; panelaero's expected divisions by zero stay silent in every thread
    (numpy 1.x's error state is per thread behind one global count, which
    a worker finishing first must not reset), and the caller's state is
    left as it was."""
    g = rectangular_wing(12, 4)
    k = np.linspace(0.0, 1.2, 7)
    before = np.geterr()
    serial = aero.dlm_aic(g, 0.6, k, workers=1)
    for _ in range(8):  # a race, if any, shows in most repeats
        np.testing.assert_array_equal(aero.dlm_aic(g, 0.6, k, workers=3), serial)
    assert np.geterr() == before
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_dlm_at_zero_frequency_is_vlm():
    g = rectangular_wing(6, 3)
    np.testing.assert_allclose(aero.dlm_aic(g, 0.3, [0.0])[0].real, aero.vlm_aic(g, 0.3), rtol=1e-12)


def test_spline_transfers_force_and_moment_exactly(coarse):
    spline = coarse.aero.load
    rng = np.random.default_rng(0)
    p_k = jnp.asarray(rng.normal(size=(coarse.aero.panels.n_panels, 6)))
    P_g = spline.grid_loads(p_k, coarse.n_grids)
    x_k = coarse.aero.panels.load_point
    x_g = coarse.structure.position
    np.testing.assert_allclose(P_g[:, :3].sum(0), p_k[:, :3].sum(0), rtol=1e-12)
    m_k = jnp.sum(jnp.cross(x_k, p_k[:, :3]) + p_k[:, 3:], axis=0)
    m_g = jnp.sum(jnp.cross(x_g, P_g[:, :3]) + P_g[:, 3:], axis=0)
    np.testing.assert_allclose(m_g, m_k, rtol=1e-12)
    # The dense matrix is the same map (P_g = T' P_k).
    T = spline.matrix(coarse.n_grids)
    np.testing.assert_allclose((T.T @ p_k.ravel()).reshape(-1, 6), P_g, rtol=1e-12, atol=1e-12)


def test_spline_reproduces_rigid_motion_exactly(coarse):
    spline = coarse.aero.control
    t, theta, pivot = jnp.array([0.1, -0.2, 0.3]), jnp.array([0.01, 0.02, -0.015]), jnp.array([3.0, 1.0, -2.0])
    x_g = coarse.structure.position
    rigid = lambda x: t[None] + jnp.cross(jnp.broadcast_to(theta, x.shape), x - pivot[None])
    u_g = jnp.concatenate([rigid(x_g), jnp.broadcast_to(theta, x_g.shape)], axis=1)
    u_k = spline.displacements(u_g)
    x_k = coarse.aero.panels.control_point
    np.testing.assert_allclose(u_k[:, :3], rigid(x_k), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(u_k[:, 3:], jnp.broadcast_to(theta, x_k.shape), rtol=1e-12)


def rigid_loads(model, system, V, Omega=(0.0, 0, 0), deflection=None, gust=None):
    n = model.n_modes
    C = model.aero.panels.n_controls
    d = jnp.zeros(C) if deflection is None else jnp.asarray(deflection)
    qs = aero.QuasiSteadyAerodynamics(system, 0.0, controls=lambda t, y: d, gust=gust)
    state = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.asarray(V, float),
                          jnp.asarray(Omega, float), jnp.zeros(n), jnp.zeros(n))
    return qs(0.0, state, None)


def test_sign_conventions(coarse):
    """Body axes x fwd, y stbd, z down; loads at the c.g. in body axes."""
    cambered = aero.AeroSystem.from_model(coarse, mach=0.5)
    U = 170.0
    names = coarse.aero.panels.control_names
    # The wing's camber and incidence lift at zero angle of attack, symmetrically.
    base = rigid_loads(coarse, cambered, [U, 0, 0])
    assert base.force[2] < -1e5
    np.testing.assert_allclose([base.force[1], base.moment[0], base.moment[2]], 0.0, atol=1e-6 * abs(base.force[2]))
    # The signs of the motion and control terms, on the flat panels.
    system = cambered.with_camber_twist(jnp.zeros_like(cambered.camber_twist))
    np.testing.assert_allclose(rigid_loads(coarse, system, [U, 0, 0]).force, 0.0, atol=1e-6)
    # Positive angle of attack (wind from below) lifts: F_z < 0.
    alpha = rigid_loads(coarse, system, [U, 0, U * 0.05])
    assert alpha.force[2] < -1e5
    # Positive sideslip (wind from starboard): side force to port, nose turns
    # into the wind (weathercock stability, N > 0).
    beta = rigid_loads(coarse, system, [U, U * 0.05, 0])
    assert beta.force[1] < 0 and beta.moment[2] > 0
    # Damping: roll rate p > 0 gives L < 0, pitch rate q > 0 gives M < 0.
    assert rigid_loads(coarse, system, [U, 0, 0], Omega=[0.1, 0, 0]).moment[0] < 0
    assert rigid_loads(coarse, system, [U, 0, 0], Omega=[0, 0.05, 0]).moment[1] < 0
    def deflect(**angles):
        d = np.zeros(len(names))
        for k, v in angles.items():
            d[names.index(k)] = v
        return rigid_loads(coarse, system, [U, 0, 0], deflection=d)
    # Elevators trailing edge down: lift up at the tail, nose-down moment.
    elev = deflect(elevator_right=0.05, elevator_left=0.05)
    assert elev.force[2] < 0 and elev.moment[1] < 0
    # Roll right: right aileron trailing edge up (negative), left down.
    roll = deflect(aileron_outboard_right=-0.05, aileron_outboard_left=0.05)
    assert roll.moment[0] > 0
    # Rudder trailing edge to port: side force to starboard at the tail, nose left.
    rud = deflect(rudder=0.05)
    assert rud.force[1] > 0 and rud.moment[2] < 0
    # An upward gust lifts.
    gust = aero.OneMinusCosineGust(50.0, 10.0, (0.0, 0.0, -1.0), 0.0, U)
    up = aero.QuasiSteadyAerodynamics(system, 0.0, gust=gust)
    state = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([U, 0, 0]), jnp.zeros(3),
                          jnp.zeros(coarse.n_modes), jnp.zeros(coarse.n_modes))
    assert up(50.0 / U, state, None).force[2] < 0
    # A lateral gust blowing to port (from starboard) pushes the fin to port:
    # side force Y < 0 and the nose turns right, into the gust (N > 0).
    side = aero.QuasiSteadyAerodynamics(system, 0.0, gust=aero.OneMinusCosineGust(50.0, 10.0, (0.0, -1.0, 0.0), 0.0, U))
    lateral = side(0.45, state, None)
    assert lateral.force[1] < 0 and lateral.moment[2] > 0


def test_gust_input_errors():
    with pytest.raises(ValueError, match="9 to 107 m"):
        aero.OneMinusCosineGust(5.0, 10.0, (0.0, 0, -1), 0.0, 200.0)
    with pytest.raises(ValueError, match="unit vector"):
        aero.OneMinusCosineGust(50.0, 10.0, (0.0, 0, -2), 0.0, 200.0)


def test_thrust_at_engines(coarse):
    """Four engines below the c.g. pushing forward: total force, and a
    nose-up pitching moment from the thrust line below the c.g."""
    eom = flexjax.EOMSystem.from_model(coarse)
    engines = jnp.asarray(coarse.structure.index_of([4001, 4002, 4003, 4004]))
    thrust = aero.Thrust(engines, jnp.tile(jnp.array([60e3, 0.0, 0.0]), (4, 1)),
                         throttle=lambda t, y: jnp.full(4, 0.5 + 0.5 * t))
    n = coarse.n_modes
    y = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([170.0, 0, 0]), jnp.zeros(3),
                      jnp.zeros(n), jnp.zeros(n))
    g = thrust(1.0, y, eom)
    np.testing.assert_allclose(g.force, [240e3, 0.0, 0.0], rtol=1e-14)
    z = coarse.structure.position[engines, 2]
    np.testing.assert_allclose(g.moment[1], 60e3 * jnp.sum(z), rtol=1e-12)
    assert g.moment[1] > 0
    np.testing.assert_allclose(thrust(0.0, y, eom).force[0], 120e3, rtol=1e-14)


def test_isa_and_design_gust():
    sl, trop = aero.isa(0.0), aero.isa(11000.0)
    np.testing.assert_allclose([sl.density, sl.pressure, sl.temperature], [1.225, 101325.0, 288.15], rtol=1e-4)
    np.testing.assert_allclose([trop.temperature, trop.pressure, trop.density], [216.65, 22632.0, 0.36392], rtol=1e-4)
    np.testing.assert_allclose(aero.isa(15000.0).density, 0.19367, rtol=1e-3)  # geopotential
    # U_ds = U_ref F_g (H/107)^(1/6); EAS at sea level.
    np.testing.assert_allclose(aero.design_gust_velocity(107.0, 0.0), 17.07, rtol=1e-12)
    np.testing.assert_allclose(aero.design_gust_velocity(9.0, 0.0, 0.8), 17.07 * 0.8 * (9 / 107) ** (1 / 6), rtol=1e-12)
    tas = aero.design_gust_velocity(107.0, 4572.0)
    np.testing.assert_allclose(tas, 13.41 * np.sqrt(aero.isa(0.0).density / aero.isa(4572.0).density), rtol=1e-12)
    f_g = aero.flight_profile_alleviation(250e3, 180e3, 170e3, 12500.0, 0.0)
    expected = 0.5 * (1 - 12500 / 76200 + np.sqrt(170 / 250 * np.tan(np.pi * 180 / 250 / 4)))
    np.testing.assert_allclose(f_g, expected, rtol=1e-12)
    np.testing.assert_allclose(aero.flight_profile_alleviation(250e3, 180e3, 170e3, 12500.0, 12500.0), 1.0)


def test_gust_shape_and_rate():
    g = aero.OneMinusCosineGust(30.0, 12.0, (0.0, 0, -1), 5.0, 100.0)
    x = jnp.array([5.0, 0.0, -10.0])
    t = 0.4
    w, dw = g.wind(t, x)
    s = 100.0 * t - (5.0 - x)
    expected = np.where((s >= 0) & (s <= 60), 6.0 * (1 - np.cos(np.pi * s / 30)), 0.0)
    np.testing.assert_allclose(-w[:, 2], expected, rtol=1e-12)
    num = jax.jacfwd(lambda tt: g.wind(tt, x)[0])(t)
    np.testing.assert_allclose(dw, num, rtol=1e-12, atol=1e-12)


def pratt_aircraft(chord=2.0, span=16.0, mass=16_000.0):
    """A rigid straight wing of aspect ratio 8; one mass at the quarter chord,
    large pitch inertia, so that it plunges as Pratt's airplane does."""
    panels = aero.build_panels([aero.SurfaceSpec("wing", (0.25 * chord, -span / 2, 0.0), chord,
                                                 (0.25 * chord, span / 2, 0.0), chord, 24, 6)])
    s = flexjax.Structure(jnp.array([1]), jnp.zeros((1, 3)), jnp.array([mass]), jnp.zeros((1, 3)),
                          jnp.diag(jnp.array([1e5, 1e9, 1e5]))[None])
    spline = lambda pts: aero.RigidSpline(jnp.zeros(panels.n_panels, dtype=int), pts)
    model = flexjax.Model(s, flexjax.Modes(jnp.zeros((1, 6, 0)), jnp.zeros(0), jnp.zeros(0)), None, "pratt",
                          aero=aero.AeroModel(panels, spline(panels.load_point), spline(panels.control_point),
                                              area_m2=chord * span, chord_m=chord, span_m=span))
    return model


def test_quasi_steady_gust_load_factor_against_pratt():
    """Pratt: dn = K_g rho U V a / (2 W/S), K_g = 0.88 mu / (5.3 + mu),
    mu = 2 (W/S) / (rho c a g), for a 1-cos gust 25 chords long. Pratt's
    K_g includes the unsteady lag of lift (Kuessner, Wagner), which the
    quasi-steady model lacks, so it is conservative: measured +8.5 % at
    mu = 16 (this test), +11 % at mu = 33, +12 % at mu = 87."""
    model = pratt_aircraft(mass=3000.0)
    chord, S, m = 2.0, 32.0, 3000.0
    U, u_gust, rho = 150.0, 15.0, 1.225
    system = aero.AeroSystem.from_model(model, mach=0.0)
    a = float(-np.sum(np.asarray(model.aero.panels.area) * (np.asarray(system.Q) @ np.ones(model.aero.panels.n_panels))
               * np.asarray(model.aero.panels.normal)[:, 2]) / S)
    H = 12.5 * chord
    gust = aero.OneMinusCosineGust(H, u_gust, (0.0, 0, -1), float(model.aero.panels.control_point[:, 0].max()), U)
    loads = aero.QuasiSteadyAerodynamics(system, 0.0, gust=gust)
    case = flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(0), jnp.zeros(0), 2 * H / U + 0.5,
                                    gravity=False, external=loads)
    r = flexjax.simulate(model, case, n_out=401)
    dn = float(jnp.max(-r.V_dot[:, 2] - (r.Omega[:, 0] * r.V[:, 1] - r.Omega[:, 1] * r.V[:, 0])) / 9.80665)
    wing_loading = m * 9.80665 / S
    mu = 2 * wing_loading / (rho * chord * a * 9.80665)
    pratt = 0.88 * mu / (5.3 + mu) * rho * u_gust * U * a / (2 * wing_loading)
    assert 15 < mu < 17
    assert 1.0 < dn / pratt < 1.10, (dn, pratt, mu)


def test_coefficient_correction_alpha_beta_terms(coarse):
    """Delta C_Y = 0.8 beta^2 and Delta C_n = -0.3 alpha beta at Mach 0.5
    (interpolated between 0.4 and 0.6): forces and the moment about the
    reference point as the database says, nothing at alpha = beta = 0."""
    exponents = [[0, 2], [1, 1]]
    coef = np.zeros((2, 2, 6))
    coef[:, 0, 1] = [0.6, 1.0]   # C_Y on beta^2: 0.8 at Mach 0.5
    coef[:, 1, 5] = [-0.2, -0.4]  # C_n on alpha beta: -0.3 at Mach 0.5
    ref = np.array([1.0, 0.0, 0.0])
    corr = aero.CoefficientCorrection(exponents, coef, [0.4, 0.6], 0.5, coarse, ref)
    eom = flexjax.EOMSystem.from_model(coarse)
    n = coarse.n_modes
    U, alpha, beta = 170.0, 0.05, 0.04
    V = U * jnp.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])
    y = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), V, jnp.zeros(3), jnp.zeros(n), jnp.zeros(n))
    g = corr(0.0, y, eom)
    q = 0.5 * float(aero.isa(0.0).density) * U**2
    S, b = coarse.aero.area_m2, coarse.aero.span_m
    Y = q * S * 0.8 * beta**2
    np.testing.assert_allclose(g.force, [0.0, Y, 0.0], rtol=1e-12, atol=1e-9)
    N_ref = q * S * b * (-0.3) * alpha * beta
    np.testing.assert_allclose(g.moment, np.cross(ref, [0.0, Y, 0.0]) + [0.0, 0.0, N_ref], rtol=1e-10, atol=1e-6)
    level = flexjax.State(y.position, y.quaternion, jnp.array([U, 0.0, 0.0]), y.Omega, y.eta, y.eta_dot)
    np.testing.assert_allclose(corr(0.0, level, eom).force, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="outside"):
        aero.CoefficientCorrection(exponents, coef, [0.4, 0.6], 0.8, coarse, ref)


def test_camber_and_twist_downwash_acts_like_incidence(coarse, tmp_path):
    """A static downwash `-n_z w0` on every panel is a rigid incidence: at
    zero angle of attack it is the normalwash of the angle `asin(w0)`, so
    the same pressures; on the right wing alone it lifts the right wing
    (rolling moment L < 0). It survives the model file."""
    coarse = eqx.tree_at(lambda m: m.aero.panels.downwash, coarse, None)  # the flat transport
    panels = coarse.aero.panels
    horizontal = np.abs(np.asarray(panels.normal)[:, 2]) > 0.9
    w0 = 0.03
    cambered = eqx.tree_at(lambda m: m.aero.panels.downwash, coarse, -w0 * panels.normal[:, 2],
                           is_leaf=lambda x: x is None)
    system = aero.AeroSystem.from_model(cambered, mach=0.5)
    flat = aero.AeroSystem.from_model(coarse, mach=0.5)
    U, n = 170.0, coarse.n_modes
    zeros = jnp.zeros(n)
    none = jnp.zeros(len(panels.control_names))
    wind = jnp.zeros_like(panels.control_point)
    w = system.normalwash(jnp.array([U, 0, 0]), jnp.zeros(3), zeros, zeros, none, wind)
    a = np.arcsin(w0)
    w_alpha = flat.normalwash(jnp.array([U * np.cos(a), 0, U * np.sin(a)]), jnp.zeros(3), zeros, zeros, none, wind)
    np.testing.assert_allclose(w, w_alpha, atol=1e-14)
    # The fixed downwash does not scale with airspeed: the Jacobian sees only the motion part.
    _, W, _ = system.normalwash_rate(jnp.array([U, 0, 0]), jnp.zeros(3), zeros, zeros, none, wind, none, wind)
    _, W_flat, _ = flat.normalwash_rate(jnp.array([U, 0, 0]), jnp.zeros(3), zeros, zeros, none, wind, none, wind)
    np.testing.assert_allclose(W, W_flat, atol=1e-15)
    right = horizontal & (np.asarray(panels.control_point)[:, 1] > 1.0) & (np.asarray(panels.surface) == 0)
    twisted = eqx.tree_at(lambda m: m.aero.panels.downwash, coarse, jnp.asarray(w0 * right), is_leaf=lambda x: x is None)
    roll = rigid_loads(twisted, aero.AeroSystem.from_model(twisted, mach=0.5), [U, 0, 0])
    assert roll.moment[0] < 0 and roll.force[2] < 0
    flexjax.save_model(twisted, tmp_path / "twisted.h5")
    np.testing.assert_array_equal(flexjax.load_model(tmp_path / "twisted.h5").aero.panels.downwash,
                                  twisted.aero.panels.downwash)


def test_mean_aerodynamic_chord_and_neutral_point_of_a_trapezoidal_wing():
    """MAC and its leading edge against the closed form of a swept
    trapezoid, `MAC = 2/3 c_r (1 + l + l^2) / (1 + l)` at
    `y = s/3 (1 + 2l) / (1 + l)`; the neutral point of a wing alone near its
    quarter chord (VLM, aspect ratio 8: 25-28 % MAC)."""
    c_r, c_t, s, sweep = 4.0, 1.6, 11.2, np.radians(25.0)
    lam = c_t / c_r
    tip = lambda sign: (-s * np.tan(sweep), sign * s, 0.0)
    specs = [aero.SurfaceSpec(f"wing_{k}", (0.0, 0.0, 0.0), c_r, tip(sign), c_t, 16, 6)
             for k, sign in (("right", 1.0), ("left", -1.0))]
    panels = aero.build_panels(specs)
    mac = 2 / 3 * c_r * (1 + lam + lam**2) / (1 + lam)
    y_mac = s / 3 * (1 + 2 * lam) / (1 + lam)
    structure = flexjax.Structure(jnp.arange(2), jnp.array([[-1.0, 0.0, 0.0], [-1.0, 1.0, 0.0]]), jnp.ones(2),
                                  jnp.zeros((2, 3)), jnp.broadcast_to(jnp.eye(3), (2, 3, 3)))
    spline = aero.RigidSpline(jnp.zeros(panels.n_panels, dtype=int), panels.load_point - structure.position[0][None])
    model = flexjax.Model(structure, flexjax.Modes(jnp.zeros((2, 6, 1)), jnp.ones(1), jnp.zeros(1)),
                          aero=aero.AeroModel(panels, spline, spline, 1.0, 1.0, 1.0))
    got, x_le = aero.mean_aerodynamic_chord(model)
    np.testing.assert_allclose(got, mac, rtol=2e-3)  # 16 strips of a linear chord: O(1/n^2)
    np.testing.assert_allclose(x_le, -y_mac * np.tan(sweep), rtol=2e-3)
    st = flexjax.cases.longitudinal_stability(model)
    assert 25.0 < st["neutral_point_percent_mac"] < 28.0


def test_design_speeds_over_altitude():
    """V_C/M_C and V_D/M_D by hand from ISA: EAS below the crossover, Mach
    above; the CS 25.335(b) margins by default; U_ref halved at V_D."""
    speeds = flexjax.cases.DesignSpeeds(vc_eas_m_s=170.0, mc=0.86)
    assert speeds.vd_eas_m_s == pytest.approx(212.5) and speeds.md == pytest.approx(0.93)
    h = np.array([0.0, 3000.0, 8000.0, 11000.0, 12000.0])
    rho = np.array([float(aero.isa(x).density) for x in h])
    a = np.array([float(aero.isa(x).speed_of_sound) for x in h])
    rho0 = float(aero.isa(0.0).density)
    np.testing.assert_allclose(speeds.vc(h), np.minimum(170.0 * np.sqrt(rho0 / rho), 0.86 * a), rtol=1e-12)
    np.testing.assert_allclose(speeds.vd(h), np.minimum(212.5 * np.sqrt(rho0 / rho), 0.93 * a), rtol=1e-12)
    # Sea level is EAS-limited, 11 km Mach-limited.
    assert speeds.mach("VC", 0.0) < 0.86 and speeds.mach("VC", 11000.0) == pytest.approx(0.86)
    np.testing.assert_allclose(speeds.gust_reference_eas("VD", h), 0.5 * speeds.gust_reference_eas("VC", h))
    np.testing.assert_allclose(speeds.gust_reference_eas("VC", 0.0), 17.07)
    with pytest.raises(ValueError, match="must not be below V_C"):
        flexjax.cases.DesignSpeeds(170.0, 0.86, md=0.8)


def test_low_design_speeds_against_the_rules_own_units():
    """V_S1, V_A (CS 25.335(c)) and V_B (25.335(d)(1)) in SI against the
    rule's formula in its own units: `V_B = V_S1 sqrt(1 + K_g U_ref V_c a /
    (498 w))` with U_ref [ft/s], V_c [kt], w [lb/ft^2], V_S1 [kt], and
    `mu = 2 w / (rho c a g)` in slug/ft^3, ft, ft/s^2; each not above V_C."""
    speeds = flexjax.cases.DesignSpeeds(vc_eas_m_s=170.0, mc=0.86)
    mass, S, c, cl_max, a = 250_000.0, 360.0, 7.3, 1.5, 5.0
    out = flexjax.cases.low_speeds(speeds, mass, S, c, cl_max=cl_max, lift_slope=a, altitude_m=np.array([0.0, 6000.0]))
    ft, kt, lb, slug = 0.3048, 0.514444, 4.4482216, 14.593903
    w = mass * 9.80665 / lb / (S / ft**2)  # lb/ft^2
    rho0 = 0.0023769  # slug/ft^3, ISA sea level
    vs1_kt = np.sqrt(2 * w / (rho0 * cl_max)) / (kt / ft)  # ft/s to kt
    np.testing.assert_allclose(out["vs1_eas"] / kt, vs1_kt, rtol=1e-4)
    np.testing.assert_allclose(out["va_eas"], out["vs1_eas"] * np.sqrt(2.5), rtol=1e-12)
    rho = np.array([float(aero.isa(h).density) for h in (0.0, 6000.0)]) / slug * ft**3
    mu = 2 * w / (rho * (c / ft) * a * 32.174)
    k_g = 0.88 * mu / (5.3 + mu)
    np.testing.assert_allclose(out["k_g"], k_g, rtol=1e-4)
    u_ref = np.asarray(speeds.gust_reference_eas("VC", np.array([0.0, 6000.0]))) / ft
    vc_kt = out["vc_eas"] / kt
    vb_kt = vs1_kt * np.sqrt(1 + k_g * u_ref * vc_kt * a / (498 * w))
    np.testing.assert_allclose(out["vb_eas"] / kt, np.minimum(vb_kt, vc_kt), rtol=1e-3)
    assert np.all(out["va_eas"] < out["vc_eas"]) and np.all(out["vb_eas"] <= out["vc_eas"])
    with pytest.raises(ValueError, match="cl_max = 0"):
        flexjax.cases.low_speeds(speeds, mass, S, c, cl_max=0.0, lift_slope=a)


@pytest.mark.parametrize("states", [None, "inputs", "rows"])
def test_a_gust_acts_as_the_equal_body_velocity(coarse_trim, states):
    """A steady gust `u d` (d normal to the flight path, so the airspeed
    stays put) with rate `a d` gives the loads, the lag states' rates and
    the nodal loads of the body velocity `-u d` and acceleration `-a d`, on
    the trimmed (deformed, elevator deflected) aircraft with the example
    aerodynamic database: the panels' rotated normals and the database's
    angles see the relative wind. What is left is second order, of relative
    size u / U. Quasi-steady (`None`) and both nodal RFA realisations."""
    condition = coarse_trim.condition
    P = condition.model.aero.panels.n_panels
    V = np.asarray(coarse_trim.state.V)
    U = float(np.linalg.norm(V))
    d = -np.cross(V / U, [0.0, 1.0, 0.0])  # up, normal to V in the symmetry plane
    assert d[2] < 0
    u, a = 0.05, 0.3
    rfa = None if states is None else aero.fit_model_rfa(condition.model, condition.aero, nodal=True, states=states)
    schedule = flexjax.cases.ControlSchedule(np.array([0.0, 1.0]), np.zeros((2, len(condition.aero.control_names))))
    n = condition.model.n_modes

    def loads(gust_u, gust_rate, dV, V_dot):
        gust = aero.PanelGust(jnp.full(P, gust_u), jnp.full(P, gust_rate), jnp.asarray(d))
        case = flexjax.cases.Maneuver(coarse_trim, schedule, 1.0, gust=gust, rfa=rfa)
        y = eqx.tree_at(lambda s: (s.V, s.aero), coarse_trim.state,
                        (coarse_trim.state.V + dV, case.loads.initial_state(condition.eom)), is_leaf=lambda x: x is None)
        acc = (jnp.asarray(V_dot), jnp.zeros(3), jnp.zeros(n))
        g, rate = case.loads.loads_and_rate(0.0, y, condition.eom)
        total = jnp.concatenate([g.force, g.moment, g.modal])
        if g.added_mass is not None:
            total = total - g.added_mass @ jnp.concatenate(acc)
        rates = jnp.zeros(1) if rfa is None else rate(acc).ravel()
        return total, rates, case.loads.nodal(0.0, y, condition.eom, acc).ravel()

    still = loads(0.0, 0.0, 0.0, np.zeros(3))
    gust = loads(u, a, 0.0, np.zeros(3))
    body = loads(0.0, 0.0, -u * d, -a * d)
    for name, y0, y_gust, y_body in zip(("generalised loads", "lag rates", "nodal loads"), still, gust, body):
        if rfa is None and name == "lag rates":
            continue
        increment = np.asarray(y_body - y0)
        assert np.abs(increment).max() > 0, name
        np.testing.assert_allclose(y_gust - y0, increment, rtol=0, atol=u / U * np.abs(increment).max(), err_msg=name)


def _lattice_forces(system, V, wind, density=1.225):
    """Panel forces of the quasi-steady lattice at body velocity `V`, no
    rotation or deformation, wind `(P, 3)`: `(f (P, 3), q A cp (P,))`."""
    C, U = system.control_rotation.shape[0], float(np.linalg.norm(V))
    n = system.theta_j.shape[2]
    w = system.normalwash(V, jnp.zeros(3), jnp.zeros(n), jnp.zeros(n), jnp.zeros(C), wind)
    q = 0.5 * density * U**2
    cp = system.Q @ w
    return system.panel_forces(q, cp, system.relative_velocity(V, wind), U), q * system.area * cp


@pytest.mark.parametrize("incidence_deg", [0.0, 2.0, 5.0, 10.0, 15.0])
def test_flat_plate_force_is_the_lattice_lift_turned_normal_to_the_airflow(incidence_deg):
    """A flat plate (the Goland wing and its image: unswept, no dihedral) at
    incidence: each panel's force is the lattice's lift `q A cp` in
    magnitude, normal to the airflow (Kutta-Joukowski, theory §8), so the
    total force is the lattice's total lift `sum q A cp` normal to the wind,
    for any incidence; and the generalised force of the precomputed tensors
    (`G Q w` plus `lift_tilt`) is the panels' sum. A projection of the
    normal onto the plane across the wind would shrink it by cos(incidence):
    0.966 at 15 deg."""
    model = flexjax.models.goland_wing(n_span=6, n_chord=3, n_modes=2)
    system = aero.AeroSystem.from_model(model, 0.0)
    assert np.abs(np.asarray(system.normal)[:, :2]).max() == 0.0  # a flat plate
    a = np.radians(incidence_deg)
    U = 100.0
    V = U * jnp.array([np.cos(a), 0.0, np.sin(a)])
    f, lift = _lattice_forces(system, V, jnp.zeros_like(system.control_point))
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), np.abs(lift), rtol=1e-13, atol=1e-13 * np.abs(lift).max())
    np.testing.assert_allclose(f @ V / U, 0.0, atol=1e-13 * np.abs(lift).max())
    total = np.asarray(f).sum(axis=0)
    np.testing.assert_allclose(np.linalg.norm(total), abs(float(lift.sum())), rtol=1e-13)
    if incidence_deg > 0:  # leans forward with the wind, its lift up (body z down)
        assert total[0] > 0 and total[2] < 0
        np.testing.assert_allclose(total[0] / -total[2], np.tan(a), rtol=1e-12)
    # The precomputed generalised force: G Q w along the normals plus the turn.
    n = model.n_modes
    w = system.normalwash(V, jnp.zeros(3), jnp.zeros(n), jnp.zeros(n), jnp.zeros(system.control_rotation.shape[0]),
                          jnp.zeros_like(system.control_point))
    q = 0.5 * 1.225 * U**2
    generalised = q * system.GQ @ w + system.lift_tilt(q, w, V, U)
    np.testing.assert_allclose(generalised[:3], total, rtol=1e-12, atol=1e-12 * np.abs(total).max())


def test_uniform_gust_turns_the_lift_and_keeps_it_linear(coarse_trim):
    """A uniform vertical gust on the trimmed transport (dihedral, fin,
    deformed): across the chord (y, z) the panel forces are linear in the
    gust, exactly, since the Kutta-Joukowski force `q A cp (n v_x - x (n.v))`
    with `v = V_a / U` has no second-order part there; along x the lift leans
    with the airflow, the quadratic term `u^2 sum q A cp' (n.d) / U` with
    `cp'` the pressure per unit gust (theory §8). On the precomputed
    generalised loads of the integrator and on the panels."""
    condition = coarse_trim.condition
    system, state, eom = condition.aero, coarse_trim.state, condition.eom
    P = system.control_point.shape[0]
    U = float(jnp.linalg.norm(state.V))
    d = jnp.array([0.0, 0.0, -1.0])
    u0 = 8.0  # [m/s], 0.047 rad at 170 m/s
    schedule = flexjax.cases.ControlSchedule(np.array([0.0, 1.0]), np.zeros((2, len(system.control_names))))

    def forces(u):
        gust = aero.PanelGust(jnp.full(P, u), jnp.zeros(P), d)
        case = flexjax.cases.Maneuver(coarse_trim, schedule, 1.0, gust=gust)
        panels = case.aerodynamics  # the lattice alone, not the aerodynamic database's correction
        g = panels.for_integration(eom)(0.0, state, eom)
        return np.asarray(g.force), np.asarray(panels.nodal(0.0, state, eom)[:, :3].sum(axis=0))

    (g_up, n_up), (g_0, n_0), (g_down, n_down) = forces(u0), forces(0.0), forces(-u0)
    for up, still, down in ((g_up, g_0, g_down), (n_up, n_0, n_down)):
        first, second = (up - down) / 2, up + down - 2 * still
        assert abs(first[2]) > 1e4  # the gust's lift [N]
        np.testing.assert_allclose(second[1:], 0.0, atol=1e-11 * np.abs(first).max())
        # Along x: 2 u^2 sum q A cp' (n.d) / U, cp' = Q (n.d + d.(theta x n) + ...) / U per unit gust.
        w = lambda u: system.normalwash(state.V, state.Omega, state.eta, state.eta_dot, coarse_trim.controls,
                                        jnp.broadcast_to(u * d, (P, 3)))
        cp1 = np.asarray(system.Q @ (w(1.0) - w(-1.0)) / 2)
        q = 0.5 * float(aero.isa(condition.altitude_m).density) * U**2
        expected = 2 * u0**2 * np.sum(q * np.asarray(system.area) * cp1 * np.asarray(system.normal @ d)) / U
        np.testing.assert_allclose(second[0], expected, rtol=1e-9)


@pytest.mark.slow
def test_gust_loads_are_linear_in_the_gust_to_second_order(coarse):
    """The 1-cos gust at Mach 0.35, sea level (H = 107 m: the gust angle
    `a_g = U_ds / U` = 0.14 rad) against the same gust scaled by 1/100 and
    its loads by 100: the peak increments of n_z and wing-root bending agree
    within `a_g^2` (the second-order terms are the gust angle times the
    response's angles, each at most `a_g`; measured 0.9 % and 0.8 %, where
    a lift projected onto the plane across the wind lost 3.8 % and 2.5 %)."""
    condition = flexjax.FlightCondition(coarse, mach=0.35, altitude_m=0.0,
                                        extra_loads=flexjax.models.transport_aero_correction(coarse, 0.35, 0.0))
    trim = flexjax.trim(condition)
    full = flexjax.cases.gust_encounter(trim, gradient_m=107.0, duration=1.0)
    small = eqx.tree_at(lambda c: c.gust.velocity, full, full.gust.velocity * 0.01)
    a_g = float(full.gust.velocity) / float(condition.airspeed)
    assert 0.13 < a_g < 0.15
    runs = [flexjax.run_case(c) for c in (full, small)]
    for signal in (lambda r: r.load_factor[:, 2], lambda r: r.station("wing_right_00")[:, 3]):
        big, lin = (np.asarray(signal(r) - signal(r)[0]) for r in runs)
        lin = 100 * lin
        peak = np.argmax(np.abs(lin))
        assert abs(big[peak] / lin[peak] - 1) < a_g**2, (big[peak], lin[peak])
