"""Flight control in the loop: actuators, sensors, the example laws, closed-loop
maneuvers and load alleviation."""

import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import flexjax
from flexjax.cases import ControlSchedule, checked_pitch_maneuver, gust_encounter, roll_maneuver, yaw_maneuver
from flexjax.control import Actuators, LawGains, control_laws, smooth_clip

DT = 5e-3


def test_smooth_clip_stays_inside_and_is_the_identity_away_from_the_limits():
    x = jnp.linspace(-3.0, 3.0, 601)
    y = smooth_clip(x, -1.0, 2.0, 0.02)
    assert bool(jnp.all((y >= -1.0) & (y <= 2.0)))  # equal far beyond a corner, in floating point
    assert bool(jnp.all(jnp.diff(y) >= -1e-15))  # increasing, to round-off
    inside = (x > -0.8) & (x < 1.8)  # 10 widths from both limits: exp(-10) w
    np.testing.assert_allclose(y[inside], x[inside], rtol=0, atol=0.02 * np.exp(-10))
    np.testing.assert_allclose(y[x > 2.5], 2.0, atol=0.02 * np.exp(-25))


def test_actuator_input_errors(coarse_trim):
    with pytest.raises(ValueError, match=r"rate_limit_rad_s = .*must be finite and > 0"):
        Actuators(np.full(2, 25.0), np.array([1.0, 0.0]), -np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=r"one shape"):
        Actuators(np.full(3, 25.0), np.ones(2), -np.ones(2), np.ones(2))
    laws = control_laws(coarse_trim)
    with pytest.raises(ValueError, match=r"pilot schedule has 2 columns"):
        laws.flown_by(ControlSchedule([0.0, 1.0], np.zeros((2, 2))))


def test_the_laws_hold_the_trim_and_the_actuator_rate_is_the_state_rate(coarse_trim):
    """Without pilot input the closed loop stays at the trim (every command
    is zero there, the load factor filter starts at the trim's reading);
    the deflection rate the aerodynamics use is the actuators' state rate."""
    laws = control_laws(coarse_trim)
    case = roll_maneuver(coarse_trim, duration=1.0, flight_control=laws, stick=0.0)
    run = flexjax.run_case(case, integrator=flexjax.FixedStep(DT), n_out=21)
    V0 = np.asarray(coarse_trim.state.V)
    assert np.abs(np.asarray(run.result.V) - V0).max() < 1e-5 * np.linalg.norm(V0)
    # The trim's own residual moves the surfaces by about 1e-7 rad in a second.
    np.testing.assert_allclose(run.controls, np.broadcast_to(coarse_trim.controls, run.controls.shape), atol=1e-6)
    # At a disturbed state (t = 0.5 s of a full-stick roll):
    rolling = roll_maneuver(coarse_trim, duration=1.0, flight_control=laws)
    y = jax.tree_util.tree_map(lambda a: a[-1], flexjax.run_case(rolling, integrator=flexjax.FixedStep(DT),
                                                                 n_out=11).result.states)
    system = coarse_trim.condition.eom
    acc = (jnp.zeros(3), jnp.zeros(3), jnp.zeros_like(y.eta))
    g_b = jnp.array([0.0, 0.0, 9.80665])
    rate = rolling.flight_control.state_rate(1.0, y, system, acc, g_b).deflection
    np.testing.assert_allclose(rolling.control_rates(1.0, y), rate, rtol=1e-14)
    assert float(jnp.max(jnp.abs(rate))) > 1e-3


@pytest.fixture(scope="module")
def closed_loop(coarse_trim):
    laws = control_laws(coarse_trim)
    return laws, flexjax.linearize(coarse_trim, flight_control=laws)


def test_default_laws_are_stable_on_the_coarse_transport(closed_loop):
    """Every closed-loop root in the left half-plane except the neutral ones
    (position, heading) and the speed mode: a load-factor law holds the
    flight path, not the speed (no autothrottle), 0.003/s here."""
    _, linear = closed_loop
    ev = np.asarray(linear.eigenvalues())
    assert np.all(ev.real < 5e-3), np.sort(ev.real)[-4:]
    assert np.sum(ev.real > 1e-6) <= 1


def step_response(linear, u, ts):
    """`x(t)` of `x_dot = A x + B u` from 0 for a constant input `u`:
    the exponential of the augmented matrix (A is singular: position)."""
    A, b = np.asarray(linear.A), np.asarray(linear.B) @ u
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, b
    return np.stack([scipy.linalg.expm(M * t)[:n, n] for t in ts])


