"""The command line: every command answers --help; info, demo, gust-sweep and envelope run."""

import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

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
                 "--engines", "4001,4002,4003,4004", "--station-grids", "cluster"]) == 0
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
