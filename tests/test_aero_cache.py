"""The on-disk cache of aerodynamic matrices and fits (`flexjax/aero/_cache.py`):
a hit returns the computed matrices bit for bit without computing, any
changed input misses, the same panels about another origin share an entry
(and panelaero agrees that the matrices are the same), concurrent writers
leave a whole entry, a damaged entry is recomputed, the size bound holds,
and `off` bypasses it; the minimum-state fit likewise."""

import shutil
import threading

import equinox as eqx
import jax
import jax.numpy as jnp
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
        panels = eqx.tree_at(lambda p: p.corners, panels, panels.corners.at[0, 0, 0].add(1e-6))
    _aic.dlm_aic(panels, mach, k, workers=1)
    assert counted["dlm"] == 2 and len(list(folder.glob("dlm-*.npy"))) == 2


def _shifted(panels, offset):
    """The panels, every point moved by `offset` [m] (as about another c.g.)."""
    return eqx.tree_at(lambda p: (p.corners, p.control_point, p.load_point), panels,
                       (panels.corners + offset[None, None], panels.control_point + offset[None],
                        panels.load_point + offset[None]))


def test_the_same_panels_about_another_origin_share_an_entry(coarse, folder, counted):
    """The mass cases' body axes sit at their own c.g.: the panels are the
    same, moved. One entry serves them, and it is what panelaero computes
    for the moved panels as they are (to round-off: the kernels see only
    differences of positions)."""
    panels, offset = coarse.aero.panels, jnp.array([-0.71148327, 0.0, 0.13053704])
    q = _aic.dlm_aic(panels, 0.6, K, workers=1)
    moved = _aic.dlm_aic(_shifted(panels, offset), 0.6, K, workers=1)
    assert counted["dlm"] == 1
    np.testing.assert_array_equal(moved, q)
    grid = _aic.aerogrid(panels)
    for name in ("offset_j", "offset_l", "offset_k", "offset_P1", "offset_P3"):  # absolute, as panelaero had them
        grid[name] = grid[name] + 23.7 + np.asarray(offset) * np.array([-1.0, 1.0, -1.0])
    with np.errstate(all="ignore"):
        direct = _aic.DLM.calc_Qjjs(grid, [0.6], K)[0]
    np.testing.assert_allclose(moved, direct, rtol=0, atol=1e-9 * np.abs(direct).max())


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


K_FIT = np.concatenate([[0.0], np.geomspace(0.012, 1.2, 5)])  # few frequencies: a quick fit


@pytest.fixture
def fits(monkeypatch):
    """Counts the RFA fits computed and the DLM matrices `fit_model_rfa` asks for."""
    from flexjax.aero import _model_rfa

    calls = {"fit": 0, "dlm": 0}
    fit, dlm = _model_rfa._fit, _model_rfa.dlm_aic

    def counting_fit(*args):
        calls["fit"] += 1
        return fit(*args)

    def counting_dlm(*args, **kwargs):
        calls["dlm"] += 1
        return dlm(*args, **kwargs)

    monkeypatch.setattr(_model_rfa, "_fit", counting_fit)
    monkeypatch.setattr(_model_rfa, "dlm_aic", counting_dlm)
    return calls


def _leaves(rfa):
    return jax.tree_util.tree_leaves(eqx.filter(rfa, eqx.is_array))


def test_a_fit_is_computed_once_and_read_bit_for_bit_without_the_dlm(coarse_condition, folder, fits):
    model, system = coarse_condition.model, coarse_condition.aero
    first = flexjax.aero.fit_model_rfa(model, system, nodal=True, k_reduced=K_FIT)
    assert fits == {"fit": 1, "dlm": 1} and len(list(folder.glob("rfa-*.npz"))) == 1
    again = flexjax.aero.fit_model_rfa(model, system, nodal=True, k_reduced=K_FIT)
    assert fits == {"fit": 1, "dlm": 1}  # read: neither fitted nor the DLM read
    for x, y in zip(_leaves(first), _leaves(again), strict=True):
        np.testing.assert_array_equal(x, y)
    assert float(again.error.max()) < 0.05