@pytest.mark.parametrize("axis", ["stick_roll", "stick_pitch"])
def test_closed_loop_step_equals_the_linearised_closed_loop(coarse_trim, closed_loop, axis):
    """A stick step of amplitude a through the laws: the nonlinear roll rate
    (pitch rate) and wing-root bending minus the trim's and the linear
    closed-loop model's step response differ by O(a^2): the difference
    relative to the response halves when a halves."""
    laws, linear = closed_loop
    column = flexjax.control.PILOT.index(axis)
    ts = np.linspace(0.0, 2.0, 41)
    rate_row = linear.state_names.index("Omega[0]" if axis == "stick_roll" else "Omega[1]")
    load_row = linear.output_names.index("wing_right_00.Mx")
    root = list(coarse_trim.condition.model.stations.names).index("wing_right_00")
    errors = []
    for a in (0.1, 0.05):
        u = np.zeros(linear.B.shape[1])
        u[column] = a
        x = step_response(linear, u, ts)
        linear_rate = x[:, rate_row]
        linear_load = x @ np.asarray(linear.C)[load_row] + np.asarray(linear.D)[load_row] @ u
        pilot = np.zeros((2, 3))
        pilot[:, column] = a
        case = roll_maneuver(coarse_trim, duration=2.0, flight_control=laws)
        case = eqx.tree_at(lambda c: c.flight_control.pilot, case, ControlSchedule([0.0, 2.0], pilot))
        run = flexjax.run_case(case, t_out=jnp.asarray(ts), integrator=flexjax.FixedStep(DT))
        rate = np.asarray(run.result.Omega)[:, 1 if axis == "stick_pitch" else 0] - float(
            coarse_trim.state.Omega[1 if axis == "stick_pitch" else 0])
        load = np.asarray(run.station_loads)[:, root, 3] - float(linear.y0[load_row])
        e = [np.linalg.norm(rate - linear_rate) / np.linalg.norm(rate),
             np.linalg.norm(load - linear_load) / np.linalg.norm(load)]
        errors.append(max(e))
    assert errors[0] < 0.05, errors  # the linear closed loop is the response
    assert 1.6 < errors[0] / errors[1] < 2.4, errors  # and the difference is second order


def test_a_saturating_roll_respects_the_actuator_limits_and_the_loads_identities(coarse_trim):
    """Full stick with slow (10 deg/s), short-travel (+-8 deg) ailerons: the
    deflections ride both limits and never pass them; force summation still
    closes to round-off."""
    base = control_laws(coarse_trim)
    a = base.actuators
    names = coarse_trim.condition.aero.control_names
    aileron = np.array(["aileron" in n for n in names])
    slow = Actuators(a.bandwidth_rad_s, jnp.where(aileron, np.radians(10.0), a.rate_limit_rad_s),
                     jnp.where(aileron, np.radians(-8.0), a.lower_rad), jnp.where(aileron, np.radians(8.0), a.upper_rad))
    laws = eqx.tree_at(lambda c: c.actuators, base, slow)
    ts = jnp.linspace(0.0, 6.0, 1201)
    run = flexjax.run_case(roll_maneuver(coarse_trim, flight_control=laws), t_out=ts, integrator=flexjax.FixedStep(DT))
    delta = np.asarray(run.controls)[:, aileron]
    rate = np.diff(delta, axis=0) / np.diff(np.asarray(ts))[:, None]
    limit = np.radians(10.0)
    assert np.abs(rate).max() <= limit * (1 + 1e-6)
    assert np.abs(rate).max() > 0.95 * limit  # it does saturate
    assert np.abs(delta).max() <= np.radians(8.0) * (1 + 1e-12)  # the integrated position, to round-off
    assert np.abs(delta).max() > np.radians(7.5)
    assert float(np.abs(run.residual_elastic).max()) < 1e-12
    assert float(np.abs(run.residual_rigid).max()) < 1e-12
    assert set(run.commands) >= {"pitch", "roll", "yaw", "gla", "stick_roll"}


def test_load_alleviation_lowers_the_wing_root_bending_of_a_gust_sweep(coarse_trim, tmp_path):
    """Vertical gusts flown through the normal sweep machinery with the laws,
    load alleviation off and on: the ailerons unload the outer wing and the
    peak upward wing-root bending falls (the right root's Mx is negative
    upward)."""
    cases = [gust_encounter(coarse_trim, gradient_m=h, duration=1.5, label=f"H{h:g}_gla{on}",
                            flight_control=control_laws(coarse_trim, load_alleviation=on))
             for on in (False, True) for h in (30.0, 90.0)]
    out = flexjax.sweep(cases, tmp_path / "gla.h5", integrator=flexjax.FixedStep(DT), n_out=151, progress=False)
    assert not out["failed"]
    f = flexjax.SweepFile.read(tmp_path / "gla.h5")
    root = f.station_names.index("wing_right_00")
    bending = f.station_loads[:, :, root, 3] - f.station_loads[:, :1, root, 3]
    peak = -bending.min(axis=1)
    off, on = peak[:2], peak[2:]
    assert np.all(on < 0.97 * off), (off, on)


