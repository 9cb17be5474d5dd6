import equinox as eqx
import h5py
import jax
import numpy as np
import pytest
from conftest import make_random_model

import flexjax


def assert_models_equal(a, b):
    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    assert ta == tb
    for x, y in zip(la, lb):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("kind", ["elements", "dense", "sparse", "modes_only"])
def test_round_trip_is_exact(kind, transport, tmp_path):
    if kind == "elements":
        model = transport
    elif kind == "dense":
        model = flexjax.Model(
            transport.structure, transport.modes, flexjax.DenseStiffness(transport.K_gg()), "dense"
        )
    elif kind == "sparse":
        model = flexjax.Model(transport.structure, transport.modes,
                              flexjax.SparseStiffness.from_scipy(transport.stiffness.to_scipy(transport.n_grids)),
                              "sparse")
    else:
        model = make_random_model(0, stiffness=False)
    path = tmp_path / "model.h5"
    flexjax.save_model(model, path)
    loaded = flexjax.load_model(path, free_free=kind != "modes_only")  # random shapes are not free-free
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
    # Finite but wrong (issue 15, finding 2): each loaded silently before.
    "complex masses": (dict(dataset="structure/mass", value=lambda a: a + 1j),
                       r"structure/mass has dtype complex128: expected real numbers"),
    "negative panel area": (dict(dataset="aero/panels/area", value=_set(7, -1.5)),
                            r"aero/panels/area\[7\] = -1.5: must be > 0"),
    "NaN panel corner": (dict(dataset="aero/panels/corners", value=_set((3, 1, 2), np.nan)),
                         r"aero/panels/corners\[3, 1, 2\] = nan: values must be finite"),
    "normal not unit": (dict(dataset="aero/panels/normal", value=lambda a: 2 * a),
                        r"aero/panels/normal\[0\] has length 2: must be a unit vector"),
    "control row count": (dict(dataset="aero/panels/control_panels", value=lambda a: a[:-1]),
                          r"aero/panels/control_panels has \d+ rows, aero/panels/control_names \d+ names"),
    "spline onto a missing grid": (dict(dataset="aero/spline/load_grid", value=_set(0, 424242)),
                                   r"aero/spline/load_grid names grid id 424242"),
    "station axes scaled": (dict(dataset="stations/axes", value=lambda a: 3 * a),
                            r"stations/axes\[0\] .* is not a rotation"),
    "outboard one half": (dict(dataset="stations/outboard", value=lambda a: 0.5 * a),
                          r"stations/outboard\[0, \d+\] = 0.5 .* must be 0 or 1"),
    "two station names": (dict(dataset="stations/names", value=np.array([b"a", b"b"])),
                          r"stations/names has 2 names for \d+ stations"),
    "NaN station point": (dict(dataset="stations/point", value=_set((1, 0), np.nan)),
                          r"stations/point\[1, 0\] = nan"),
    "mode rows shuffled": (dict(dataset="modes/shapes", value=lambda a: np.random.default_rng(0).permutation(a)),
                           r"modes/shapes\[:, :, \d+\] is not free-free"),
    "rigid-body mode as elastic": (dict(dataset="modes/shapes", value=lambda a: np.concatenate(
        [np.broadcast_to(np.eye(6)[:, 2:3], (a.shape[0], 6, 1)), a[:, :, 1:]], axis=2)),
        r"modes/shapes\[:, :, 0\] is not free-free: .* rigid-body z mode"),
    "frequencies x10": (dict(dataset="modes/frequency_hz", value=lambda a: 10 * a),
                        r"modes/frequency_hz\[\d+\] = .* the stored stiffness gives"),
    "modes of another stiffness": (dict(dataset="stiffness/scale", value=lambda a: 2 * a),
                                   r"modes and stiffness belong to different models"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_raise_errors_naming_the_field(case, transport, tmp_path):
    path = tmp_path / "bad.h5"
    flexjax.save_model(transport, path)
    edit, message = BAD_FILES[case]
    corrupt(path, **edit)
    with pytest.raises(flexjax.ModelError, match=message):
        flexjax.load_model(path)


def edit_attribute(path, group, name, value):
    with h5py.File(path, "a") as f:
        if value is None:
            del f[group].attrs[name]
        else:
            f[group].attrs[name] = value


BAD_ATTRIBUTES = {
    "format_version as text": (("/", "format_version", "1.0"), r"format_version = '1.0', expected an integer"),
    "no reference area": (("aero", "area_m2", None), r"aero: attribute area_m2 missing"),
    "not a flexjax file": (("/", "format", "other"), r"attribute format = 'other'"),
}


@pytest.mark.parametrize("case", list(BAD_ATTRIBUTES))
def test_bad_attributes_raise_model_errors(case, transport, tmp_path):
    path = tmp_path / "bad.h5"
    flexjax.save_model(transport, path)
    edit, message = BAD_ATTRIBUTES[case]
    edit_attribute(path, *edit)
    with pytest.raises(flexjax.ModelError, match=message):
        flexjax.load_model(path)


@pytest.mark.parametrize("damage", ["truncated", "text", "empty", "missing"])
def test_unreadable_files_raise_model_errors(damage, transport, tmp_path):
    path = tmp_path / "model.h5"
    flexjax.save_model(transport, path)
    if damage == "truncated":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "text":
        path.write_text("GRID,1,,0.,0.,0.\n")
    elif damage == "empty":
        path.write_bytes(b"")
    else:
        path.unlink()
    with pytest.raises(flexjax.ModelError, match="no such file" if damage == "missing" else "not a readable HDF5"):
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


def test_cases_do_not_carry_the_cached_aic(coarse_trim):
    """A case's load model holds only what the solve needs: not the
    model's cached DLM matrices (complex; diffrax warns on them)."""
    model = flexjax.aero.with_aic(coarse_trim.condition.model, 0.5, [0.05])
    trim = eqx.tree_at(lambda t: t.condition.model, coarse_trim, model)
    case = flexjax.cases.gust_encounter(trim, gradient_m=30.0, duration=0.2)
    assert any(np.iscomplexobj(x) for x in jax.tree_util.tree_leaves(case))  # the case keeps its trim
    assert not any(np.iscomplexobj(x) for x in jax.tree_util.tree_leaves(case.loads))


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