@pytest.fixture(scope="module")
def filled_cache(tmp_path_factory, coarse_condition):
    """A cache folder holding the fit of `K_FIT` (and its DLM), made once."""
    path = tmp_path_factory.mktemp("filled") / "aero"
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("FLEXJAX_AERO_CACHE", str(path))
        flexjax.aero.fit_model_rfa(coarse_condition.model, coarse_condition.aero, nodal=True, k_reduced=K_FIT)
    return path


@pytest.mark.parametrize("change", ["mach", "kinematics", "rows", "states", "poles", "frequencies", "matrices"])
def test_a_fit_of_other_inputs_misses(coarse_condition, folder, filled_cache, fits, change):
    """A cache that holds the fit of these inputs but one: that one is fitted
    and stored beside it."""
    model, system = coarse_condition.model, coarse_condition.aero
    shutil.copytree(filled_cache, folder, dirs_exist_ok=True)
    assert len(list(folder.glob("rfa-*.npz"))) == 1
    options = dict(nodal=True, k_reduced=K_FIT)
    if change == "mach":
        system = eqx.tree_at(lambda s: s.mach, system, system.mach + 1e-9)
    elif change == "kinematics":  # other mode shapes, or another c.g.: another input basis
        system = eqx.tree_at(lambda s: s.n_dot_u, system, system.n_dot_u * (1.0 + 1e-3))
    elif change == "rows":
        options["nodal"] = False
        options["states"] = "inputs"
    elif change == "states":
        options["states_per_pole"] = 4
    elif change == "poles":
        options["n_poles"] = 6
    elif change == "frequencies":
        options["k_reduced"] = K_FIT * (1.0 + 1e-12)
    else:  # the matrices given instead of the DLM's
        b = 0.5 * model.aero.chord_m
        options["Q_k"] = _aic.dlm_aic(model.aero.panels, float(system.mach), K_FIT / b) * (1.0 + 1e-3)
    flexjax.aero.fit_model_rfa(model, system, **options)
    assert fits["fit"] == 1 and len(list(folder.glob("rfa-*.npz"))) == 2


def test_round_off_of_a_fit_s_derived_inputs_hits(coarse_condition, folder, fits):
    """The input directions come from the mode shapes, whose last bits
    change with the core count; the minimum-state fit amplifies them to
    tens of percent in its coefficients, so an exact key missed on another
    core count and an unsteady sweep resumed there was refused. Round-off
    (here 1e-13) of the derived inputs reads the fit; 1e-3 misses (above)."""
    model, system = coarse_condition.model, coarse_condition.aero
    first = flexjax.aero.fit_model_rfa(model, system, nodal=True, k_reduced=K_FIT)
    wobbled = eqx.tree_at(lambda s: s.n_dot_u, system, system.n_dot_u * (1.0 + 1e-13))
    again = flexjax.aero.fit_model_rfa(model, wobbled, nodal=True, k_reduced=K_FIT)
    assert fits["fit"] == 1
    np.testing.assert_array_equal(np.asarray(again.A), np.asarray(first.A))


def test_a_damaged_fit_is_warned_of_and_fitted_again(coarse_condition, folder, fits):
    model, system = coarse_condition.model, coarse_condition.aero
    first = flexjax.aero.fit_model_rfa(model, system, nodal=True, k_reduced=K_FIT)
    path = next(folder.glob("rfa-*.npz"))
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte inside an array: the zip's CRC no longer holds
    path.write_bytes(bytes(data))
    with pytest.warns(UserWarning, match="is damaged"):
        again = flexjax.aero.fit_model_rfa(model, system, nodal=True, k_reduced=K_FIT)
    assert fits["fit"] == 2
    for x, y in zip(_leaves(first), _leaves(again), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12 * float(np.abs(np.asarray(x)).max()))


def test_a_fit_that_is_refused_is_not_cached(folder):
    model = flexjax.models.goland_wing(n_span=6, n_chord=3, n_modes=2)
    system = flexjax.aero.AeroSystem.from_model(model, 0.1)
    with pytest.raises(flexjax.InputError, match="singular"):
        flexjax.aero.fit_model_rfa(model, system, nodal=True, states_per_pole=12, k_reduced=K_FIT)
    assert list(folder.glob("rfa-*")) == []