@pytest.mark.slow
@pytest.mark.long  # reverse mode through a closed-loop solve: the adjoint is checked by test_sensitivity.py
def test_gradient_of_a_peak_load_to_a_controller_gain_matches_central_differences(coarse_trim):
    from flexjax._dynamics._eom import get_coupling
    from flexjax.loads._case_loads import case_loads

    system = coarse_trim.condition.eom
    stations = system.stations
    root = list(stations.names).index("wing_right_00")
    laws = control_laws(coarse_trim, load_alleviation=True)
    gust = gust_encounter(coarse_trim, gradient_m=60.0, duration=1.2, flight_control=laws)
    ts = jnp.linspace(0.0, 1.2, 61)
    forward = flexjax.FixedStep(DT, max_steps=1000).path([1.2], [np.asarray(ts)], "forward")

    @eqx.filter_jit
    def peak(gain):
        case = eqx.tree_at(lambda c: c.flight_control.gains.K_gla, gust, gain)
        out = case_loads(system, case, get_coupling("full"), ts, stations=stations, path=forward)
        return flexjax.ks_max(-out.stations[:, root, 3] / 1e6, 50.0)  # upward bending [MN m]

    k = jnp.asarray(0.15)
    value, slope = jax.jvp(peak, (k,), (jnp.ones(()),))
    h = 1e-4
    fd = (peak(k + h) - peak(k - h)) / (2 * h)
    assert float(slope) < 0  # more alleviation, less bending
    np.testing.assert_allclose(float(slope), float(fd), rtol=1e-4)


@pytest.mark.long  # the laws in flight: test_the_laws_hold_the_trim..., test_a_saturating_roll...
def test_pitch_and_yaw_maneuvers_fly_through_the_laws_and_save_their_commands(coarse_trim, tmp_path):
    """The 25.331(c) checked pitch and the 25.351 yaw with one argument:
    the pull commands n_z = 1 + 1.5 g and the law approaches it, the pedal
    yaws the nose left (sideslip from starboard); the results hold the
    commands and the controller's states, in memory and in the file."""
    laws = control_laws(coarse_trim)
    pitch = flexjax.run_case(checked_pitch_maneuver(coarse_trim, duration=3.0, flight_control=laws),
                             integrator=flexjax.FixedStep(DT), n_out=61)
    n_z = np.asarray(pitch.load_factor)[:, 2]
    assert 1.5 < n_z.max() < 2.6, n_z.max()
    np.testing.assert_allclose(np.asarray(pitch.commands["stick_pitch"]).max(), 1.0)
    yaw = flexjax.run_case(yaw_maneuver(coarse_trim, duration=3.0, flight_control=laws),
                           integrator=flexjax.FixedStep(DT), n_out=61)
    V = np.asarray(yaw.result.V)
    assert np.asarray(yaw.result.Omega)[:, 2].min() < -1e-3  # nose left
    assert V[:, 1].max() > 0.5  # wind from starboard
    names = coarse_trim.condition.aero.control_names
    assert np.abs(np.asarray(yaw.controls)[:, names.index("rudder")]).max() > np.radians(3.0)
    path = tmp_path / "yaw.h5"
    group = yaw.save(path)
    with h5py.File(path) as f:
        fc = f[group]["flight_control"]
        np.testing.assert_allclose(fc["pedal"][()], yaw.commands["pedal"])
        assert fc["state"].shape[0] == 61
    with pytest.raises(ValueError, match=r"leave the schedule at zero"):
        flexjax.cases.Maneuver(coarse_trim, ControlSchedule([0.0, 1.0], np.ones((2, len(names)))), 1.0,
                               flight_control=laws)


