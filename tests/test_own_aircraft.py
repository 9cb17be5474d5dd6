"""A user's own aircraft, built in the test from beams and masses with its own
grid ids, surface names and stations (`conftest.small_aircraft`): it trims,
flies a gust and a roll, and sweeps, with nothing of the embedded transport
in the call chain."""

import jax.numpy as jnp
import numpy as np
import pytest

import flexjax

MACH, ALTITUDE = 0.4, 1000.0


@pytest.fixture(scope="module")
def trimmed(own_aircraft):
    return flexjax.trim(flexjax.FlightCondition(own_aircraft, MACH, ALTITUDE))


def test_trim_uses_the_models_own_controls(own_aircraft, trimmed):
    assert trimmed.residual < 1e-8 and abs(float(trimmed.load_factor) - 1.0) < 1e-12
    names = trimmed.condition.aero.control_names
    assert names == ("flap_r", "flap_l", "stabilator", "fin_flap")
    # Only the stabilator (the ControlSetup's pitch surface) moves in trim.
    np.testing.assert_array_equal(np.asarray(trimmed.controls) != 0, [False, False, True, False])
    assert float(trimmed.controls[2]) == float(trimmed.pitch)
    assert 0.0 < np.degrees(float(trimmed.alpha)) < 10.0


def test_gust_and_roll_with_consistent_loads(trimmed):
    gust = flexjax.run_case(flexjax.cases.gust_encounter(trimmed, gradient_m=30.0), n_out=41)
    roll = flexjax.run_case(flexjax.cases.roll_maneuver(trimmed, aileron_deg=10.0, duration=2.0), n_out=41)
    for run in (gust, roll):
        assert run.loads_method == "fsm"
        assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
        assert run.station_names == ("root_r", "outer_r", "root_l", "outer_l", "tail_root_r", "fin_root")
    # The upward gust adds lift: the wing root shear grows upward (Fz more negative).
    fz = np.asarray(gust.station("root_r"))[:, 2]
    assert fz.min() < fz[0] - 0.05 * abs(fz[0])
    # Roll command +1 rolls to starboard: the right flaperon goes trailing edge up.
    assert float(roll.result.Omega[:, 0].max()) > 0.05
    names = roll.control_names
    assert float(roll.controls[20, names.index("flap_r")]) < float(trimmed.controls[0]) - np.radians(5.0)


@pytest.mark.long  # the own aircraft flies in test_gust_and_roll_with_consistent_loads, the sweep in test_sweep.py
def test_sweep_of_the_own_aircraft(trimmed, tmp_path):
    cases = [flexjax.cases.gust_encounter(trimmed, gradient_m=H, negative=neg, duration=1.0, label="gust")
             for H in (15.0, 60.0) for neg in (False, True)]
    out = flexjax.sweep(cases, tmp_path / "own.h5", chunk_size=2, n_out=21, integrator=flexjax.FixedStep(4e-3),
                        progress=False)
    assert out["failed"] == []
    data = flexjax.SweepFile.read(tmp_path / "own.h5")
    single = flexjax.run_case(cases[1], n_out=21, integrator=flexjax.FixedStep(4e-3))
    S = np.asarray(single.station_loads)
    np.testing.assert_allclose(data.station_loads[1], S, rtol=1e-9, atol=1e-9 * np.abs(S).max())
    env = data.envelope()
    assert env["max"]["value"].shape == (len(data.station_names), 6)


def test_own_aircraft_round_trips_with_its_control_setup(own_aircraft, tmp_path):
    flexjax.save_model(own_aircraft, tmp_path / "own.h5")
    again = flexjax.load_model(tmp_path / "own.h5")
    assert again.control_setup == own_aircraft.control_setup
    assert again.stations.names == own_aircraft.stations.names
    np.testing.assert_array_equal(again.modes.shapes, own_aircraft.modes.shapes)


