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
    out = flexjax.sweep(cases, tmp_path / "own.h5", chunk_size=2, n_out=21, dt=4e-3, progress=False)
    assert out["failed"] == []
    data = flexjax.SweepFile.read(tmp_path / "own.h5")
    single = flexjax.run_case(cases[1], n_out=21, dt=4e-3)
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
