"""Fixed-step integration as a `jax.lax.scan` of a diffrax solver's own
steps: the paths `flexjax.FixedStep` takes for one case, for a sweep and
for a gradient (`flexjax/_dynamics/_integrator.py` chooses among them).

diffrax's `RecursiveCheckpointAdjoint` differentiates a `while_loop` through
equinox's checkpointed loop, whose backward pass is traced and compiled
anew around the vector field. With a fixed step the number of steps is
known before the solve, so a `scan` of that many steps does the same
arithmetic (the solver's `step`, its dense output at the output times) and
JAX differentiates it natively in either mode, faster to run and to
compile. Steps past a case's end time (cases of one batch may end at
different times) are skipped.

A differentiable scan evaluates the load models' time functions (a 1-cos
gust's closed-form sums, `flexjax._forcing.AbstractTimeFunction`) at every
stage time before the loop and hands each step its own values
(`StageValues`). Their tables depend on the mode shapes; read inside the
loop, reverse mode would add a table-sized cotangent (3 x panels x rows) at
every evaluation. Tabulated, the cotangents come out stacked and reach the
table in one scatter. The cost is memory: the values, steps x stages x
rows per case, and their cotangents.

For Tsit5 and Dopri5 (first same as last) a differentiable scan steps
with the solver's own tableau and dense output, not through diffrax's
stage loop, a bounded while loop of conditionals whose reverse pass costs
about twice as much. Its stages are one flat scan over every step's stages
(`_fsal_scan`), each iteration one stage, rather than a scan of steps
around a scan of stages: reverse mode then recomputes one stage at a time
instead of stacking each of the vector field's intermediates per stage. A
forward-only scan keeps diffrax's step.

Where the output times are themselves step ends, every `p`-th (a sweep of
cases of one duration), `GridSteps` integrates a scan over the outputs of
`p` steps each and keeps only the states and their last-stage rates there:
no dense output to store or interpolate, and about half the compile time
of diffrax's loop. The measured effect of each choice is in
`CHANGELOG.md` and `docs/performance.md`.
"""

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Float

from .._forcing import AbstractTimeFunction, StageValues

MOST_STEPS = 2048
"""The longest scan `ScanSteps.covering` gives (10 s at a 5 ms step): its
stored dense output is then at most about 20 MB for the unsteady default
transport's 160 states."""


class ScanSteps(eqx.Module):
    """Integrate with `n_steps` constant steps of `dt` [s] in a `lax.scan`
    (the path `_Scan` of `flexjax/_dynamics/_integrator.py`): differentiable in
    forward and reverse mode without diffrax's checkpointed loop. `n_steps`
    must cover the longest case (`ceil(t_end / dt)`); the steps beyond a
    case's end are skipped. `differentiable=False`: the Runge-Kutta stages
    in a plain while loop, faster, forward mode only. `rates=True`: see
    `ScanSteps.rates` (`on_steps` checks the output times)."""

    n_steps: int = eqx.field(static=True)
    differentiable: bool = eqx.field(default=True, static=True)
    rates: bool = eqx.field(default=False, static=True)
    """The output times are step ends (or 0): `scan_solve` also returns the
    state's rate there, the first or last stage's rate of an FSAL solver
    (Tsit5, Dopri5), so that the caller need not evaluate the vector field
    again at each output."""

    @classmethod
    def covering(cls, t_end: float, dt: float, *, most: int = MOST_STEPS, rates: bool = False) -> "ScanSteps | None":
        """Enough steps of `dt` for `[0, t_end]`, rounded up to a power of two
        (at least 64) so that cases of similar durations share one
        compilation; `None` beyond `most` steps (the scan keeps every step's
        dense output: use diffrax's loop there). Not differentiable in
        reverse mode (`run_case` and `simulate` check their results in
        Python anyway); `rates` as `ScanSteps.rates`."""
        need = max(1, math.ceil(float(t_end) / float(dt) - 1e-9))
        n = max(64, 1 << (need - 1).bit_length())
        return cls(n, differentiable=False, rates=rates) if n <= most else None


def on_steps(ts, dt: float) -> bool:
    """Whether every output time of `ts` [s] (a concrete array) is a whole
    number of steps of `dt` [s], to `STEP_END_TOL` (`ScanSteps.rates`)."""
    steps = np.asarray(ts, dtype=float) / float(dt)
    return bool(np.all(np.abs(steps - np.round(steps)) <= STEP_END_TOL * (1.0 + steps)))