def test_bad_control_setup_names_the_field(own_aircraft):
    with pytest.raises(flexjax.ModelError, match="control_setup/engine_grids names grid id 99"):
        flexjax.validate_model(flexjax.Model(
            own_aircraft.structure, own_aircraft.modes, own_aircraft.stiffness, aero=own_aircraft.aero,
            control_setup=flexjax.ControlSetup(pitch=["stabilator"], engine_grids=[99])))
    with pytest.raises(flexjax.ModelError, match="control_setup/roll: gain of 'flap_r' is 0.0"):
        flexjax.ControlSetup(pitch=["stabilator"], roll={"flap_r": 0.0})
    n = own_aircraft.n_modes
    free = flexjax.cases.FreeFlight([130.0, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 0.1)
    with pytest.raises(ValueError, match="carries no model"):
        flexjax.simulate(free)


def test_a_campaign_of_the_own_aircraft_with_two_mass_cases(tmp_path):
    """The public campaign layer on a user's aircraft: two mass cases (with
    and without 1500 kg of payload), V_C and V_D at sea level, gusts of
    two gradients in four directions, the balanced maneuvers, rolls and
    yaws, narrowed by the user to the gusts and the balanced maneuvers and
    flown by one sweep. Each case is labelled by what it is; the Mach
    numbers are the aircraft's design speeds; the gusts' velocities follow
    CS 25.341(a)(5) (half at V_D); the balanced maneuvers hold their load
    factor."""
    from conftest import small_aircraft

    speeds = flexjax.cases.DesignSpeeds(vc_eas_m_s=130.0, mc=0.45)
    aircraft = flexjax.campaign.Aircraft(
        "small_aircraft", {"loaded": {"mid": lambda: small_aircraft(4, payload_kg=1500.0)},
                           "empty": {"mid": lambda: small_aircraft(4)}},
        speeds, {"mtow": 10_000.0, "mlw": 9_500.0, "mzfw": 9_000.0}, 8000.0, cl_max=1.4, lift_slope=5.0)
    quiet = lambda *a: None
    matrix = flexjax.campaign.case_matrix(aircraft, speeds=("VC", "VD"), gradients=(20.0, 60.0), maneuvers=True,
                                          say=quiet)
    assert {c.kind for c in matrix.cases} == set(flexjax.campaign.KINDS)
    chosen = matrix.select(kind=("gust", "balanced"))
    per_point = 8 + 2  # gusts, balanced maneuvers at V_C (2.5, -1) and V_D (2.5, 0)
    assert len(chosen) == 2 * 2 * per_point and chosen.mass_cases == ("loaded", "empty")
    cases, params, models = flexjax.campaign.campaign_cases(aircraft, chosen, quasi_steady=True, say=quiet)
    assert len(cases) == len(chosen) and len(models) == 2
    labels = [c.label for c in cases]
    assert len(set(labels)) == len(labels) and all("/" not in name for name in labels)
    assert "loaded-mid-h0-VD-gust-lateral-neg-H60" in labels and "empty-mid-h0-VC-balanced-n-1" in labels
    p = {k: np.asarray(v) for k, v in params.items()}
    for i, speed in enumerate(("VC", "VD")):
        np.testing.assert_allclose(p["mach"][p["speed"] == i], float(speeds.mach(speed, 0.0)), rtol=1e-12)
    u = {(lab.split("-")[3], lab.split("-", 4)[4]): float(c.gust.velocity) for lab, c in zip(labels, cases)
         if lab.startswith("loaded") and "gust" in lab}
    np.testing.assert_allclose(u[("VD", "gust-vertical-H20")], 0.5 * u[("VC", "gust-vertical-H20")], rtol=1e-12)
    out = flexjax.sweep(cases, tmp_path / "campaign.h5", parameters=params, chunk_size=8, n_out=49,
                        integrator=flexjax.FixedStep(5e-3),
                        progress=False)
    assert out["failed"] == []
    data = flexjax.SweepFile.read(tmp_path / "campaign.h5")
    assert data.case_names == tuple(labels) and data.valid.all()
    nz = np.asarray(data.load_factor)[..., 2]
    for n_trim, count in ((2.5, 4), (-1.0, 2), (0.0, 2)):  # both mass cases: 2.5 at V_C and V_D, -1 at V_C, 0 at V_D
        rows = (p["kind"] == 1) & (p["trim_load_factor"] == n_trim)
        assert rows.sum() == count
        np.testing.assert_allclose(nz[rows], n_trim, atol=5e-3)


def test_a_given_airspeed_on_another_mach_number_s_aerodynamics(own_aircraft):
    """100 m/s TAS (or its EAS at altitude) on Mach 0.27 influence matrices
    (Mach 0.29 flown), the standard set-up of loads tools (70 m/s on Mach
    0.27 is a transport's): the condition flies that speed, its
    trim balances the weight at that dynamic pressure; a supersonic speed
    or both speeds given are refused, a Mach number far from the
    aerodynamics' is warned of."""
    from flexjax.aero import isa

    tas = flexjax.FlightCondition(own_aircraft, 0.27, 0.0, airspeed_m_s=100.0)
    assert float(tas.airspeed) == 100.0 and float(tas.mach) == pytest.approx(0.27)
    trim = flexjax.trim(tas)
    assert float(jnp.linalg.norm(trim.state.V)) == pytest.approx(100.0, rel=1e-12) and trim.residual < 1e-8
    sigma = float(isa(3000.0).density / isa(0.0).density)
    eas = flexjax.FlightCondition(own_aircraft, 0.27, 3000.0, eas_m_s=100.0)
    assert float(eas.airspeed) == pytest.approx(100.0 / np.sqrt(sigma), rel=1e-12)
    with pytest.raises(flexjax.InputError, match="not both"):
        flexjax.FlightCondition(own_aircraft, 0.27, 0.0, airspeed_m_s=70.0, eas_m_s=70.0)
    with pytest.raises(flexjax.InputError, match="below 1"):
        flexjax.FlightCondition(own_aircraft, 0.8, 0.0, airspeed_m_s=400.0)
    with pytest.raises(flexjax.InputError, match="positive"):
        flexjax.FlightCondition(own_aircraft, 0.27, 0.0, airspeed_m_s=-70.0)
    with pytest.warns(UserWarning, match="far from the aerodynamics"):
        flexjax.FlightCondition(own_aircraft, 0.7, 0.0, airspeed_m_s=70.0)
