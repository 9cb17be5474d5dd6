"""The on-disk cache of aerodynamic influence matrices (`flexjax/aero/_cache.py`):
a hit returns the computed matrices bit for bit without computing, any
changed input misses, concurrent writers leave a whole entry, a damaged
entry is recomputed, the size bound holds, and `off` bypasses it."""

import threading

import equinox as eqx
import jax
import numpy as np
import pytest

import flexjax
from flexjax.aero import _aic, _cache

K = np.array([0.0, 0.05, 0.3])


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("FLEXJAX_AERO_CACHE", str(tmp_path / "aero"))
    return tmp_path / "aero"


@pytest.fixture
def counted(monkeypatch):
    """Counts panelaero's DLM and VLM calls."""
    calls = {"dlm": 0, "vlm": 0}
    dlm, vlm = _aic._dlm, _aic.VLM.calc_Qjj

    def counting_dlm(*args):
        calls["dlm"] += 1
        return dlm(*args)

    def counting_vlm(*args):
        calls["vlm"] += 1
        return vlm(*args)

    monkeypatch.setattr(_aic, "_dlm", counting_dlm)
    monkeypatch.setattr(_aic.VLM, "calc_Qjj", counting_vlm)
    return calls


def test_a_hit_returns_the_computed_matrices_without_computing(coarse, folder, counted):
    panels = coarse.aero.panels
    first = _aic.dlm_aic(panels, 0.6, K, workers=1)
    steady = _aic.vlm_aic(panels, 0.6)
    assert counted == {"dlm": 1, "vlm": 1} and len(list(folder.glob("*.npy"))) == 2
    again, steady_again = _aic.dlm_aic(panels, 0.6, K, workers=2), _aic.vlm_aic(panels, 0.6)
    assert counted == {"dlm": 1, "vlm": 1}  # nothing computed the second time, on any number of threads
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(steady_again, steady)


@pytest.mark.parametrize("change", ["mach", "frequencies", "geometry"])
def test_any_changed_input_misses(coarse, folder, counted, change):
    panels = coarse.aero.panels
    _aic.dlm_aic(panels, 0.6, K, workers=1)
    mach, k = 0.6, K
    if change == "mach":
        mach = 0.6 + 1e-12
    elif change == "frequencies":
        k = K * (1.0 + 1e-12)
    else:
        panels = eqx.tree_at(lambda p: p.corners, panels, panels.corners.at[0, 0, 0].add(1e-9))
    _aic.dlm_aic(panels, mach, k, workers=1)
    assert counted["dlm"] == 2 and len(list(folder.glob("dlm-*.npy"))) == 2


def test_concurrent_writers_of_one_entry_leave_it_whole(coarse, folder):
    q = _aic.dlm_aic(coarse.aero.panels, 0.5, K, workers=1)
    path = next(folder.glob("dlm-*.npy"))
    path.unlink()
    threads = [threading.Thread(target=_cache._store, args=(folder, path, q)) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_array_equal(np.load(path), q)
    assert list(folder.glob("*.partial")) == []


def test_a_damaged_entry_is_warned_of_recomputed_and_replaced(coarse, folder, counted):
    q = _aic.dlm_aic(coarse.aero.panels, 0.5, K, workers=1)
    path = next(folder.glob("dlm-*.npy"))
    path.write_bytes(path.read_bytes()[:100])  # truncated, as by a full disk
    with pytest.warns(UserWarning, match="is damaged"):
        again = _aic.dlm_aic(coarse.aero.panels, 0.5, K, workers=1)
    assert counted["dlm"] == 2
    np.testing.assert_array_equal(again, q)
    np.testing.assert_array_equal(np.load(path), q)


def test_the_size_bound_removes_the_least_recently_used(coarse, folder, monkeypatch):
    panels = coarse.aero.panels
    _aic.dlm_aic(panels, 0.5, K, workers=1)
    size = next(folder.glob("dlm-*.npy")).stat().st_size
    monkeypatch.setenv("FLEXJAX_AERO_CACHE_MAX_GB", str(2.5 * size / 1e9))  # room for two entries
    for mach in (0.6, 0.7):
        _aic.dlm_aic(panels, mach, K, workers=1)
    kept = sorted(folder.glob("dlm-*.npy"))
    assert len(kept) == 2
    assert _cache.entry_key("dlm", _aic._arrays(_aic.aerogrid(panels)), 0.5, K) not in " ".join(p.name for p in kept)


def test_off_bypasses_the_cache(coarse, tmp_path, monkeypatch, counted):
    monkeypatch.setenv("FLEXJAX_AERO_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    for _ in range(2):
        _aic.dlm_aic(coarse.aero.panels, 0.5, K, workers=1)
    assert counted["dlm"] == 2 and list(tmp_path.rglob("*.npy")) == []


def test_a_folder_that_cannot_be_written_is_warned_of_and_the_matrices_computed(coarse, tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("a file where the folder would be")
    monkeypatch.setenv("FLEXJAX_AERO_CACHE", str(blocked / "aero"))
    monkeypatch.setattr(_cache, "_warned", set())
    with pytest.warns(UserWarning, match="cannot write"):
        q = _aic.dlm_aic(coarse.aero.panels, 0.5, K, workers=1)
    assert q.shape == (3, coarse.aero.panels.n_panels, coarse.aero.panels.n_panels)


def test_a_second_rfa_fit_of_one_model_does_no_dlm(coarse_condition, folder, counted):
    """`fit_model_rfa` (under every job's unsteady set-up) reads the DLM
    from the cache the second time, and fits the same approximation."""
    model = coarse_condition.model
    a = flexjax.aero.fit_model_rfa(model, coarse_condition.aero, nodal=True)
    calls = counted["dlm"]
    b = flexjax.aero.fit_model_rfa(model, coarse_condition.aero, nodal=True)
    assert calls >= 1 and counted["dlm"] == calls
    leaves = lambda rfa: jax.tree_util.tree_leaves(eqx.filter(rfa, eqx.is_array))
    for x, y in zip(leaves(a), leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
