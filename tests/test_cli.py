"""The command line: every command answers --help; info, demo, gust-sweep and envelope run."""

import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
from conftest import transport_campaign

import flexjax
from flexjax.cli import main


def test_info_prints_the_model_and_saves_it(capsys, tmp_path):
    assert main(["info", "--save", str(tmp_path / "m.h5")]) == 0
    out = capsys.readouterr().out
    model = flexjax.models.generic_transport()
    assert f"mass {float(model.structure.total_mass):,.1f} kg" in out and "first frequencies [Hz]" in out
    assert "% MAC" in out and "static margin" in out
    assert "V_S1" in out and "V_A" in out and "V_B" in out
    assert main(["info", str(tmp_path / "m.h5")]) == 0


@pytest.mark.slow
def test_demo_writes_results_and_figures(capsys, tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--coarse", "--n-modes", "12"]) == 0
    out = capsys.readouterr().out
    assert "largest coupled-vs-uncoupled differences" in out
    assert len(list(tmp_path.glob("*.png"))) == 5
    with h5py.File(tmp_path / "results.h5") as f:
        assert {"roll_full", "roll_none"} <= set(f["cases"])
        assert f["cases/roll_full"].attrs["loads_method"] == "fsm"
        assert "structure" in f and "stations" in f


@pytest.mark.slow
def test_gust_sweep_and_envelope_commands(capsys, tmp_path):
    assert main(["gust-sweep", "--out", str(tmp_path), "--coarse", "--gradients", "30", "--altitudes", "0",
                 "--mass-cases", "mtow,oew", "--n-modes", "6", "--chunk", "8"]) == 0
    # Unsteady by default: one DLM at the Mach number, an RFA per mass case.
    assert capsys.readouterr().out.count("unsteady aerodynamics, ") == 2
    with h5py.File(tmp_path / "sweep.h5") as f:
        assert f["sweep/station_loads"].shape[0] == 8  # 1 gradient x 2 directions x 2 signs x 2 masses
        assert (f["sweep/status"][()] == 1).all()
        stations = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=6).stations
        assert f["envelope/max/value"].shape == (stations.n_stations, 6)
        assert set(f["sweep/parameters"]) == {"kind", "gradient_m", "lateral", "negative", "altitude_m", "mass_case",
                                               "cg", "speed", "mach", "trim_load_factor"}
    assert len(list(tmp_path.glob("*.png"))) == 3
    (tmp_path / "figs").mkdir()
    assert main(["envelope", str(tmp_path / "sweep.h5"), "--out", str(tmp_path / "figs"),
                 "--stations", "fuselage_00,fuselage_04,fuselage_08", "--correlated", "vtp_root"]) == 0
    assert len(list((tmp_path / "figs").glob("*.png"))) == 3
    empty = tmp_path / "empty.h5"
    h5py.File(empty, "w").close()
    capsys.readouterr()
    assert main(["envelope", str(empty)]) == 2  # one line on stderr, no traceback (issue 15)
    assert "no /sweep group" in capsys.readouterr().err
    with pytest.raises(ValueError, match="no /sweep group"):
        main(["envelope", str(empty), "--debug"])


def test_example_deck_import_and_info(capsys, tmp_path):
    """The Nastran path from the shell: write the example deck, import it
    with its control setup, summarise the deck directly."""
    pytest.importorskip("pyNastran")
    assert main(["example-deck", "--out", str(tmp_path / "deck"), "--coarse"]) == 0
    deck = sorted(str(p) for p in (tmp_path / "deck").glob("*.bdf"))
    mats = str(tmp_path / "deck" / "example.mtx.h5")
    assert main(["import", *deck, "--matrices", mats, "--n-modes", "8", "--out", str(tmp_path / "m.h5"),
                 "--pitch", "ELEVR,ELEVL", "--roll", "AILOR:-1,AILOL:1", "--yaw", "RUDDER",
                 "--engines", "4001,4002,4003,4004"]) == 0
    model = flexjax.load_model(tmp_path / "m.h5")
    assert model.n_grids == 113 and model.n_modes == 8 and model.stations.n_stations == 55
    assert dict(model.control_setup.roll) == {"AILOR": -1.0, "AILOL": 1.0}
    capsys.readouterr()
    assert main(["info", *deck, "--matrices", mats, "--n-modes", "8"]) == 0
    out = capsys.readouterr().out
    assert "grids 113, elastic modes 8" in out and "aero panels 124 on 16 surfaces, camber/twist downwash" in out
    assert "stations 55" in out


