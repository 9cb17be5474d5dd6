"""The command line's campaign: its cases at the design speeds, and the
command flying every dimension of the matrix (apart from tests/test_cli.py
so that a second worker takes them)."""

import numpy as np
import pytest
from conftest import transport_campaign

import flexjax
from flexjax.cli import main


def test_campaign_cases_at_the_design_speeds():
    """gust-sweep --speeds VC,VD: each altitude flies at V_C/M_C and V_D/M_D
    of the transport's design speeds, the gusts with U_ref F_g at V_C and
    half of it at V_D (CS 25.341(a)(5)); parameters record speed and Mach."""
    altitudes = (0.0, 9000.0)
    cases, params, _ = transport_campaign(gradients=(30.0,), altitudes=altitudes, mass_cases=("mtow",),
                                          speeds=("VC", "VD"), maneuvers=False, aero_mesh="coarse", n_modes=4)
    assert len(cases) == 2 * 2 * 4
    speeds = flexjax.models.DESIGN_SPEEDS
    p = {k: np.asarray(v) for k, v in params.items()}
    order = np.lexsort((p["negative"], p["lateral"], p["speed"], p["altitude_m"]))  # the file's order is by duration
    mach = p["mach"][order].reshape(2, 2, 4)[:, :, 0]
    np.testing.assert_allclose(mach, [[speeds.mach(s, h) for s in ("VC", "VD")] for h in altitudes], rtol=1e-12)
    assert mach[1, 0] == pytest.approx(0.86) and mach[0, 0] < 0.86  # Mach-limited at 9 km, EAS at sea level
    u = np.array([float(c.gust.velocity) for c in cases])[order].reshape(2, 2, 4)
    np.testing.assert_allclose(u[:, 1], 0.5 * u[:, 0], rtol=1e-12)
    w = flexjax.models.WEIGHTS_KG
    f_g = float(flexjax.aero.flight_profile_alleviation(w["mtow"], w["mlw"], w["mzfw"],
                                                        flexjax.models.MAX_OPERATING_ALTITUDE_M, 0.0))
    np.testing.assert_allclose(u[0, 0, 0], float(flexjax.aero.design_gust_velocity(30.0, 0.0, f_g)), rtol=1e-12)


@pytest.mark.long  # the campaign's cases: test_campaign_cases_at_the_design_speeds
def test_campaign_cases_at_the_low_design_speeds():
    """--speeds VA,VB,VC: V_A and V_B from each mass case's stall speed
    (CS 25.335(c), (d)); at V_B gusts only, of the V_C gust velocity
    (25.341(a)(5)(i)); at V_A maneuvers only (balanced 2.5 and -1 g, rolls
    with the full aileron travel, yaws); a mass case without payload is
    flown once, whatever the c.g. variants asked."""
    from flexjax.campaign import LATERAL_COMMANDS_DEG
    from flexjax.models import DESIGN_SPEEDS, TRANSPORT_CL_MAX, TRANSPORT_LIFT_SLOPE

    cases, params, models = transport_campaign(gradients=(30.0,), altitudes=(4000.0,), mass_cases=("mzfw", "oew"),
                                               speeds=("VA", "VB", "VC"), cgs=("mid", "aft"), maneuvers=True,
                                               aero_mesh="coarse", n_modes=4, quasi_steady=True)
    assert len(models) == 3  # mzfw mid and aft, oew once
    p = {k: np.asarray(v) for k, v in params.items()}
    assert set(p["cg"][p["mass_case"] == 1]) == {0}  # as "mid"
    sound = float(flexjax.aero.isa(4000.0).speed_of_sound)
    for im, model in ((0, models[0]), (1, models[2])):
        low = flexjax.cases.low_speeds(DESIGN_SPEEDS, float(model.structure.total_mass), model.aero.area_m2,
                                       model.aero.chord_m, cl_max=TRANSPORT_CL_MAX, lift_slope=TRANSPORT_LIFT_SLOPE,
                                       altitude_m=4000.0)
        for i_speed, key in ((0, "va_tas"), (1, "vb_tas")):
            rows = (p["mass_case"] == im) & (p["speed"] == i_speed)
            np.testing.assert_allclose(p["mach"][rows], float(low[key]) / sound, rtol=1e-12)
    va, vb, vc = (p["speed"] == i for i in range(3))
    assert set(p["kind"][vb]) == {0} and 0 not in set(p["kind"][va])
    assert [int(np.sum(va & (p["kind"] == k))) for k in (1, 2, 3)] == [2 * 3, 2 * 3, 2 * 3]
    assert sorted(set(p["trim_load_factor"][va & (p["kind"] == 1)])) == [-1.0, 2.5]
    u = np.array([float(c.gust.velocity) for c in cases])
    np.testing.assert_allclose(u[vb & (p["kind"] == 0)], u[vc & (p["kind"] == 0)], rtol=1e-12)
    # Open loop every case carries the wings-level hold, with gains on the yaws alone.
    holding = np.array([float(c.flight_control.K_phi) > 0 for c in cases])
    np.testing.assert_array_equal(holding, p["kind"] == 3)
    command = np.array([float(np.abs(np.asarray(c.flight_control.schedule.values)).max()) for c in cases])
    rolls = p["kind"] == 2
    np.testing.assert_allclose(command[va & rolls] / command[vc & rolls],
                               LATERAL_COMMANDS_DEG["VA"][0] / LATERAL_COMMANDS_DEG["VC"][0], rtol=1e-12)


