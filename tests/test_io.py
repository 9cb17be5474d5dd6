import h5py
import numpy as np
import pytest
from conftest import make_random_model

import flexjax


def assert_models_equal(a, b):
    la, ta = __import__("jax").tree_util.tree_flatten(a)
    lb, tb = __import__("jax").tree_util.tree_flatten(b)
    assert ta == tb
    for x, y in zip(la, lb):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("kind", ["elements", "dense", "modes_only"])
def test_round_trip_is_exact(kind, transport, tmp_path):
    if kind == "elements":
        model = transport
    elif kind == "dense":
        model = flexjax.Model(
            transport.structure, transport.modes, flexjax.DenseStiffness(transport.K_gg()), "dense"
        )
    else:
        model = make_random_model(0, stiffness=False)
    path = tmp_path / "model.h5"
    flexjax.save_model(model, path)
    loaded = flexjax.load_model(path)
    assert_models_equal(model, loaded)
    assert loaded.name == model.name
    with h5py.File(path) as f:
        assert f.attrs["format"] == "flexjax.model" and f.attrs["format_version"] == 1
        assert f["modes/shapes"].shape == (model.n_grids, 6, model.n_modes)


def corrupt(path, dataset, value=None, delete=False):
    with h5py.File(path, "a") as f:
        if delete:
            del f[dataset]
        else:
            data = value(f[dataset][()]) if callable(value) else value
            del f[dataset]
            f[dataset] = data


def _set(index, v):
    def edit(a):
        a = a.copy()
        a[index] = v
        return a
    return edit


BAD_FILES = {
    "missing dataset": (dict(dataset="structure/mass", delete=True), r"structure/mass: dataset missing"),
    "wrong shape": (dict(dataset="structure/position", value=lambda a: a[:, :2]),
                    r"structure/position has shape \(\d+, 2\), expected \(\d+, 3\)"),
    "negative mass": (dict(dataset="structure/mass", value=_set(3, -50.0)), r"structure/mass\[3\] = -50.0: masses must be >= 0"),
    "no mass at all": (dict(dataset="structure/mass", value=lambda a: 0 * a), r"structure/mass: every mass is zero"),
    "non-symmetric inertia": (dict(dataset="structure/inertia", value=_set((2, 0, 1), 123.0)),
                              r"structure/inertia\[2, 0, 1\] = 123.0 .* must be symmetric"),
    "non-positive-definite inertia": (dict(dataset="structure/inertia", value=_set((4, 2, 2), -1.0e6)),
                                      r"structure/inertia\[4\] has eigenvalues .* positive semi-definite"),
    "NaN": (dict(dataset="modes/shapes", value=_set((1, 2, 0), np.nan)), r"modes/shapes\[1, 2, 0\] = nan: values must be finite"),
    "modes of wrong grid count": (dict(dataset="modes/shapes", value=lambda a: a[:-1]),
                                  r"modes/shapes has \d+ grids, structure/grid_id has \d+"),
    "zero frequency": (dict(dataset="modes/frequency_hz", value=_set(0, 0.0)), r"modes/frequency_hz\[0\] = 0.0: .* must be > 0"),
    "frequency count": (dict(dataset="modes/frequency_hz", value=lambda a: a[:-1]), r"modes/frequency_hz has shape"),
    "unknown grid in stiffness": (dict(dataset="stiffness/connectivity", value=_set((0, 0), 99999)),
                                  r"stiffness/connectivity names grid id 99999"),
    "duplicate grid id": (dict(dataset="structure/grid_id", value=_set(1, 1001)), r"structure/grid_id: id 1001 appears 2 times"),
    "mass as text": (dict(dataset="structure/mass", value=lambda a: np.array([b"x"] * a.size)), r"structure/mass has dtype"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_raise_errors_naming_the_field(case, transport, tmp_path):
    path = tmp_path / "bad.h5"
    flexjax.save_model(transport, path)
    edit, message = BAD_FILES[case]
    corrupt(path, **edit)
    with pytest.raises(flexjax.ModelError, match=message):
        flexjax.load_model(path)


def test_not_a_flexjax_file(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1.0
    with pytest.raises(flexjax.ModelError, match="format"):
        flexjax.load_model(path)


def test_save_refuses_invalid_model(transport, tmp_path):
    bad = __import__("equinox").tree_at(lambda m: m.structure.mass, transport, transport.structure.mass.at[2].set(-1.0))
    with pytest.raises(flexjax.ModelError, match=r"structure/mass\[2\]"):
        flexjax.save_model(bad, tmp_path / "x.h5")


def test_aero_and_cached_aic_round_trip(tmp_path):
    model = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=6)
    model = flexjax.aero.with_aic(model, 0.5, [0.0, 0.05])
    assert model.aero.aic[0].Q.shape == (2, model.aero.panels.n_panels, model.aero.panels.n_panels)
    path = tmp_path / "aero.h5"
    flexjax.save_model(model, path)
    loaded = flexjax.load_model(path)
    assert_models_equal(model, loaded)
    assert loaded.aero.panels.control_names == model.aero.panels.control_names
    assert loaded.aero.aic[0].mach == 0.5
    np.testing.assert_array_equal(loaded.aero.find_aic(0.5, [0.0, 0.05]), model.aero.aic[0].Q)
    assert loaded.aero.find_aic(0.6, [0.0, 0.05]) is None
