"""Attitude kinematics: quaternions and Euler angles ([R] eq. 5-6).

The attitude quaternion `q = (q0, q1, q2, q3)`, scalar first, rotates body axes
into earth axes (x north, y east, z down): `R(q) = T_be'` of [R] eq. (6). A
quaternion has no gimbal lock; Euler angles (phi, theta, psi) are reported.
"""

import jax.numpy as jnp
from jaxtyping import Array, Float


def quaternion_from_euler(euler: Float[Array, "3"]) -> Float[Array, "4"]:
    """Quaternion of the 3-2-1 rotation psi, theta, phi [rad]."""
    half = 0.5 * jnp.asarray(euler)
    cphi, ctheta, cpsi = jnp.cos(half)
    sphi, stheta, spsi = jnp.sin(half)
    return jnp.stack([
        cphi * ctheta * cpsi + sphi * stheta * spsi,
        sphi * ctheta * cpsi - cphi * stheta * spsi,
        cphi * stheta * cpsi + sphi * ctheta * spsi,
        cphi * ctheta * spsi - sphi * stheta * cpsi,
    ])


def euler_from_quaternion(q: Float[Array, "... 4"]) -> Float[Array, "... 3"]:
    """Euler angles (phi, theta, psi) [rad] of a (normalised) quaternion."""
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    phi = jnp.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1**2 + q2**2))
    theta = jnp.arcsin(jnp.clip(2 * (q0 * q2 - q3 * q1), -1.0, 1.0))
    psi = jnp.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2**2 + q3**2))
    return jnp.stack([phi, theta, psi], axis=-1)


def body_to_earth(q: Float[Array, "... 4"]) -> Float[Array, "... 3 3"]:
    """Rotation matrix `R(q)` with `x_earth = R x_body` (= T_be' of eq. 6)."""
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack([
        jnp.stack([q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)], -1),
        jnp.stack([2 * (q1 * q2 + q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 - q0 * q1)], -1),
        jnp.stack([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0**2 - q1**2 - q2**2 + q3**2], -1),
    ], -2)


def quaternion_rate(q: Float[Array, "4"], omega: Float[Array, "3"]) -> Float[Array, "4"]:
    """`dq/dt = 1/2 q (x) (0, Omega)` plus a term `(1 - |q|^2) q` [1/s] that
    pulls round-off drift back to the unit sphere (zero on it)."""
    q0, q1, q2, q3 = q
    p, r_, s = omega
    rate = 0.5 * jnp.stack([
        -q1 * p - q2 * r_ - q3 * s,
        q0 * p + q2 * s - q3 * r_,
        q0 * r_ - q1 * s + q3 * p,
        q0 * s + q1 * r_ - q2 * p,
    ])
    return rate + (1.0 - q @ q) * q
