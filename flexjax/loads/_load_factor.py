"""Load factors at the c.g.: the non-gravitational force per unit weight.

From the force equation of theory §5, the external force other than gravity
(aerodynamics, thrust, given loads) is

    F = m V_dot + Omega_dot x c + S eta_ddot + Omega x p_V + Omega x S eta_dot - m g_b,

`p_V = m V + Omega x c + S eta_dot`, `c = c0 + S eta`, so that the c.g.
accelerates with `F / m + g_b`. Loads engineers read cases by

    n_x = F_x / (m g0),   n_y = F_y / (m g0),   n_z = -F_z / (m g0),

body axes, `g0` = 9.80665 m/s^2: `n_z = 1` in level flight, positive up
(the body z axis points down), `n_y` positive to starboard.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._eom import STANDARD_GRAVITY, EOMSystem
from .._geometry import cross
from .._kinematics import body_to_earth

COMPONENTS = ("nx", "ny", "nz")


def load_factor(system: EOMSystem, states, accelerations, gravity) -> Float[Array, "T 3"]:
    """`(n_x, n_y, n_z)` at every output time from a `State` history (leaves
    with a leading time axis), accelerations `(V_dot, Omega_dot, eta_ddot)`
    and the gravity [m/s^2] the case flew with."""
    t = system.tensors
    g_e = jnp.stack([jnp.zeros_like(gravity), jnp.zeros_like(gravity), gravity])

    def one(y, V_dot, Omega_dot, eta_ddot):
        c = t.c0 + t.S @ y.eta
        s_etad = t.S @ y.eta_dot
        p_V = t.mass * y.V + cross(y.Omega, c) + s_etad
        g_b = body_to_earth(y.quaternion).T @ g_e
        F = (t.mass * V_dot + cross(Omega_dot, c) + t.S @ eta_ddot + cross(y.Omega, p_V)
             + cross(y.Omega, s_etad) - t.mass * g_b)
        return jnp.array([1.0, 1.0, -1.0]) * F / (t.mass * STANDARD_GRAVITY)

    return jax.vmap(one)(states, *accelerations)
