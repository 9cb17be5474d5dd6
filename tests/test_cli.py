"""The command line: `flexjax info` and `flexjax demo`."""

import h5py
import pytest

from flexjax.cli import main


def test_info_prints_the_model_and_saves_it(capsys, tmp_path):
    assert main(["info", "--save", str(tmp_path / "m.h5")]) == 0
    out = capsys.readouterr().out
    assert "mass 250,500.0 kg" in out and "first frequencies [Hz]" in out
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
