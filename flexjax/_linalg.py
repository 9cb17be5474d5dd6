"""Dense solves of the small systems inside the vector field, in jax.numpy.

The vector field solves a 6x6 system at every evaluation (the Schur
complement of the generalised mass, [R] eq. 20) and inverts the elastic
block with the added mass once per case. Under `vmap` a `jnp.linalg.solve`
becomes one batched LAPACK call, and jaxlib 0.10's batched LAPACK kernels
split their batch over XLA's CPU thread pool and wait for the parts on a
thread of that same pool. When every thread of the pool is such a waiter
(a sweep sharded over one device per core, each device in a batched
solve), nothing runs the parts and the sweep hangs with the CPU idle.
Gaussian elimination written in jax.numpy has no such call: under `vmap`
it is elementwise work on the batch, as fast for these sizes, and it
differentiates as any other jax.numpy code.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Inexact

UNROLL = 8
"""Systems up to this size are eliminated with the loop unrolled (static
row indices); larger ones in a `fori_loop`."""


def solve(a: Inexact[Array, "n n"], b: Inexact[Array, "n ..."]) -> Inexact[Array, "n ..."]:
    """`x` with `a @ x = b`, by Gaussian elimination with partial pivoting
    (backward stable as LAPACK's `getrf`/`getrs`). `b` is a vector or a
    matrix of right-hand sides. A singular `a` gives non-finite `x`, as
    `jnp.linalg.solve` does (the divergence guard stops a case on it)."""
    n = a.shape[-1]
    if a.shape != (n, n) or b.shape[0] != n:
        raise ValueError(f"solve: a {a.shape} must be square and match b {b.shape} in its first axis")
    dtype = next((x.dtype for x in (a, b) if jnp.iscomplexobj(x)), a.dtype)  # (strict promotion refuses mixing)
    vector = b.ndim == 1
    m = jnp.concatenate([a.astype(dtype), (b[:, None] if vector else b).astype(dtype)], axis=1)
    rows = jnp.arange(n)

    def eliminate(k, m):
        # the largest remaining entry of column k becomes the pivot: swap its row with row k
        p = jnp.argmax(jnp.where(rows >= k, jnp.abs(m[:, k]), -1.0))
        row_k, row_p = m[k], m[p]
        m = m.at[p].set(row_k).at[k].set(row_p)
        factors = jnp.where(rows > k, m[:, k] / m[k, k], 0.0)
        return m - factors[:, None] * m[k][None, :]

    def substitute(i, x):
        # rows below k are solved already, row k and above of x are still zero
        k = n - 1 - i
        return x.at[k].set((m[k, n:] - m[k, :n] @ x) / m[k, k])

    unroll = n <= UNROLL
    m = jax.lax.fori_loop(0, n, eliminate, m, unroll=unroll)
    x = jax.lax.fori_loop(0, n, substitute, jnp.zeros_like(m[:, n:]), unroll=unroll)
    return x[:, 0] if vector else x


def inv(a: Inexact[Array, "n n"]) -> Inexact[Array, "n n"]:
    """The inverse of `a` (`solve` with the identity)."""
    return solve(a, jnp.eye(a.shape[-1], dtype=a.dtype))
