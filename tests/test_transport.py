"""The generic transport as a credible aircraft (issue 14): balance, cruise
trim with the stabiliser, the CS 25.337 balanced maneuvers over the
campaign's altitudes, drag where it acts, the trim compiled once."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax.models import DESIGN_SPEEDS, transport_aero_correction, transport_mass_case

CRUISE = (0.83, 10_668.0)


def cruise_condition(model, load_factor=1.0, mach=CRUISE[0], altitude_m=CRUISE[1]):
    return flexjax.FlightCondition(model, mach, altitude_m, load_factor=load_factor,
                                   extra_loads=transport_aero_correction(model, mach, altitude_m))


@pytest.fixture(scope="module")
def variants():
    """MTOW and MZFW, each with its forward and aft c.g. variant (coarse)."""
    return {(mass, cg): transport_mass_case(mass, aero_mesh="coarse", n_modes=8, cg=cg)
            for mass in ("mtow", "mzfw") for cg in ("forward", "mid", "aft")}


def test_balance_and_static_margin(variants):
    """c.g. at 20-30 % MAC at MTOW (the MAC from the wing panels), forward
    and aft variants either side; with the example database the stick-fixed
    neutral point lies 5-20 % MAC aft of the nominal c.g. of every mass
    case, and aft of the forward and aft limits by 3-25 %."""
    percent = {}
    for key, model in variants.items():
        mach, altitude = CRUISE
        st = flexjax.cases.longitudinal_stability(
            model, mach, extra_loads=transport_aero_correction(model, mach, altitude), altitude_m=altitude)
        percent[key] = st["cg_percent_mac"]
        margin = (5.0, 20.0) if key[1] == "mid" else (3.0, 25.0)
        assert margin[0] < st["static_margin_percent_mac"] < margin[1], (key, st)
        assert 7.0 < st["mac_m"] < 7.7
    assert 20.0 < percent["mtow", "mid"] < 30.0
    for mass in ("mtow", "mzfw"):
        assert percent[mass, "forward"] < percent[mass, "mid"] < percent[mass, "aft"]
        assert 3.0 < percent[mass, "aft"] - percent[mass, "mid"] < 9.0


def test_cruise_trim_on_the_stabiliser(variants):
    """1 g at Mach 0.83, 10,668 m: alpha 2-3 deg at MTOW, the stabiliser
    trims (nose up, within its travel) and the elevator stays at zero; the
    tail carries a download of a few per cent of the weight."""
    model = variants["mtow", "mid"]
    tr = flexjax.trim(cruise_condition(model))
    names = tr.condition.aero.control_names
    assert 2.0 < np.degrees(float(tr.alpha)) < 3.0
    stab = np.degrees(float(tr.stabiliser))
    assert -14.0 < stab < 0.0
    deflection = np.degrees(np.asarray(tr.controls))
    np.testing.assert_allclose(deflection[names.index("stabiliser_right")], stab, atol=1e-12)
    assert abs(deflection[names.index("elevator_right")]) < 1e-9 * abs(stab)
    # Tail load from the panel pressures at the trim state.
    s, state = tr.condition.aero, tr.state
    w = s.normalwash(state.V, state.Omega, state.eta, state.eta_dot, tr.controls, jnp.zeros_like(s.control_point))
    q = 0.5 * float(flexjax.aero.isa(CRUISE[1]).density) * float(jnp.sum(state.V**2))
    lift = -q * np.asarray(s.area * (s.Q @ w) * s.normal[:, 2])
    htp = np.isin(np.asarray(model.aero.panels.surface), [model.aero.panels.surface_names.index(f"htp_{side}")
                                                            for side in ("right", "left")])
    weight = float(model.structure.total_mass) * 9.80665
    assert -0.08 < lift[htp].sum() / weight < -0.01


@pytest.mark.parametrize("altitude_m", [0.0, 4_000.0, 8_000.0, 12_000.0])
def test_balanced_maneuvers_at_vc(variants, altitude_m):
    """CS 25.337 at V_C over the campaign's altitudes, MTOW: n_z = 2.5 and
    -1.0 trim with the stabiliser at its 1 g setting and the elevator
    (nose up for the pull-up, nose down for the push-over) within its travel;
    the load factor is the one asked for."""
    model = variants["mtow", "mid"]
    mach = float(DESIGN_SPEEDS.mach("VC", altitude_m))
    level = flexjax.trim(cruise_condition(model, 1.0, mach, altitude_m))
    for n_z, sign in ((2.5, -1.0), (-1.0, 1.0)):
        tr = flexjax.trim(cruise_condition(model, n_z, mach, altitude_m))
        assert float(tr.load_factor) == pytest.approx(n_z, abs=1e-9)
        assert float(tr.stabiliser) == pytest.approx(float(level.stabiliser), abs=1e-10)
        elevator = np.degrees(float(tr.pitch))
        assert sign * elevator > 0.5 and -30.0 < elevator < 15.0
        assert float(tr.residual) < 1e-6


def test_balanced_maneuver_case_holds_the_trim(variants):
    """`balanced_maneuver`: the steady pull-up flown from its trim keeps
    n_z = 2.5 and its loads (the case starts in equilibrium), with both
    force-summation identities."""
    tr = flexjax.trim(cruise_condition(variants["mtow", "mid"], 2.5, 0.6, 3000.0))
    run = flexjax.run_case(flexjax.cases.balanced_maneuver(tr, duration=0.2), n_out=11)
    nz = np.asarray(run.load_factor)[:, 2]
    np.testing.assert_allclose(nz, 2.5, atol=2e-3)
    loads = np.asarray(run.station_loads)
    assert np.abs(loads - loads[0]).max() < 1e-2 * np.abs(loads).max()
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8


def test_distributed_drag_keeps_the_resultant(variants):
    """A `CoefficientCorrection` spread over grids has the resultant force
    and moment of the same correction at its reference point; the spread
    drag loads the wing and fuselage grids, not the reference grid alone."""
    model = variants["mtow", "mid"]
    s = model.structure
    ids = np.asarray(s.grid_id)
    ref = np.asarray(s.position[s.index_of(1009)[0]])
    coeffs = np.zeros((1, 2, 6))
    coeffs[0, 0, 0], coeffs[0, 1, 0], coeffs[0, 1, 4] = -0.02, -1.0, 0.3  # C_X and a C_m in alpha
    shares = np.linspace(1.0, 2.0, ids.size)
    args = ([[0, 0], [1, 0]], coeffs, [0.5], 0.5, model, ref, 0.0)
    point = flexjax.aero.CoefficientCorrection(*args)
    spread = flexjax.aero.CoefficientCorrection(*args, distribution=(ids, shares))
    system = flexjax.EOMSystem.from_model(model)
    n = model.n_modes
    state = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([170.0, 0, 9.0]), jnp.zeros(3),
                          jnp.zeros(n), jnp.zeros(n))
    a, b = point(0.0, state, system), spread(0.0, state, system)
    scale = float(jnp.abs(a.moment).max())
    np.testing.assert_allclose(b.force, a.force, rtol=1e-12)
    np.testing.assert_allclose(b.moment, a.moment, atol=1e-12 * scale)
    nodal = np.asarray(spread.nodal(0.0, state, system))
    np.testing.assert_allclose(nodal[:, 0], float(a.force[0]) * shares / shares.sum(), rtol=1e-12)
    assert float(jnp.abs(b.modal - a.modal).max()) > 1e-6 * float(jnp.abs(a.modal).max())
    with pytest.raises(ValueError, match="distribution"):
        flexjax.aero.CoefficientCorrection(*args, distribution=(ids, -shares))


def test_trim_compiles_once(variants):
    """Trims of models of one shape at other Mach numbers, altitudes, load
    factors and masses reuse one compiled solve for level flight and one for
    maneuvers."""
    from flexjax.cases import _trim

    flexjax.trim(cruise_condition(variants["mtow", "mid"]))
    flexjax.trim(cruise_condition(variants["mtow", "mid"], 2.5))
    before = len(_trim._traces)
    for (mass, cg), model in variants.items():
        for mach, altitude, n_z in ((0.5, 0.0, 1.0), (0.7, 6000.0, 2.5)):
            flexjax.trim(cruise_condition(model, n_z, mach, altitude))
    assert len(_trim._traces) == before


def test_control_setup_trim_surfaces_and_limits_round_trip(variants, tmp_path):
    model = variants["mtow", "mid"]
    setup = model.control_setup
    assert dict(setup.trim) == {"stabiliser_right": 1.0, "stabiliser_left": 1.0}
    flexjax.save_model(model, tmp_path / "m.h5")
    back = flexjax.load_model(tmp_path / "m.h5").control_setup
    assert back.trim == setup.trim and back.limits_deg == setup.limits_deg
    lo, hi = setup.limits(model.aero.panels.control_names, 90.0)
    names = model.aero.panels.control_names
    assert (lo[names.index("stabiliser_left")], hi[names.index("stabiliser_left")]) == (-14.0, 2.0)
    with pytest.raises(flexjax.ModelError, match="limits_deg"):
        flexjax.ControlSetup(pitch=["elevator_right"], limits_deg={"elevator_right": (5.0, -5.0)})
    # Without trim surfaces the pitch surfaces trim, as before.
    plain = eqx.tree_at(lambda m: m.control_setup, model,
                        flexjax.ControlSetup(pitch=setup.pitch, roll=setup.roll, yaw=setup.yaw,
                                             engine_grids=setup.engine_grids))
    tr = flexjax.trim(cruise_condition(plain))
    assert float(tr.stabiliser) == 0.0 and float(tr.pitch) < 0.0


def test_padded_schedule_commands_the_same(variants):
    """`ControlSchedule.padded` only adds breakpoints after the last time:
    the commands are the same at every time, so maneuvers of different
    schedule lengths stack into one sweep with gusts (`still_air`)."""
    tr = flexjax.trim(cruise_condition(variants["mtow", "mid"]))
    roll = flexjax.cases.roll_maneuver(tr, gust=flexjax.cases.still_air(tr))
    padded = roll.schedule.padded(12)
    assert padded.times.shape == (12,)
    for t in np.linspace(0.0, 12.0, 49):
        np.testing.assert_allclose(padded(t), roll.schedule(t), rtol=0, atol=1e-15)
    assert float(roll.gust.velocity) == 0.0
    with pytest.raises(ValueError, match="padded"):
        roll.schedule.padded(3)


def test_schedule_interpolates_and_its_rate_is_the_slope():
    """`ControlSchedule` against numpy's linear interpolation (a repeated
    time, a step, included), its derivative in time (the control rates of
    unsteady aerodynamics) the segment's slope and 0 outside, and its
    derivatives by the breakpoints and values against central differences."""
    times = jnp.array([0.0, 0.5, 1.2, 3.0, 3.0])
    values = jnp.array([[0.0, 1.0], [2.0, -1.0], [2.5, 0.0], [0.0, 0.3], [0.0, 0.3]])
    schedule = flexjax.cases.ControlSchedule(times, values)
    for t in (-0.5, 0.25, 0.9, 2.0, 2.999, 3.5):
        ref = [np.interp(t, times, values[:, c]) for c in range(2)]
        value, rate = jax.jvp(schedule, (jnp.asarray(t),), (jnp.asarray(1.0),))
        np.testing.assert_allclose(value, ref, rtol=0, atol=1e-14)
        h = 1e-6
        np.testing.assert_allclose(rate, (np.asarray(schedule(t + h)) - np.asarray(schedule(t - h))) / (2 * h),
                                   rtol=0, atol=1e-7)
        for argnum, x in ((0, times), (1, values)):
            f = lambda a: flexjax.cases.ControlSchedule(*((a, values) if argnum == 0 else (times, a)))(t)
            jac = np.asarray(jax.jacfwd(f)(x))
            e = np.eye(x.size).reshape((x.size,) + x.shape)
            fd = np.stack([(np.asarray(f(x + h * d)) - np.asarray(f(x - h * d))) / (2 * h) for d in e], axis=-1)
            if argnum == 0:  # the repeated last time moves only its own step (t = 3.5 is beyond it)
                np.testing.assert_allclose(jac, fd.reshape(jac.shape), rtol=0, atol=1e-6)
            else:
                np.testing.assert_allclose(jac, fd.reshape(jac.shape), rtol=0, atol=1e-7)