@pytest.mark.long  # 60 s; the campaign command with its laws: test_cli_campaign.py::test_campaign_command_flies_every_dimension
def test_a_campaign_flies_through_the_laws(tmp_path):
    """`campaign_cases(flight_control="gla")`: gusts, balanced maneuvers,
    rolls and yaws of two mass cases all flown through the laws stack into
    one sweep; the rolls are flown by the stick (the deflections come from
    the laws, the schedule stays at zero)."""
    from conftest import transport_campaign

    cases, params, _ = transport_campaign(gradients=(40.0,), altitudes=(3000.0,), mass_cases=("mtow", "mzfw"),
                                          mach=0.55, maneuvers=True, aero_mesh="coarse", n_modes=6, quasi_steady=True,
                                          flight_control="gla")
    kinds = np.asarray(params["kind"])
    assert set(kinds.tolist()) == {0, 1, 2, 3}
    assert all(c.flight_control is not None and not np.any(np.asarray(c.schedule.values)) for c in cases)
    rolls = [c for c, k in zip(cases, kinds) if k == 2]
    assert np.abs(np.asarray(rolls[0].flight_control.pilot.values)[:, 1]).max() == pytest.approx(1.0)
    out = flexjax.sweep(cases, tmp_path / "campaign.h5", integrator=flexjax.FixedStep(DT), n_out=21, progress=False,
                        parameters=params)
    assert not out["failed"]


def test_bank_angle_protection_switches_from_hold_to_return(coarse_trim):
    """Full stick right for 3 s, then released: with the protection (33 deg)
    the bank returns to the limit; without it (K_return = 0) the law holds
    the bank where the stick left it, well beyond. Below the limit the
    switch is inactive (the small steps above are linear)."""
    pilot = ControlSchedule([0.0, 0.5, 1.0, 3.5, 4.0, 12.0], np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 1, 0],
                                                                        [0, 0, 0], [0, 0, 0.0]]))
    banks = {}
    for label, gains in (("protected", LawGains()), ("free", LawGains(K_return=0.0))):
        laws = control_laws(coarse_trim, gains=gains).flown_by(pilot)
        case = eqx.tree_at(lambda c: c.flight_control, roll_maneuver(coarse_trim, duration=12.0,
                                                                         flight_control=laws), laws)
        run = flexjax.run_case(case, integrator=flexjax.FixedStep(DT), n_out=121)
        banks[label] = np.degrees(np.asarray(flexjax.euler_from_quaternion(run.result.quaternion))[:, 0])
    assert banks["free"][-1] > 40.0, banks["free"]
    assert abs(banks["protected"][-1] - 33.0) < 3.0, banks["protected"]
    assert banks["protected"].max() > 36.0  # it went beyond and came back


@pytest.mark.long  # the lateral law: test_bank_angle_protection_switches_from_hold_to_return
def test_the_yaw_holds_the_wings_level():
    """CS 25.351 yaw at V_A (= V_C at 12 km), MTOW, aft c.g.: open loop the
    sideslip rolls the aircraft beyond 90 deg of bank; `hold_wings_level`
    keeps the bank below 20 deg on the ailerons, within their travel, and
    with zero gains flies the open-loop case to round-off."""
    from flexjax.control import hold_wings_level
    from flexjax.models import transport_aero_correction, transport_mass_case

    model = transport_mass_case("mtow", aero_mesh="coarse", n_modes=8, cg="aft")
    mach = flexjax.campaign.design_mach(flexjax.models.transport_aircraft(), model, "VA", 12_000.0)
    trim = flexjax.trim(flexjax.FlightCondition(model, mach, 12_000.0,
                                                extra_loads=transport_aero_correction(model, mach, 12_000.0)))
    yaw = flexjax.cases.yaw_maneuver(trim, rudder_deg=10.0, gust=flexjax.cases.still_air(trim))
    names = trim.condition.aero.control_names
    runs, bank = {}, {}
    for label, case in (("open", yaw), ("zero gains", hold_wings_level(yaw, K_phi=0.0, K_p=0.0)),
                        ("held", hold_wings_level(yaw))):
        runs[label] = flexjax.run_case(case, integrator=flexjax.FixedStep(DT), n_out=41)
        bank[label] = np.abs(np.degrees(np.asarray(flexjax.euler_from_quaternion(
            runs[label].result.quaternion))[:, 0])).max()
    assert bank["open"] > 90.0 and bank["held"] < 20.0, bank
    aileron = np.abs(np.degrees(np.asarray(runs["held"].controls)[:, names.index("aileron_outboard_right")]))
    assert 2.0 < aileron.max() <= 25.0
    rudder = [np.asarray(runs[k].controls)[:, names.index("rudder")] for k in ("open", "held")]
    np.testing.assert_allclose(rudder[1], rudder[0], atol=1e-12)  # the schedule itself is flown
    a, b = (np.asarray(runs[k].station_loads) for k in ("open", "zero gains"))
    np.testing.assert_allclose(b, a, atol=1e-9 * np.abs(a).max())
    assert float(runs["held"].residual_elastic.max()) < 1e-8 and float(runs["held"].residual_rigid.max()) < 1e-8
