"""The command line: every command answers --help; info, demo, gust-sweep and envelope run."""

import h5py
import pytest

import flexjax
from flexjax.cli import main


def test_info_prints_the_model_and_saves_it(capsys, tmp_path):
    assert main(["info", "--save", str(tmp_path / "m.h5")]) == 0
    out = capsys.readouterr().out
    model = flexjax.models.generic_transport()
    assert f"mass {float(model.structure.total_mass):,.1f} kg" in out and "first frequencies [Hz]" in out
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
    with h5py.File(tmp_path / "sweep.h5") as f:
        assert f["sweep/station_loads"].shape[0] == 8  # 1 gradient x 2 directions x 2 signs x 2 masses
        assert (f["sweep/status"][()] == 1).all()
        stations = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=6).stations
        assert f["envelope/max/value"].shape == (stations.n_stations, 6)
        assert set(f["sweep/parameters"]) == {"gradient_m", "lateral", "negative", "altitude_m", "mass_case"}
    assert len(list(tmp_path.glob("*.png"))) == 3
    (tmp_path / "figs").mkdir()
    assert main(["envelope", str(tmp_path / "sweep.h5"), "--out", str(tmp_path / "figs"),
                 "--stations", "fuselage_00,fuselage_04,fuselage_08", "--correlated", "vtp_root"]) == 0
    assert len(list((tmp_path / "figs").glob("*.png"))) == 3
    empty = tmp_path / "empty.h5"
    h5py.File(empty, "w").close()
    with pytest.raises(ValueError, match="no /sweep group"):
        main(["envelope", str(empty)])


@pytest.mark.parametrize("command", ["info", "demo", "gust-sweep", "envelope", "size-wing"])
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "usage: flexjax " + command in capsys.readouterr().out