STEP_END_TOL = 1e-9
"""Relative tolerance, in steps, of an output time taken as a step's end."""


class GridSteps(eqx.Module):
    """Integrate with constant steps whose ends include every output time:
    `ts[i] = i * per_output * dt` (the path `_Grid` of
    `flexjax/_dynamics/_integrator.py`). The solve then keeps the state
    and its rate at the outputs only: no dense output and no interpolation, and the rate is
    the last stage's (first same as last), not one more evaluation of the
    vector field per output. For forward runs (`flexjax.sweep`): reverse
    mode through it would store every stage's intermediates (use
    `ScanSteps`). Cases batched together share `per_output` and the number
    of outputs, i.e. their duration; a case of another duration compiles
    anew, which `ScanSteps.covering` avoids for single runs (`run_case`)."""

    per_output: int = eqx.field(static=True)

    @classmethod
    def of(cls, ts, dt: float) -> "GridSteps | None":
        """The grid of the output times `ts` [s] (a concrete array from 0,
        equally spaced by a whole number of steps `dt` [s], to
        `STEP_END_TOL`), or `None` where they are not on one."""
        ts = np.asarray(ts, dtype=float)
        if ts.ndim != 1 or ts.size < 2 or abs(ts[0]) > STEP_END_TOL * dt:
            return None
        per = round(float(ts[1] - ts[0]) / float(dt))
        if per < 1:
            return None
        steps = ts / (per * float(dt))  # every output a whole number of grid intervals: so on the steps too
        if np.any(np.abs(steps - np.arange(ts.size)) > STEP_END_TOL * (1.0 + steps)):
            return None
        return cls(per)


def grid_solve(vector_field, solver: diffrax.AbstractSolver, dt: Float[Array, ""], y0, args, ts: Float[Array, " T"],
               steps: GridSteps, stop=None):
    """`(ys at ts, rates at ts, result, steps taken)` of `(T - 1) *
    steps.per_output` steps of `dt` of a first-same-as-last `solver`
    (`first_same_as_last`): a scan over the outputs of a scan over their
    steps of a loop over the stages. `stop(t, y, args) -> bool`, checked
    after each step, freezes the state there (`diffrax.RESULTS.
    event_occurred`; the outputs after it are NaN)."""
    if not first_same_as_last(solver):
        raise ValueError(f"GridSteps steps a first-same-as-last solver (Tsit5, Dopri5), not {type(solver).__name__}")
    c, a = (jnp.asarray(x) for x in _stage_matrix(solver.tableau))
    s = c.shape[0]
    y_flat, unravel = ravel_pytree(y0)
    n = y_flat.shape[0]
    rate = lambda t, y: ravel_pytree(vector_field(t, unravel(y), args))[0]

    def step(carry, k):
        y, f0, stopped, taken = carry
        t_a, t_b = k * dt, (k + 1) * dt
        h = jnp.where(stopped, 0.0, dt)  # a stopped solve stays where it stopped

        def stage(i, F):
            return F.at[i].set(rate(_stage_time(c[i], t_a, t_b), y + h * (a[i] @ F)))

        F = jax.lax.fori_loop(1, s, stage, jnp.zeros((s, n), y.dtype).at[0].set(f0))
        y_b = y + h * (a[s - 1] @ F)  # the last stage's point is the solution, its rate the next step's first
        hit = jnp.asarray(False) if stop is None else stop(t_b, unravel(y_b), args)
        return (y_b, F[s - 1], stopped | hit, taken + jnp.where(stopped, 0, 1)), stopped

    def interval(carry, j):
        k = j * steps.per_output + jnp.arange(steps.per_output, dtype=dt.dtype)  # the steps' indices, exact
        carry, stopped_before = jax.lax.scan(step, carry, k)
        return carry, (carry[0], carry[1], stopped_before[-1])

    first = (y_flat, rate(jnp.zeros((), y_flat.dtype), y_flat), jnp.asarray(False), jnp.asarray(0))
    (_, _, stopped, taken), (y, f, dead) = jax.lax.scan(interval, first, jnp.arange(ts.shape[0] - 1, dtype=dt.dtype))
    nan = lambda x: jnp.where(dead[:, None], jnp.nan, x)
    ys, rates = jnp.concatenate([y_flat[None], nan(y)]), jnp.concatenate([first[1][None], nan(f)])
    result = diffrax.RESULTS.where(stopped, diffrax.RESULTS.event_occurred, diffrax.RESULTS.successful)
    return jax.vmap(unravel)(ys), jax.vmap(unravel)(rates), result, taken


