"""Fixed-step integration as a `jax.lax.scan` of a diffrax solver's own
steps, for the solves that are differentiated in reverse mode.

diffrax's `RecursiveCheckpointAdjoint` differentiates a `while_loop` through
equinox's checkpointed loop, whose backward pass is traced and compiled
anew around the vector field: on the sensitivity test problem 33 s of
tracing and 38 s of compilation for one reverse-mode gradient, against 13 s
for the forward solve. With a fixed step the number of steps is known
before the solve, so a `scan` of that many steps does the same arithmetic
(the solver's `step`, its dense output at the output times) and JAX
differentiates it natively in either mode. Steps past a case's end time
have zero length (cases of one batch may end at different times).
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


class ScanSteps(eqx.Module):
    """Integrate with `n_steps` constant steps of `dt` [s] in a `lax.scan`
    (pass as `solve_case(..., adjoint=ScanSteps(n))`): differentiable in
    forward and reverse mode without diffrax's checkpointed loop. `n_steps`
    must cover the longest case (`ceil(t_end / dt)`); the steps beyond a
    case's end have zero length."""

    n_steps: int = eqx.field(static=True)


def scan_solve(vector_field, solver: diffrax.AbstractSolver, t1: Float[Array, ""], dt: Float[Array, ""], y0, args,
               ts: Float[Array, " T"], n_steps: int, stop=None):
    """`(ys at ts, result, steps taken)` of `n_steps` steps of `dt` over
    `[0, t1]`: `solver`'s steps and its dense output at `ts`.
    `stop(t, y, args) -> bool`, checked after each step, ends the solve
    there (`diffrax.RESULTS.event_occurred`; the outputs after it are NaN,
    as those of a failed diffrax solve)."""
    if isinstance(solver, diffrax.AbstractRungeKutta):
        # The stages as nested scans instead of a checkpointed loop: differentiable in both modes. (Unrolled
        # stages compile for twice as long.)
        solver = eqx.tree_at(lambda s: s.scan_kind, solver, "bounded", is_leaf=lambda x: x is None)
    term = diffrax.ODETerm(vector_field)
    state0 = solver.init(term, 0.0, dt, y0, args)

    def body(carry, k):
        y, state, stopped = carry
        t_a = jnp.minimum(k * dt, t1)
        t_b = jnp.minimum((k + 1) * dt, t1)
        y_b, _, dense, state_b, _ = solver.step(term, t_a, t_b, y, args, state, made_jump=False)
        hit = jnp.asarray(False) if stop is None else stop(t_b, y_b, args)
        keep = lambda new, old: jax.tree_util.tree_map(lambda a, b: jnp.where(stopped, b, a), new, old)
        carry = (keep(y_b, y), keep(state_b, state), stopped | (hit & (t_b > t_a)))
        return carry, (t_a, t_b, dense, stopped)

    (_, _, stopped), (t_a, t_b, dense, dead) = jax.lax.scan(
        body, (y0, state0, jnp.asarray(False)), jnp.arange(n_steps, dtype=ts.dtype))
    # The step that holds each output time (step k covers (k dt, (k+1) dt]).
    index = jnp.clip(jnp.ceil(ts / dt).astype(int) - 1, 0, n_steps - 1)

    def at(t, i):
        pick = jax.tree_util.tree_map(lambda x: x[i], dense)
        y = solver.interpolation_cls(t0=t_a[i], t1=t_b[i], **pick).evaluate(t)
        return jax.tree_util.tree_map(lambda a: jnp.where(dead[i], jnp.nan, a), y)

    ys = jax.vmap(at)(ts, index)
    result = diffrax.RESULTS.where(stopped, diffrax.RESULTS.event_occurred, diffrax.RESULTS.successful)
    return ys, result, jnp.sum(t_b > t_a)
