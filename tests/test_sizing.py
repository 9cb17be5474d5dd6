"""Wing sizing: the design map, the constraint Jacobian, and a converged sizing."""

import warnings

import equinox as eqx
import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax._apps._size_wing import run_wing_sizing

# Quasi-steady: the optimiser is under test here (unsteady gradients: test_sensitivity).
# Eight modes: with six, the sixth swaps with the seventh near the optimum
# (test_mode_swap_is_reported) and the constraints jump there.
SMALL = dict(aero_mesh="coarse", n_modes=8, gradients=(40.0,), duration=0.6, n_out=31, quasi_steady=True)
# Two designs near the optimum between which six retained modes swap one.
NEAR_OPTIMUM = np.array([[0.255, 0.814, 0.792, 0.782, 0.718, 0.619, 0.468, 0.404, 0.343, 0.25, 0.25, 0.25],
                         [0.251, 0.805, 0.784, 0.774, 0.710, 0.612, 0.462, 0.398, 0.338, 0.25, 0.25, 0.25]])


@pytest.fixture(scope="module")
def sizing():
    return flexjax.models.transport_wing_sizing_problem(**SMALL)


def test_design_map(sizing):
    model = sizing.problem.model
    x = jnp.linspace(0.5, 1.6, sizing.n_segments)
    p = sizing.parameters(x)
    group, names = np.asarray(model.stiffness.group), model.stiffness.group_names
    for side in ("wing_right", "wing_left"):
        np.testing.assert_allclose(p.stiffness_scale[group == names.index(side)], x, rtol=1e-15)
    others = ~np.isin(group, [names.index("wing_right"), names.index("wing_left")])
    np.testing.assert_array_equal(p.stiffness_scale[others], 1.0)
    assert float(jnp.sum(sizing.segment_mass_kg)) == pytest.approx(30_000.0, rel=1e-12)  # 15 t per wing
    assert float(sizing.wing_mass(x)) == pytest.approx(float(jnp.sum(p.item_scale * sizing.problem.items.mass))
                                                       - 6_500.0, rel=1e-12)  # HTP and VTP stay (4 t + 2.5 t)
    # The bending axis lies in the wing plane, normal to each element.
    conn, pos = np.asarray(model.stiffness.connectivity), np.asarray(model.structure.position)
    e = np.flatnonzero(group == names.index("wing_right"))
    span = pos[conn[e, 1]] - pos[conn[e, 0]]
    np.testing.assert_allclose(np.einsum("ka,ka->k", span, np.asarray(sizing.bending_axis)), 0.0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.long  # the sensitivity tests check the same gradients against central differences
def test_constraint_jacobian_matches_central_differences(sizing):
    x = jnp.full(sizing.n_segments, 1.0).at[3].set(0.8)
    r, ok, jac = sizing.constraints_and_jacobian(x)
    assert bool(ok.all())
    v = jnp.asarray(np.random.default_rng(3).normal(size=sizing.n_segments))
    h = 1e-4
    rp, rm = (sizing.constraints(x + s * h * v)[0] for s in (1.0, -1.0))
    fd = (rp - rm) / (2 * h)
    np.testing.assert_allclose(jac @ v, fd, rtol=1e-4, atol=1e-4 * float(jnp.max(jnp.abs(fd))))
    # A thicker segment carries its bending at a lower stress.
    assert float(jac[3, 3]) < 0


@pytest.mark.slow
@pytest.mark.long  # 50 s, 100 s with an empty compilation cache (three compilations): beyond the CI's time
def test_sizing_converges_to_a_feasible_lighter_wing(sizing, tmp_path):
    """`run_wing_sizing` (what `flexjax size-wing` runs) on the fixture's problem."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no mode swap on the way
        _, result = run_wing_sizing(tmp_path, sizing=sizing)
    assert result.success, result.message
    assert result.ratio0.max() > 1.0  # the start violates the allowable
    # SLSQP ends within its tolerance (size_wing's default 1e-5) of the constraints.
    assert result.ratio_max.max() <= 1.0 + 1e-3 and result.ratio.max() <= 1.0 + 1e-5
    assert result.wing_mass_kg < result.wing_mass0_kg
    # Fully stressed where the strength governs: every inboard segment off its
    # lower thickness bound is at its allowable to SLSQP's tolerance (one at
    # the bound may be below).
    free = result.x[:5] > sizing.bounds[0] + 1e-6
    assert free.sum() >= 3 and np.all(result.ratio[:5][free] > 1.0 - 1e-4)
    assert np.all(result.ratio[:5][~free] <= 1.0 + 1e-5)
    # The resizing brings the design near the optimum: SLSQP only polishes.
    stage = list(result.history["stage"])
    assert stage[0] == "start" and "resize" in stage and result.jacobians <= 10
    resized = result.history["wing_mass_kg"][len(stage) - 1 - stage[::-1].index("resize")]
    assert abs(resized - result.wing_mass_kg) < 0.01 * result.wing_mass_kg
    h = result.history
    assert h["x"].shape == (len(h["wing_mass_kg"]), sizing.n_segments)
    with h5py.File(tmp_path / "sizing.h5") as f:
        np.testing.assert_array_equal(f["sizing/x"][()], result.x)
        assert [v.decode() for v in f["sizing/history/stage"][()]] == stage
        assert f["sizing"].attrs["message"] == result.message
    assert (tmp_path / "sizing_history.png").stat().st_size > 0
    assert (tmp_path / "sizing_distribution.png").stat().st_size > 0


def test_mode_swap_is_reported(sizing):
    """Between two designs near the optimum the sixth and seventh modes
    cross: a six-mode basis loses one (warned), eight modes hold both."""
    from flexjax._design._sizing import _ModeWatch

    def watched(s):
        watch = _ModeWatch(s)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for x in NEAR_OPTIMUM:
                watch(x)
        return [str(w.message) for w in caught]

    assert watched(sizing) == []
    modes = sizing.problem.model.modes
    six = flexjax.Modes(modes.shapes[..., :6], modes.frequency_hz[:6], modes.damping_ratio[:6])
    (message,) = watched(eqx.tree_at(lambda s: s.problem.model.modes, sizing, six))
    assert "mode(s) 6 swapped" in message and "more modes" in message