def scan_solve(vector_field, solver: diffrax.AbstractSolver, t1: Float[Array, ""], dt: Float[Array, ""], y0, args,
               ts: Float[Array, " T"], steps: ScanSteps, stop=None):
    """`(ys at ts, rates at ts or None, result, steps taken)` of
    `steps.n_steps` steps of `dt` over `[0, t1]`: `solver`'s steps and its
    dense output at `ts`. With `steps.rates`, the state's rate `dy/dt` at
    `ts` from the steps' stages (NaN at an output that is no step's start
    or end). `stop(t, y, args) -> bool`, checked after each step, ends the
    solve there (`diffrax.RESULTS.event_occurred`; the outputs after it are
    NaN, as those of a failed diffrax solve)."""
    if steps.rates and not first_same_as_last(solver):
        raise ValueError(f"ScanSteps(rates=True) takes the rates from the stages of a first-same-as-last solver "
                         f"(Tsit5, Dopri5), not {type(solver).__name__}")
    k = jnp.arange(steps.n_steps, dtype=ts.dtype)
    t_a, t_b = jnp.minimum(k * dt, t1), jnp.minimum((k + 1) * dt, t1)
    if steps.differentiable and first_same_as_last(solver):
        # Reverse mode runs twice as fast through a plain scan of the stages as through diffrax's stage
        # loop (a bounded while loop of conditionals): the same tableau, stages and dense output.
        dense, dead, stopped = _fsal_scan(vector_field, solver, y0, args, t_a, t_b, stop)
    else:
        dense, dead, stopped = _step_scan(vector_field, solver, dt, y0, args, t_a, t_b, stop, steps.differentiable)
    # The step that holds each output time (step k covers (k dt, (k+1) dt]).
    index = jnp.clip(jnp.ceil(ts / dt).astype(int) - 1, 0, steps.n_steps - 1)

    def at(t, i):
        pick = jax.tree_util.tree_map(lambda x: x[i], dense)
        y = solver.interpolation_cls(t0=t_a[i], t1=t_b[i], **pick).evaluate(t)
        out = (y, _end_rate(t, t_a[i], t_b[i], pick["k"], dt)) if steps.rates else (y, None)
        return jax.tree_util.tree_map(lambda a: jnp.where(dead[i], jnp.nan, a), out)

    ys, rates = jax.vmap(at)(ts, index)
    result = diffrax.RESULTS.where(stopped, diffrax.RESULTS.event_occurred, diffrax.RESULTS.successful)
    return ys, rates, result, jnp.sum((t_b > t_a) & ~dead)


def _step_scan(vector_field, solver, dt, y0, args, t_a, t_b, stop, differentiable):
    """`(dense (K, ...), dead (K,), stopped)`: a scan of `solver`'s own
    steps, each rematerialised in reverse mode; differentiable, with the
    time functions tabulated at each step's stage times."""
    per_step, fixed = None, args
    if differentiable and _explicit_tableau(solver):
        c = jnp.asarray(_stage_fractions(solver.tableau))[None, :]
        per_step, fixed = _stage_tables(args, _stage_time(c, t_a[:, None], t_b[:, None]))
    if isinstance(solver, diffrax.AbstractRungeKutta):
        # The stages as nested scans instead of a checkpointed loop: differentiable in both modes; a
        # plain while loop where only forward mode is needed.
        kind = "bounded" if differentiable else "lax"
        solver = eqx.tree_at(lambda s: s.scan_kind, solver, kind, is_leaf=lambda x: x is None)
    term = diffrax.ODETerm(vector_field)
    state0 = solver.init(term, 0.0, dt, y0, args)

    def step(t_a, t_b, y, state, args):
        y_b, _, dense, state_b, _ = solver.step(term, t_a, t_b, y, args, state, made_jump=False)
        return y_b, dense, state_b

    dense_shape = jax.eval_shape(step, 0.0, dt, y0, state0, args)[1]

    def skip(t_a, t_b, y, state, args):  # past the end (or the stop): no work, outside vmap
        return y, jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), dense_shape), state

    def body(carry, xs):
        y, state, stopped = carry
        t_a, t_b, tables = xs
        args = fixed if tables is None else eqx.combine(tables, fixed)
        live = (t_b > t_a) & ~stopped
        y_b, dense, state_b = jax.lax.cond(live, step, skip, t_a, t_b, y, state, args)
        hit = jnp.asarray(False) if stop is None else stop(t_b, y_b, args)
        return (y_b, state_b, stopped | (hit & live)), (dense, stopped)

    # Rematerialised: reverse mode keeps each step's start and recomputes the step (its residuals, the
    # panel-sized intermediates of every stage, would take gigabytes for a sweep).
    (_, _, stopped), (dense, dead) = jax.lax.scan(
        jax.checkpoint(body), (y0, state0, jnp.asarray(False)), (t_a, t_b, per_step))
    return dense, dead, stopped


