"""What a flight control system measures, at a sensor grid of the elastic
aircraft.

An inertial measurement unit on grid `k` turns with the structure there:
it reads the body rates plus the elastic rotation rate, and the specific
force of its own point,

    omega_k = Omega + Phi_rot,k eta_dot
    a_k     = V_dot + Omega x V + Omega_dot x r_k + Omega x (Omega x r_k)
              + 2 Omega x Phi_k eta_dot + Phi_k eta_ddot,      r_k = x_k + Phi_k eta

with the load factors `n = (f_x, f_y, -f_z) / g0`, `f = a_k - g_b` (the
sign convention of `flexjax.loads.load_factor`: `n_z = 1` in level flight).
Attitudes are the body axes' Euler angles plus the elastic rotation at the
grid. Rates and attitudes need the state only; the load factors need the
accelerations, which the vector field solves for before the controller's
states advance, so a law that feeds a load factor to a surface does so
through a state (a sensor filter): no algebraic loop.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._eom import STANDARD_GRAVITY, EOMSystem
from .._geometry import cross
from .._kinematics import euler_from_quaternion
from .._state import State


class Sensors(eqx.Module):
    """Measurements at grid row `row` of `system` in `state` (module docs);
    `accelerations = (V_dot, Omega_dot, eta_ddot)` and the gravity in body
    axes `gravity_b` [m/s^2] for the load factors (else `None`)."""

    system: EOMSystem
    state: State
    row: int = eqx.field(static=True)
    accelerations: tuple | None = None
    gravity_b: Float[Array, "3"] | None = None

    @property
    def _shape(self) -> Float[Array, "6 n"]:
        return self.system.shapes[self.row]

    def rates(self) -> Float[Array, "3"]:
        """Angular rates `(p, q, r)` [rad/s] at the sensor, body axes."""
        return self.state.Omega + self._shape[3:] @ self.state.eta_dot

    def attitude(self) -> Float[Array, "3"]:
        """Euler angles `(phi, theta, psi)` [rad] at the sensor."""
        return euler_from_quaternion(self.state.quaternion) + self._shape[3:] @ self.state.eta

    def load_factor(self) -> Float[Array, "3"]:
        """`(n_x, n_y, n_z)` at the sensor."""
        if self.accelerations is None:
            raise ValueError("Sensors.load_factor needs the accelerations: they are known inside the vector field "
                             "(a control law reads load factors through a state, e.g. a sensor filter)")
        V_dot, Omega_dot, eta_ddot = self.accelerations
        y, phi = self.state, self._shape[:3]
        r = self.system.grid_position[self.row] + phi @ y.eta
        a = (V_dot + cross(y.Omega, y.V) + cross(Omega_dot, r) + cross(y.Omega, cross(y.Omega, r))
             + 2 * cross(y.Omega, phi @ y.eta_dot) + phi @ eta_ddot)
        return jnp.array([1.0, 1.0, -1.0]) * (a - self.gravity_b) / STANDARD_GRAVITY

    def airspeed(self) -> Float[Array, ""]:
        """`|V|` [m/s] (inertial; the air data of still air)."""
        return jnp.linalg.norm(self.state.V)
