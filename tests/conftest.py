import gc
import os

# Two CPU devices so that sharding is exercised without a GPU.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")

import flexjax  # noqa: E402


def make_random_model(seed: int, n_grids: int = 7, n_modes: int = 4, *, stiffness=True):
    """A random lumped-mass model: random offsets, full local inertias, origin
    off the c.g.; modes from modal analysis of a random SPD-on-complement
    stiffness (free-free), or arbitrary random shapes when `stiffness=False`."""
    rng = np.random.default_rng(seed)
    position = rng.normal(scale=5.0, size=(n_grids, 3)) + np.array([1.0, -0.5, 0.3])
    mass = rng.uniform(50.0, 500.0, n_grids)
    offset = rng.normal(scale=0.5, size=(n_grids, 3))
    a = rng.normal(size=(n_grids, 3, 3))
    inertia = np.einsum("nij,nkj->nik", a, a) * 20.0 + 5.0 * np.eye(3)
    structure = flexjax.Structure(
        jnp.arange(100, 100 + n_grids), jnp.asarray(position), jnp.asarray(mass),
        jnp.asarray(offset), jnp.asarray(inertia),
    )
    if not stiffness:
        shapes = rng.normal(scale=0.01, size=(n_grids, 6, n_modes))
        modes = flexjax.Modes(
            jnp.asarray(shapes), jnp.asarray(np.sort(rng.uniform(1, 10, n_modes))),
            jnp.full(n_modes, 0.02),
        )
        return flexjax.Model(structure, modes, None, name=f"random{seed}")
    # Chain of random beams between consecutive grids: a connected free structure.
    conn = np.stack([np.arange(n_grids - 1), np.arange(1, n_grids)], axis=1)
    props = [jnp.asarray(rng.uniform(1e6, 1e7, n_grids - 1)) for _ in range(4)]
    mats = flexjax.beam_stiffness(
        jnp.asarray(position[conn[:, 0]]), jnp.asarray(position[conn[:, 1]]),
        jnp.asarray(rng.normal(size=(n_grids - 1, 3))), *props,
    )
    k = flexjax.ElementStiffness(
        jnp.asarray(conn), mats, jnp.ones(n_grids - 1), jnp.zeros(n_grids - 1, dtype=int),
        ("chain",),
    )
    modes = flexjax.free_free_modes(structure, k.matrix(n_grids), n_modes)
    return flexjax.Model(structure, modes, k, name=f"random{seed}")


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_code():
    """Free compiled code after each test module. XLA's CPU executables stay
    memory-mapped (thousands of maps for a gradient through a simulation)
    while cached; the whole suite in one process would pass the kernel's
    `vm.max_map_count` (65530) and abort inside a later compilation."""
    yield
    jax.clear_caches()
    gc.collect()


@pytest.fixture(scope="session")
def transport():
    return flexjax.models.generic_transport()


def assert_close(actual, desired, rtol):
    """`|actual - desired| <= rtol |desired|` in the 2-norm (component-wise
    relative errors of near-zero entries are round-off, not physics)."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    err = np.linalg.norm(actual - desired) / np.linalg.norm(desired)
    assert err <= rtol, f"relative error {err:.3e} > {rtol:.1e}"