def _fsal_scan(vector_field, solver, y0, args, t_a, t_b, stop):
    """`(dense (K, ...), dead (K,), stopped)` of K steps of an explicit
    first-same-as-last Runge-Kutta method (`first_same_as_last`) as one
    scan over every step's stages, each iteration one stage: `y_i = y +
    h sum_j a_ij f_j`, `f_i = f(t_a + c_i h, y_i)`; the last stage is the
    solution, its rate the next step's first; `dense` the solver's
    dense-output arguments (`k = h f` per stage).

    One flat scan, each iteration rematerialised in reverse mode, rather
    than a scan of steps around a scan of stages: reverse mode then
    recomputes one stage at a time, and does not stack each of the vector
    field's intermediates per stage (in XLA's CPU backend, a kernel for
    each, about 140). The first iteration is the first step's first stage,
    `f(0, y0)`: the same body, not one more copy of the vector field. The
    time functions are tabulated at each iteration's stage time."""
    c, a = _stage_matrix(solver.tableau)
    s = c.shape[0]
    K = t_a.shape[0]
    # On the state as one flat vector: one stage buffer `F (s, n)`, not one per field of the state.
    y_flat, unravel = ravel_pytree(y0)
    n = y_flat.shape[0]
    # Per iteration: its step's times, the stage's row of the tableau and the time functions' values at
    # the stage's time. Stage 0 is the last of the step before, except in the first iteration.
    stage = np.concatenate([[0], np.tile(np.arange(1, s), K)])
    t_a_i = jnp.concatenate([t_a[:1], jnp.repeat(t_a, s - 1)])
    t_b_i = jnp.concatenate([t_b[:1], jnp.repeat(t_b, s - 1)])
    per_stage, fixed = _stage_tables(args, _stage_time(jnp.asarray(c[stage]), t_a_i, t_b_i)[:, None])
    xs = (t_a_i, t_b_i, jnp.asarray(stage), jnp.asarray(a[stage]), jnp.asarray(c[stage]), per_stage)

    def body(carry, x):
        y, F, stopped = carry
        t_a, t_b, i, a_i, c_i, tables = x
        args = fixed if tables is None else eqx.combine(tables, fixed)
        h, live, last = t_b - t_a, (t_b > t_a) & ~stopped, i == s - 1
        y_i = y + h * (a_i @ F)
        # Past the end (or the stop): no work, outside vmap.
        f_i = jax.lax.cond(live, lambda: ravel_pytree(vector_field(_stage_time(c_i, t_a, t_b), unravel(y_i),
                                                                     args))[0], lambda: jnp.zeros(n, y.dtype))
        hit = jnp.asarray(False) if stop is None else stop(t_b, unravel(y_i), args)
        done = last & live  # the step's solution is the last stage's point
        F = jnp.where(done, jnp.zeros_like(F).at[0].set(f_i), F.at[i].set(f_i))
        return (jnp.where(done, y_i, y), F, stopped | (hit & done)), (f_i, y_i, stopped)

    F0 = jnp.zeros((s, n), y_flat.dtype)
    (_, _, stopped), (f, y, dead) = jax.lax.scan(jax.checkpoint(body), (y_flat, F0, jnp.asarray(False)), xs)
    f0, f, y_end, dead = f[0], f[1:].reshape(K, s - 1, n), y[1:].reshape(K, s - 1, n)[:, -1], dead[1:]
    first = jnp.concatenate([f0[None], f[:-1, -1]])  # each step's first stage: the last of the step before
    k = (t_b - t_a)[:, None, None] * jnp.concatenate([first[:, None], f], axis=1)
    y_start = jnp.concatenate([y_flat[None], y_end[:-1]])
    dense = dict(y0=jax.vmap(unravel)(y_start), y1=jax.vmap(unravel)(y_end), k=jax.vmap(jax.vmap(unravel))(k))
    return dense, dead.reshape(K, s - 1)[:, 0], stopped


