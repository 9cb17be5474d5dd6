"""The small dense solves of the vector field (`flexjax._linalg`) against
LAPACK (numpy), under vmap, in complex and in their derivatives."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flexjax._linalg import UNROLL, inv, solve

EPS = np.finfo(np.float64).eps


def _system(n, seed=0):
    r = np.random.default_rng(seed)
    a = r.normal(size=(n, n)) + n * np.eye(n) * 0.1
    if n > 1:
        a[0, 0] = 0.0  # no elimination without a row swap
    return jnp.asarray(a), jnp.asarray(r.normal(size=n)), jnp.asarray(r.normal(size=(n, 3)))


@pytest.mark.parametrize("n", [1, 2, 6, UNROLL + 1, 40])
def test_solve_and_inverse_equal_lapack_to_the_condition_number(n):
    a, b, B = _system(n)
    bound = 50 * n * EPS * np.linalg.cond(a)  # backward stability: error ~ n eps cond(a)
    x = np.linalg.solve(a, b)
    assert np.linalg.norm(solve(a, b) - x) <= bound * np.linalg.norm(x)
    X = np.linalg.solve(a, B)
    assert np.linalg.norm(solve(a, B) - X) <= bound * np.linalg.norm(X)
    assert np.linalg.norm(inv(a) @ a - np.eye(n)) <= bound * np.sqrt(n)


def test_batched_complex_solves_equal_lapack():
    r = np.random.default_rng(1)
    a = jnp.asarray(r.normal(size=(5, 6, 6)) + 1j * r.normal(size=(5, 6, 6)))
    b = jnp.asarray(r.normal(size=(5, 6)))
    x = np.linalg.solve(a, b[..., None])[..., 0]
    got = jax.jit(jax.vmap(solve))(a, b)
    bound = 50 * 6 * EPS * max(np.linalg.cond(m) for m in a)
    assert np.linalg.norm(got - x) <= bound * np.linalg.norm(x)


def test_derivative_equals_lapacks():
    a, b, _ = _system(6, seed=2)
    loss = lambda f: lambda a, b: jnp.sum(jnp.sin(f(a, b)))
    ours = jax.grad(loss(solve), argnums=(0, 1))(a, b)
    lapack = jax.grad(loss(jnp.linalg.solve), argnums=(0, 1))(a, b)
    for g, h in zip(ours, lapack):
        np.testing.assert_allclose(g, h, rtol=1e-10, atol=1e-12 * np.abs(h).max())


def test_singular_system_gives_non_finite_values():
    assert not np.isfinite(solve(jnp.zeros((3, 3)), jnp.ones(3))).any()
