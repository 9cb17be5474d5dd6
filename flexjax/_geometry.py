"""Small vector-algebra helpers shared by all modules."""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    LEVI_CIVITA[_i, _j, _k], LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0


def skew(v: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Skew-symmetric cross-product matrix, `skew(a) @ b == cross(a, b)`.

    This is `sk(.)` of [R] (nomenclature).
    """
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = jnp.zeros_like(x)
    return jnp.stack(
        [
            jnp.stack([zero, -z, y], axis=-1),
            jnp.stack([z, zero, -x], axis=-1),
            jnp.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def parallel_axis(
    mass: Float[Array, "..."], offset: Float[Array, "... 3"]
) -> Float[Array, "... 3 3"]:
    """Steiner term `m (s.s I - s s')` of a point mass at `offset` [kg m^2]."""
    eye = jnp.broadcast_to(jnp.eye(3, dtype=offset.dtype), offset.shape[:-1] + (3, 3))
    ss = jnp.sum(offset * offset, axis=-1)[..., None, None]
    return mass[..., None, None] * (ss * eye - offset[..., :, None] * offset[..., None, :])
