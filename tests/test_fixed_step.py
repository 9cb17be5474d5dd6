"""The fixed-step scans (`ScanSteps`, and `GridSteps` with the outputs on
the step grid): the same solution as diffrax's own fixed-step loop, exact
derivatives in both modes, and the stop of a diverging solve."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax import aero
from flexjax._dynamics._eom import get_coupling
from flexjax._dynamics._fixed_step import GridSteps, ScanSteps, grid_solve, on_steps, scan_solve
from flexjax._dynamics._integrator import _Grid, _Loop, _Scan
from flexjax._dynamics._simulate import solve_case
from flexjax._forcing import AbstractTimeFunction, StageValues

GROWTH = 1.3  # [1/s]: dy/dt = GROWTH y


def growth(t, y, args):
    return GROWTH * y


def toy(y0, t1, ts, n_steps=40, stop=None):
    return scan_solve(growth, diffrax.Tsit5(), jnp.asarray(t1), jnp.asarray(0.05), y0, None,
                      ts, ScanSteps(n_steps), stop=stop)


def test_scan_solves_and_differentiates_exponential_growth():
    """Tsit5 at a step of 0.05 s on y' = 1.3 y: fifth order, so the error is
    about (1.3 x 0.05)^5 / 5! per step relative, 1e-8 over the run; the
    outputs between steps come from Tsit5's fourth-order dense output. The
    end time 1.23 s is no multiple of the step, and the steps beyond it
    (n = 40 covers 2 s) have zero length."""
    t1 = 1.23
    ts = jnp.linspace(0.0, t1, 17)
    ys, _, result, n = toy(jnp.asarray(2.0), t1, ts)
    assert result == diffrax.RESULTS.successful
    assert int(n) == 25  # ceil(1.23 / 0.05)
    np.testing.assert_allclose(ys, 2.0 * np.exp(GROWTH * np.asarray(ts)), rtol=1e-7)
    # d y(t1) / d y0 = exp(1.3 t1) in reverse and forward mode, and d y(t1) / d t1 = 1.3 y(t1).
    end = lambda y0, t: toy(y0, t, jnp.stack([t]))[0][0]
    dy0, dt1 = jax.grad(end, argnums=(0, 1))(jnp.asarray(2.0), jnp.asarray(t1))
    np.testing.assert_allclose(dy0, np.exp(GROWTH * t1), rtol=1e-7)
    np.testing.assert_allclose(dt1, GROWTH * 2.0 * np.exp(GROWTH * t1), rtol=1e-6)
    _, tangent = jax.jvp(lambda y0: end(y0, jnp.asarray(t1)), (jnp.asarray(2.0),), (jnp.asarray(1.0),))
    np.testing.assert_allclose(tangent, dy0, rtol=1e-12)


@pytest.mark.parametrize("differentiable", [True, False], ids=["own-stages", "diffrax-step"])
def test_scan_rates_at_step_ends_are_the_stages_rates(differentiable):
    """`ScanSteps(rates=True)`: the rate at outputs on the step grid is the
    first stage's (at a step's start) or the last's (at its end, first same
    as last): `f(t, y(t))` of the scan's own solution, here 1.3 y to
    round-off, in both scans. An output between step ends gets NaN, and a
    solver whose last stage is not its solution is refused."""
    ts = jnp.asarray([0.0, 0.05, 0.4, 1.0, 0.43])  # the last between steps
    ys, rates, _, _ = scan_solve(growth, diffrax.Tsit5(), jnp.asarray(1.0), jnp.asarray(0.05), jnp.asarray(2.0),
                                 None, ts, ScanSteps(40, differentiable, rates=True))
    np.testing.assert_allclose(rates[:4], GROWTH * ys[:4], rtol=1e-14)
    assert np.isnan(rates[4]) and np.isfinite(ys[4])
    assert on_steps(ts[:4], 0.05) and not on_steps(ts, 0.05)
    with pytest.raises(ValueError, match="first-same-as-last"):
        scan_solve(growth, diffrax.Heun(), jnp.asarray(1.0), jnp.asarray(0.05), jnp.asarray(2.0), None, ts,
                   ScanSteps(40, differentiable, rates=True))


class Forcing(AbstractTimeFunction):
    """`a cos(w t)`: a time function of the arguments, as a gust's sums are."""

    amplitude: jax.Array
    omega: float = 2.0

    def __call__(self, t):
        return self.amplitude * jnp.cos(self.omega * t)


