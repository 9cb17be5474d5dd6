"""How a case is integrated in time: one argument for every entry point.

`Adaptive` and `FixedStep` say what the user wants (tolerances, or a step);
`AbstractIntegrator.path` turns that, with what is known of the cases
before tracing (their durations and output times) and of the job (one case,
a batch, a gradient), into one of three integration paths, in this one
place:

- `_Loop`: diffrax's `diffeqsolve` (adaptive steps, or constant steps where
  no scan fits); its adjoint is the job's (checkpointed reverse mode, or
  `diffrax.ForwardMode` for `jax.jvp`).
- `_Scan`: constant steps as a `lax.scan` of the solver's own steps
  (`ScanSteps`), differentiable in either mode for a gradient.
- `_Grid`: constant steps whose ends are the output times of cases of one
  duration (`GridSteps`): states and rates kept at the outputs only, the
  fastest forward path of a sweep.

Every path's `solve` returns `(ys, rates or None, result, steps taken)`
at the output times, and stops early where `stop(t, y, args)` turns true
(the divergence guard).
"""

import abc
import math
from collections.abc import Callable, Sequence
from typing import Literal

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._errors import InputError
from ._fixed_step import GridSteps, ScanSteps, first_same_as_last, grid_solve, on_steps, scan_solve

Job = Literal["case", "batch", "reverse", "forward"]
"""What the solve serves: `"case"` one case flown and checked (`simulate`,
`run_case`), `"batch"` a forward sweep of stacked cases, `"reverse"` a
reverse-mode gradient (`LoadsProblem`), `"forward"` a forward-mode one
(`jax.jvp`)."""


class AbstractIntegrator(eqx.Module):
    """How cases are integrated in time (`Adaptive` or `FixedStep`): the
    diffrax `solver` (default `Tsit5`) and the step limit `max_steps`."""

    solver: eqx.AbstractVar[diffrax.AbstractSolver]
    max_steps: eqx.AbstractVar[int]

    @abc.abstractmethod
    def path(self, t_ends: Sequence[float], outputs: Sequence[np.ndarray], job: Job) -> "AbstractPath":
        """The integration path for cases of durations `t_ends` [s] with
        output times `outputs` [s] (concrete, one array per case)."""

    @abc.abstractmethod
    def describe(self) -> str:
        """The settings in words, for a sweep's identity and messages."""


class Adaptive(AbstractIntegrator):
    """Adaptive steps (PID controller) to the relative and absolute
    tolerances `rtol`, `atol` (of the states: m, m/s, rad, modal
    coordinates)."""

    rtol: float = eqx.field(default=1e-7, static=True)
    atol: float = eqx.field(default=1e-9, static=True)
    solver: diffrax.AbstractSolver = eqx.field(default_factory=diffrax.Tsit5)
    max_steps: int = eqx.field(default=100_000, static=True)

    def __check_init__(self):
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"Adaptive: {name} = {value!r}: a tolerance must be > 0 and finite")
        _check_steps(self)

    def path(self, t_ends, outputs, job):
        if job == "reverse":
            raise InputError("a reverse-mode gradient differentiates a scan of fixed steps: give "
                             "integrator=flexjax.FixedStep(dt)")
        controller = diffrax.PIDController(rtol=self.rtol, atol=self.atol)
        return _Loop(self.solver, controller, None, self.max_steps, _adjoint(job))

    def describe(self) -> str:
        return f"{type(self.solver).__name__} rtol={self.rtol!r} atol={self.atol!r} max_steps={self.max_steps}"