@pytest.mark.slow
def test_campaign_command_flies_every_dimension(capsys, tmp_path):
    """`flexjax campaign` on the coarse mesh with two values of every
    dimension but the mass case (c.g., altitude, V_C/V_D, gradient; mass
    cases mix in `test_gust_sweep_and_envelope_commands`), at V_A and V_C:
    gusts in four directions at V_C, the CS 25.337 balanced maneuvers and
    the 25.349 roll and 25.351 yaw maneuvers to both sides at both speeds:
    one sweep file whose
    parameters name each case, whose balanced maneuvers hold their load
    factor, and whose envelope gives critical case, time and n_z; the
    command's defaults are the full campaign (10 gradients, 3 mass cases,
    3 c.g. variants, 4 altitudes, 4 speeds). Quasi-steady, for time: the gust-sweep
    test flies the default, unsteady aerodynamics."""
    assert main(["campaign", "--out", str(tmp_path), "--coarse", "--gradients", "9,107", "--altitudes", "0,8000",
                 "--mass-cases", "mtow", "--cgs", "forward,aft", "--speeds", "VA,VC", "--n-modes", "4",
                 "--chunk", "32", "--quasi-steady"]) == 0
    out = capsys.readouterr().out
    assert "left out" not in out
    data = flexjax.SweepFile.read(tmp_path / "sweep.h5")
    p = {k: np.asarray(v) for k, v in data.parameters.items()}
    points = 1 * 2 * 2  # mass x c.g. x altitude
    # Per point: 2 gradients x 4 directions at V_C; 2 balanced maneuvers, rolls and yaws to
    # either side at V_A and V_C (V_B and V_D: test_campaign_cases_at_the_*_design_speeds).
    assert [int(np.sum(p["kind"] == k)) for k in range(4)] == [8 * points] + 3 * [2 * 2 * points]
    assert p["kind"].size == points * (8 + 2 * (2 + 2 + 2))
    assert data.valid.all()
    # The rolls roll both ways from 1.67 g; the yaws yaw both ways.
    roll = p["kind"] == 2
    np.testing.assert_allclose(p["trim_load_factor"][roll], 2.5 * 2 / 3)
    # The symmetric aircraft: a maneuver to port mirrors the one to starboard (aft-body side force).
    side_force = np.asarray(data.station_loads)[:, :, data.station_index(["fuselage_08"])[0], 1]
    for kind in (2, 3):
        starboard, port = (side_force[(p["kind"] == kind) & (p["negative"] == side)] for side in (False, True))
        assert np.abs(starboard).max() > 1e3
        np.testing.assert_allclose(port, -starboard, atol=1e-6 * np.abs(starboard).max())
    nz = np.asarray(data.load_factor)[..., 2]  # (C, T)
    for n_trim in (2.5, -1.0):
        rows = (p["kind"] == 1) & (p["trim_load_factor"] == n_trim)
        assert rows.any()
        np.testing.assert_allclose(nz[rows], n_trim, atol=5e-3)
    gusts = p["kind"] == 0
    assert nz[gusts].max() > 1.5 and nz[gusts].min() < 0.5  # gusts swing n_z both ways about 1 g
    env = data.write_envelope()
    assert env["max"]["value"].shape == (len(data.station_names), 6)
    assert {"case", "time", "correlated", "load_factor"} <= set(env["max"])
    with pytest.raises(SystemExit):
        main(["campaign", "--help"])
    help_text = capsys.readouterr().out
    assert "9,15,22,30,40,50,62,76,91,107" in help_text and "mtow,mzfw,oew" in help_text
    assert "forward,mid,aft" in help_text and "0,4000,8000,12000" in help_text and "VA,VB,VC,VD" in help_text
