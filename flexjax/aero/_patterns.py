"""The panel patterns of the normalwash that motion and controls make."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._geometry import cross


def motion_patterns(normal, r_cross_n, n_dot_u, theta_j, control_rotation) -> Float[Array, "P M"]:
    """The panel patterns of the normalwash of motion and controls, in the
    order of `AeroSystem.motion_coordinates`: `n` (3, airspeed), `r x n`
    (3, rates), `n . u_a` (n, modal rates), `theta_a x n` (3n, elastic
    rotation at airspeed, mode-major) and `h_c x n` (3C, control rotation
    at airspeed)."""
    P = normal.shape[0]
    elastic = cross(jnp.moveaxis(theta_j, 2, 1), normal[:, None, :]).reshape(P, -1)  # (P, 3n)
    control = jnp.moveaxis(control_rotation, 0, 1).reshape(P, -1)  # (P, 3C)
    return jnp.concatenate([normal, r_cross_n, n_dot_u, elastic, control], axis=1)