def _end_rate(t, t_a, t_b, k, dt):
    """`dy/dt` at `t`, the start or the end of the step `[t_a, t_b]` whose
    stage increments `k = h f_i` are given: the first stage's rate at the
    start, the last's (first same as last: `f(t_b, y_b)`) at the end, NaN
    elsewhere."""
    h = jnp.where(t_b > t_a, t_b - t_a, 1.0)
    near = lambda s: jnp.abs(t - s) <= STEP_END_TOL * (dt + jnp.abs(t))
    first, last = near(t_a), near(t_b)
    return jax.tree_util.tree_map(
        lambda x: jnp.where(last, x[-1], jnp.where(first, x[0], jnp.nan)) / h, k)


def first_same_as_last(solver) -> bool:
    """An explicit Runge-Kutta method whose last stage is its solution and
    the next step's first (Tsit5, Dopri5), with a dense output of `(y0,
    y1, k)`, its stages' increments."""
    return (_explicit_tableau(solver) and solver.tableau.fsal and solver.tableau.ssal
            and isinstance(solver, diffrax.Tsit5 | diffrax.Dopri5))


def _explicit_tableau(solver) -> bool:
    """An explicit Runge-Kutta solver with one Butcher tableau (its stage
    times known before the solve)."""
    return isinstance(solver, diffrax.AbstractERK) and isinstance(getattr(solver, "tableau", None),
                                                                   diffrax.ButcherTableau)


def _stage_fractions(tableau: diffrax.ButcherTableau) -> np.ndarray:
    """`c (s,)`: each stage's time as a fraction of the step, the first's 0."""
    return np.concatenate([[0.0], tableau.c])


def _stage_matrix(tableau: diffrax.ButcherTableau) -> tuple[np.ndarray, np.ndarray]:
    """`(c (s,), a (s, s))`: the stage fractions and the full lower
    triangle of the Butcher matrix, row `i` giving stage `i`'s point `y +
    h a[i] @ F` from the stage rates `F (s, n)` (row 0 zero)."""
    c = _stage_fractions(tableau)
    a = np.zeros((c.shape[0], c.shape[0]))
    for i, row in enumerate(tableau.a_lower):
        a[i + 1, : len(row)] = row
    return c, a


def _stage_time(c, t_a, t_b):
    """A stage's time as diffrax's Runge-Kutta step computes it: `t_a + c
    (t_b - t_a)`, exactly `t_b` where c = 1 (the tabulated time functions
    are matched on it)."""
    return jnp.where(c == 1, t_b, t_a + c * (t_b - t_a))


def _stage_tables(args, times: Float[Array, "M s"]):
    """`(per_row, fixed)`: `args` split into the values of its time
    functions (`AbstractTimeFunction`) at `times`, the stage times of a
    step (or of one stage) per row, as `StageValues` with a leading `(M,)`
    axis, and the rest (`None, args` without time functions)."""
    is_function = lambda x: isinstance(x, AbstractTimeFunction)
    if not any(is_function(x) for x in jax.tree_util.tree_leaves(args, is_leaf=is_function)):
        return None, args
    tabulated = jax.tree_util.tree_map(lambda x: StageValues.of(x, times) if is_function(x) else x, args,
                                       is_leaf=is_function)
    is_stage = lambda x: isinstance(x, StageValues)
    spec = jax.tree_util.tree_map(is_stage, tabulated, is_leaf=is_stage)
    return eqx.partition(tabulated, spec)
