"""The simulation state, a pytree."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float, PyTree


class State(eqx.Module):
    """State of the free-flying elastic aircraft.

    **Fields:**

    - `position`: body-frame origin in earth axes (x north, y east, z down) [m].
    - `quaternion`: attitude, body to earth, scalar first (see `_kinematics`).
    - `V`: inertial velocity of the origin in body axes, `V_b` [m/s].
    - `Omega`: angular velocity in body axes, `Omega_b` [rad/s].
    - `eta`, `eta_dot`: elastic modal coordinates and rates.
    - `aero`: aerodynamic lag states (a pytree; empty until a load model adds them).
    - `control`: states of the flight control system and its actuators (a
      pytree; empty without a controller, `flexjax.control`).
    """

    position: Float[Array, "3"]
    quaternion: Float[Array, "4"]
    V: Float[Array, "3"]
    Omega: Float[Array, "3"]
    eta: Float[Array, " n"]
    eta_dot: Float[Array, " n"]
    aero: PyTree = eqx.field(default_factory=lambda: jnp.zeros(0))
    control: PyTree = eqx.field(default_factory=lambda: jnp.zeros(0))