class FixedStep(AbstractIntegrator):
    """Constant steps of `dt` [s] (batches, gradients, controllers with
    their own sampling). Integrated as a scan of the solver's steps where
    it fits (faster to compile and run than diffrax's loop, to round-off
    alike), else by diffrax's loop; which one is chosen per job, not by
    the caller."""

    dt: float = eqx.field(static=True)
    solver: diffrax.AbstractSolver = eqx.field(default_factory=diffrax.Tsit5)
    max_steps: int = eqx.field(default=100_000, static=True)

    def __check_init__(self):
        step = float(self.dt)
        if not (np.isfinite(step) and step > 0):
            raise InputError(f"dt = {step:g} s: a fixed step must be > 0 s and finite (flexjax.Adaptive() steps "
                             "adaptively)")
        _check_steps(self)

    def path(self, t_ends, outputs, job):
        dt, fsal = float(self.dt), first_same_as_last(self.solver)
        longest = max(float(t) for t in t_ends)
        if job == "reverse":
            # Every case's steps plus two of slack for round-off in t_end / dt; the rates at step-end outputs.
            rates = fsal and all(on_steps(ts, dt) for ts in outputs)
            return _Scan(self.solver, dt, ScanSteps(math.ceil(longest / dt) + 2, rates=rates))
        if job == "case":
            steps = ScanSteps.covering(longest, dt, rates=fsal and all(on_steps(ts, dt) for ts in outputs))
            if steps is not None:
                return _Scan(self.solver, dt, steps)
        if job == "batch" and fsal and len({float(t) for t in t_ends}) == 1:
            grid = _one_grid(outputs, dt)
            if grid is not None and (len(outputs[0]) - 1) * grid.per_output <= self.max_steps:
                return _Grid(self.solver, dt, grid)
        return _Loop(self.solver, diffrax.ConstantStepSize(), dt, self.max_steps, _adjoint(job))

    def describe(self) -> str:
        return f"{type(self.solver).__name__} dt={float(self.dt)!r} max_steps={self.max_steps}"


def _check_steps(integrator: AbstractIntegrator) -> None:
    if int(integrator.max_steps) < 1:
        raise InputError(f"{type(integrator).__name__}: max_steps = {integrator.max_steps!r}: must be >= 1")
    if not isinstance(integrator.solver, diffrax.AbstractSolver):
        raise InputError(f"{type(integrator).__name__}: solver = {integrator.solver!r}: give a diffrax solver, "
                         "e.g. diffrax.Tsit5()")


def _adjoint(job: Job) -> diffrax.AbstractAdjoint:
    return diffrax.ForwardMode() if job == "forward" else diffrax.RecursiveCheckpointAdjoint()


def _one_grid(outputs: Sequence[np.ndarray], dt: float) -> GridSteps | None:
    """The one `GridSteps` every case's output times lie on, or `None`."""
    grids = {GridSteps.of(ts, dt) for ts in outputs}
    return grids.pop() if len(grids) == 1 else None


class AbstractPath(eqx.Module):
    """One way of integrating (chosen by `AbstractIntegrator.path`)."""

    @abc.abstractmethod
    def solve(self, field: Callable, y0, args, t1, ts, *, stop: Callable | None = None):
        """`(ys at ts, rates at ts or None, result, steps taken)` of
        `dy/dt = field(t, y, args)` from `y0` at t = 0 to `t1` [s];
        `stop(t, y, args) -> bool`, checked after each step, ends it
        early (`diffrax.RESULTS.event_occurred`, NaN outputs after)."""


class _Loop(AbstractPath):
    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController
    dt0: float | None = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    adjoint: diffrax.AbstractAdjoint

    def solve(self, field, y0, args, t1, ts, *, stop=None):
        dt0 = None if self.dt0 is None else jnp.asarray(self.dt0, dtype=float)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(field), self.solver, 0.0, t1, dt0, y0, args=args, saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=self.controller, max_steps=self.max_steps, throw=False, adjoint=self.adjoint,
            event=None if stop is None else diffrax.Event(stop),
        )
        return sol.ys, None, sol.result, sol.stats["num_steps"]


class _Scan(AbstractPath):
    solver: diffrax.AbstractSolver
    dt: float = eqx.field(static=True)
    steps: ScanSteps

    def solve(self, field, y0, args, t1, ts, *, stop=None):
        return scan_solve(field, self.solver, t1, jnp.asarray(self.dt, dtype=float), y0, args, ts, self.steps,
                          stop=stop)


class _Grid(AbstractPath):
    solver: diffrax.AbstractSolver
    dt: float = eqx.field(static=True)
    steps: GridSteps

    def solve(self, field, y0, args, t1, ts, *, stop=None):
        return grid_solve(field, self.solver, jnp.asarray(self.dt, dtype=float), y0, args, ts, self.steps,
                          stop=stop)
