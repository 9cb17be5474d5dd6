"""Small vector-algebra helpers shared by all modules."""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    LEVI_CIVITA[_i, _j, _k], LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0


def skew(v: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Skew-symmetric cross-product matrix, `skew(a) @ b == cross(a, b)`.

    This is `sk(.)` of [R] (nomenclature): `sk(a)_ik = e_ijk a_j`.
    """
    return jnp.sum(_levi_civita(v.ndim) * v[..., None, :, None], axis=-2)


def cross(a: Float[Array, "*A 3"], b: Float[Array, "*B 3"]) -> Float[Array, "*C 3"]:
    """`a x b` over the last axis, the others broadcast: `e_ijk a_j b_k`.

    Written as products and a sum with the Levi-Civita symbol rather than
    `jnp.cross`'s component slices or an `einsum`: every evaluation takes a
    dozen cross products, and in reverse mode each slice, or each small
    contraction, becomes a kernel of its own (XLA compiled 200-300 of them
    for the default transport's load gradient). Products and sums fuse with
    their neighbours."""
    a, b = jnp.broadcast_arrays(a, b)
    return jnp.sum(_levi_civita(a.ndim) * a[..., None, :, None] * b[..., None, None, :], axis=(-2, -1))


def _levi_civita(ndim: int):
    """`e_ijk` shaped to broadcast against `(..., 1, 3, 1)` operands of rank `ndim + 2`."""
    return LEVI_CIVITA.reshape((1,) * (ndim - 1) + (3, 3, 3))


def parallel_axis(
    mass: Float[Array, "..."], offset: Float[Array, "... 3"]
) -> Float[Array, "... 3 3"]:
    """Steiner term `m (s.s I - s s')` of a point mass at `offset` [kg m^2]."""
    eye = jnp.broadcast_to(jnp.eye(3, dtype=offset.dtype), offset.shape[:-1] + (3, 3))
    ss = jnp.sum(offset * offset, axis=-1)[..., None, None]
    return mass[..., None, None] * (ss * eye - offset[..., :, None] * offset[..., None, :])