def test_time_functions_reach_a_reverse_mode_scan_tabulated_at_the_stage_times():
    """y' = a cos(w t) with the forcing a time function in the arguments: a
    differentiable scan gives the vector field its values at the step's
    stage times (`StageValues`), the plain scan the function itself; both
    give the same solution (to round-off: the same arithmetic), near the
    exact a sin(w t) / w, and reverse mode the exact d y / d a = y / a.
    At a time it was not tabulated at, a `StageValues` returns NaN."""
    seen = []

    def field(t, y, forcing):
        seen.append(type(forcing))
        return forcing(t)

    t1, ts, a = 1.23, jnp.linspace(0.0, 1.23, 9), jnp.asarray(1.7)
    solve = lambda a, differentiable: scan_solve(field, diffrax.Tsit5(), jnp.asarray(t1), jnp.asarray(0.05),
                                                 jnp.asarray(0.0), Forcing(a), ts, ScanSteps(40, differentiable))[0]
    tabulated, plain = solve(a, True), solve(a, False)
    assert StageValues in seen and Forcing in seen
    np.testing.assert_allclose(tabulated, plain, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(plain, 1.7 * np.sin(2.0 * np.asarray(ts)) / 2.0, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(jax.grad(lambda a: solve(a, True)[-1])(a), plain[-1] / a, rtol=1e-12)
    stages = jax.tree_util.tree_map(lambda x: x[0], StageValues.of(Forcing(a), jnp.array([[0.0, 0.5]])))
    np.testing.assert_allclose(stages(jnp.asarray(0.5)), 1.7 * np.cos(1.0), rtol=1e-15)
    assert np.isnan(stages(jnp.asarray(0.3)))


def test_scan_stops_where_the_guard_says():
    """A stop at y > 4 (t = ln 2 / 1.3 = 0.533 s from y0 = 2): the outputs up
    to the stopping step are the solution, the later ones NaN, and the
    result says an event occurred."""
    ts = jnp.linspace(0.0, 1.5, 31)
    ys, _, result, _ = toy(jnp.asarray(2.0), 1.5, ts, stop=lambda t, y, args: y > 4.0)
    assert result == diffrax.RESULTS.event_occurred
    ys, t = np.asarray(ys), np.asarray(ts)
    good = t <= 0.55  # the step (0.5, 0.55] crosses y = 4
    np.testing.assert_allclose(ys[good], 2.0 * np.exp(GROWTH * t[good]), rtol=1e-7)
    assert np.all(np.isnan(ys[~good]))


def test_grid_solve_on_exponential_growth_and_its_stop():
    """`GridSteps`: outputs every 4 steps of 0.05 s on y' = 1.3 y are the
    solution to Tsit5's 1e-8 and their rates 1.3 y to round-off (the last
    stage's); with a stop at y > 4 the outputs up to the step that crosses
    it (t = 0.533 s, in the step (0.5, 0.55]) are kept, later ones NaN, and
    the steps taken end there. Output times off one common grid get none."""
    ts = jnp.linspace(0.0, 1.6, 9)  # every 0.2 s
    steps = GridSteps.of(ts, 0.05)
    assert steps == GridSteps(4)
    ys, rates, result, n = grid_solve(growth, diffrax.Tsit5(), jnp.asarray(0.05), jnp.asarray(2.0), None, ts, steps)
    assert result == diffrax.RESULTS.successful and int(n) == 32
    np.testing.assert_allclose(ys, 2.0 * np.exp(GROWTH * np.asarray(ts)), rtol=1e-7)
    np.testing.assert_allclose(rates, GROWTH * np.asarray(ys), rtol=1e-14)
    fine = jnp.linspace(0.0, 1.0, 21)  # every step
    ys, _, result, n = grid_solve(growth, diffrax.Tsit5(), jnp.asarray(0.05), jnp.asarray(2.0), None, fine,
                                  GridSteps.of(fine, 0.05), stop=lambda t, y, args: y > 4.0)
    assert result == diffrax.RESULTS.event_occurred and int(n) == 11
    ys, t = np.asarray(ys), np.asarray(fine)
    good = t <= 0.55 + 1e-12
    np.testing.assert_allclose(ys[good], 2.0 * np.exp(GROWTH * t[good]), rtol=1e-7)
    assert np.all(np.isnan(ys[~good]))
    for off in (jnp.linspace(0.0, 1.0, 7), jnp.linspace(0.1, 1.0, 10), jnp.asarray([0.0, 0.1, 0.3])):
        assert GridSteps.of(off, 0.05) is None


# The quasi-steady variant is long: the scan's arithmetic does not depend on the load model, and the
# unsteady variant (lag states, added mass) covers it.
@pytest.mark.parametrize("unsteady", [pytest.param(False, marks=pytest.mark.long), True],
                         ids=["quasi-steady", "unsteady"])
def test_scan_equals_diffrax_fixed_step_loop(coarse_trim, unsteady):
    """A gust case integrated by `ScanSteps` and by diffrax's loop with the
    same solver and step: the same arithmetic in another loop, so the
    states agree to round-off. Both scans: the differentiable one (its own
    scan of Tsit5's stages, the gust's sums tabulated at the stage times,
    the accelerations at the outputs its stages' rates) and the
    forward-only one (diffrax's step in a plain loop); and `GridSteps`."""
    condition = coarse_trim.condition
    rfa = aero.fit_model_rfa(condition.model, condition.aero, nodal=True) if unsteady else None
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.4, rfa=rfa)
    system = coarse_trim.condition.eom
    ts = jnp.linspace(0.0, 0.4, 21)
    loop = _Loop(diffrax.Tsit5(), diffrax.ConstantStepSize(), 5e-3, 200, diffrax.RecursiveCheckpointAdjoint())
    a = solve_case(system, case, get_coupling("full"), ts, path=loop)
    # Rates at the outputs from the stages in one scan, from the vector field (as diffrax's loop) in the other.
    for differentiable, rates in ((True, True), (False, False)):
        steps = ScanSteps(100, differentiable, rates=rates)
        b = solve_case(system, case, get_coupling("full"), ts, path=_Scan(diffrax.Tsit5(), 5e-3, steps))
        assert b.result == diffrax.RESULTS.successful
        assert int(b.n_steps) == int(a.n_steps) == 80
        for x, y in zip(jax.tree_util.tree_leaves(a.states), jax.tree_util.tree_leaves(b.states)):
            if not x.size:
                continue
            np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-12 * float(jnp.max(jnp.abs(x))))
        for x, y in zip(a.accelerations, b.accelerations):
            np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-10 * float(jnp.max(jnp.abs(x))))
    # The outputs every 4 steps, states and rates at them from the grid's own steps (what `sweep` flies).
    grid = flexjax.FixedStep(5e-3).path([0.4], [np.asarray(ts)], "batch")
    assert grid == _Grid(diffrax.Tsit5(), 5e-3, GridSteps.of(ts, 5e-3))
    c = solve_case(system, case, get_coupling("full"), ts, path=grid)
    assert c.result == diffrax.RESULTS.successful and int(c.n_steps) == 80
    for x, y in zip(jax.tree_util.tree_leaves(a.states), jax.tree_util.tree_leaves(c.states)):
        if x.size:
            np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-12 * float(jnp.max(jnp.abs(x))))
    for x, y in zip(a.accelerations, c.accelerations):
        np.testing.assert_allclose(y, x, rtol=1e-10, atol=1e-10 * float(jnp.max(jnp.abs(x))))