@pytest.mark.parametrize("command", ["info", "import", "example-deck", "demo", "gust-sweep", "campaign", "envelope",
                                     "export-loads", "report", "size-wing", "flutter", "turbulence"])
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "usage: flexjax " + command in capsys.readouterr().out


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


@pytest.mark.long  # the Goland flutter point: test_flutter.py; the command's plumbing is the other commands'
def test_flutter_command_finds_the_goland_flutter(capsys, tmp_path):
    assert main(["flutter", "--goland", "--out", str(tmp_path), "--speeds", "155,160,170"]) == 0
    assert "flutter of symmetric mode" in capsys.readouterr().out
    with h5py.File(tmp_path / "flutter.h5") as f:
        speed = f["flutter/crossing_speed"][()]
        assert f["flutter/frequency_hz"].shape == (3, 8) and 160.0 < speed.min() < 170.0
    assert (tmp_path / "flutter.png").exists()


def test_turbulence_command_writes_limit_loads_and_figures(capsys, tmp_path):
    assert main(["turbulence", "--coarse", "--n-modes", "4", "--out", str(tmp_path)]) == 0
    with h5py.File(tmp_path / "turbulence.h5") as f:
        U = f.attrs["intensity_m_s"]
        for direction in ("vertical", "lateral"):
            g = f[direction]
            # (the difference of y_1g +- U A loses the digits of y_1g: round-off of the largest load)
            np.testing.assert_allclose(g["limit_max"][()] - g["limit_min"][()], 2 * U * g["a_bar"][()],
                                       rtol=1e-12, atol=1e-13 * np.abs(g["y_1g"][()]).max())
        assert 15.0 < U < 27.43  # U_sigma,ref at 6000 m times F_g
    assert len(list(tmp_path.glob("*.png"))) == 3


@pytest.mark.parametrize("given", ["", "--xla_cpu_use_fusion_emitters=true"])
def test_the_command_line_compiles_with_the_classic_emitters_unless_told_otherwise(given):
    """The command line sets XLA's classic fusion emitters before JAX starts
    (half the compile time on jax 0.10, the same run time); a choice in
    XLA_FLAGS is kept, and once JAX has started nothing changes."""
    script = ("import os, jax, flexjax; from flexjax._devices import compile_with_classic_emitters as c; "
              "first = c(); jax.numpy.zeros(1).block_until_ready(); os.environ['XLA_FLAGS'] = ''; "
              "print(first, c(), flexjax._devices.os.environ['XLA_FLAGS'] == '')")
    env = dict(os.environ, XLA_FLAGS=given)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ([str(not given), "False", "True"])


@pytest.mark.parametrize("setting", ["flexjax", "off", "user"])
def test_the_command_line_keeps_compiled_code_in_a_cache_folder(tmp_path, setting):
    """`use_compilation_cache` (called by the command line) points JAX's
    persistent cache at FLEXJAX_JAX_CACHE (and it fills), `off` leaves it
    unset, and a folder the user gave JAX is kept."""
    script = ("import jax, pathlib, sys; from flexjax._devices import use_compilation_cache; "
              "folder = use_compilation_cache(); print(folder); "
              "jax.config.update('jax_persistent_cache_min_compile_time_secs', 0); "
              "jax.jit(lambda x: jax.numpy.sin(x) * 3.0)(jax.numpy.ones(7)).block_until_ready(); "
              "print(jax.config.jax_compilation_cache_dir)")
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", "FLEXJAX_JAX_CACHE")}
    env["FLEXJAX_JAX_CACHE"] = "off" if setting == "off" else str(tmp_path / "ours")
    if setting == "user":
        env["JAX_COMPILATION_CACHE_DIR"] = str(tmp_path / "theirs")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    expected = {"flexjax": tmp_path / "ours", "off": None, "user": tmp_path / "theirs"}[setting]
    assert out.stdout.split() == [str(expected)] * 2
    if expected is not None:
        assert any(expected.iterdir())  # the compiled function is there
    assert not (tmp_path / "ours").exists() or setting == "flexjax"
