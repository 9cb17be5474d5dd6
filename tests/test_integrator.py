"""The one integrator argument: its checks, the path it picks per job, and
that every entry point honours it (a sweep's identity, a gradient's fixed
step)."""

import math

import diffrax
import numpy as np
import pytest

import flexjax
from flexjax._dynamics._integrator import _Grid, _Loop, _Scan


@pytest.mark.parametrize("make, message", [
    (lambda: flexjax.Adaptive(rtol=0.0), r"rtol = 0.0: a tolerance must be > 0"),
    (lambda: flexjax.Adaptive(atol=float("nan")), r"atol = nan"),
    (lambda: flexjax.Adaptive(max_steps=0), r"max_steps = 0: must be >= 1"),
    (lambda: flexjax.FixedStep(-1e-3), r"dt = -0.001 s: a fixed step must be > 0"),
    (lambda: flexjax.FixedStep(5e-3, solver="tsit5"), r"solver"),
], ids=["zero rtol", "NaN atol", "no steps", "negative step", "solver by name"])
def test_bad_settings_are_refused_when_the_integrator_is_made(make, message):
    # A wrong type is refused by the check in `__check_init__` (InputError), or before it by jaxtyping's
    # runtime type check where that is on (the tests turn it on: TypeError); both name the field.
    with pytest.raises((flexjax.InputError, TypeError), match=message):
        make()


def test_the_path_is_chosen_per_job_in_one_place():
    """Adaptive: diffrax's loop (reverse mode refused: its steps jump with
    the parameters); a fixed step: a scan for one case, the output grid for
    a batch of one duration, diffrax's loop for a batch of several or where
    the scan would be too long, a differentiable scan for a gradient."""
    ts = np.linspace(0.0, 1.0, 21)  # every 10 steps of 5 ms
    assert isinstance(flexjax.Adaptive().path([1.0], [ts], "case"), _Loop)
    with pytest.raises(flexjax.InputError, match="FixedStep"):
        flexjax.Adaptive().path([1.0], [ts], "reverse")
    step = flexjax.FixedStep(5e-3)
    one = step.path([1.0], [ts], "case")
    assert isinstance(one, _Scan) and one.steps.n_steps >= 200 and one.steps.rates
    assert not one.steps.differentiable
    grid = step.path([1.0, 1.0], [ts], "batch")
    assert isinstance(grid, _Grid) and grid.steps.per_output == 10
    mixed = step.path([1.0, 2.0], [ts, np.linspace(0.0, 2.0, 21)], "batch")
    assert isinstance(mixed, _Loop) and isinstance(mixed.controller, diffrax.ConstantStepSize)
    assert isinstance(step.path([60.0], [np.linspace(0.0, 60.0, 21)], "case"), _Loop)  # 12 000 steps: no scan
    reverse = step.path([1.0, 0.5], [ts, np.linspace(0.0, 0.5, 7)], "reverse")
    assert isinstance(reverse,
                      _Scan) and reverse.steps.differentiable and reverse.steps.n_steps == math.ceil(1.0 / 5e-3) + 2
    assert not reverse.steps.rates  # 0.5 / 6 s is no whole number of steps
    forward = step.path([1.0], [ts], "forward")
    assert isinstance(forward, _Loop) and isinstance(forward.adjoint, diffrax.ForwardMode)
    # Heun is no first-same-as-last method: no rates from its stages, no output grid.
    heun = flexjax.FixedStep(5e-3, solver=diffrax.Heun())
    assert not heun.path([1.0], [ts], "case").steps.rates
    assert isinstance(heun.path([1.0], [ts], "batch"), _Loop)


def test_entry_points_take_only_an_integrator(coarse_trim, tmp_path):
    """A loose setting is no longer an argument; a wrong object is refused
    by name; a gradient refuses adaptive steps; a sweep's identity holds
    the integrator, so a sweep resumed with another one is refused."""
    gust = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.1)
    with pytest.raises(TypeError):
        flexjax.run_case(gust, dt=5e-3)
    with pytest.raises((flexjax.InputError, TypeError), match=r"integrator"):  # as the solver above
        flexjax.simulate(gust, integrator=5e-3)
    with pytest.raises(flexjax.InputError, match="differentiated at a fixed step"):
        flexjax.LoadsProblem([coarse_trim.condition], lambda tr: [gust], integrator=flexjax.Adaptive())
    path = tmp_path / "s.h5"
    flexjax.sweep([gust], path, n_out=5, integrator=flexjax.FixedStep(5e-3), progress=False)
    with pytest.raises(flexjax.SweepMismatchError, match="solver"):
        flexjax.sweep([gust], path, n_out=5, integrator=flexjax.FixedStep(2.5e-3), progress=False)
