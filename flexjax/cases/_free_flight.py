"""Free flight: initial conditions only, no aerodynamics."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._case import AbstractCase
from .._dynamics._eom import STANDARD_GRAVITY, EOMSystem
from .._forcing import AbstractLoads, NoLoads
from .._kinematics import quaternion_from_euler
from .._state import State

_f64 = lambda x: jnp.asarray(x, dtype=float)


class FreeFlight(AbstractCase):
    """Free flight from given initial conditions, optionally with gravity and
    external loads (default none: a free body in vacuum).

    **Arguments:**

    - `V0`: initial inertial velocity of the origin, body axes [m/s].
    - `Omega0`: initial angular velocity, body axes [rad/s].
    - `eta0`, `eta_dot0`: initial modal coordinates and rates.
    - `t_end`: duration [s] (stored as the field `duration`).
    - `gravity`: include gravity, 9.80665 m/s^2 (stored as the static field
      `with_gravity`; the `gravity` property gives the value).
    - `euler0`: initial attitude (phi, theta, psi) [rad].
    - `position0`: initial position of the origin, earth axes [m].
    - `external`: an `AbstractLoads` model (e.g. `NodalLoads`); none by default.

    A free flight carries no model: fly it with `simulate(model, case)`.
    """

    V0: Float[Array, "3"] = eqx.field(converter=_f64)
    Omega0: Float[Array, "3"] = eqx.field(converter=_f64)
    eta0: Float[Array, " n"] = eqx.field(converter=_f64)
    eta_dot0: Float[Array, " n"] = eqx.field(converter=_f64)
    duration: Float[Array, ""] = eqx.field(converter=_f64)
    with_gravity: bool = eqx.field(static=True, default=True)
    euler0: Float[Array, "3"] = eqx.field(converter=_f64, default=(0.0, 0.0, 0.0))
    position0: Float[Array, "3"] = eqx.field(converter=_f64, default=(0.0, 0.0, 0.0))
    external: AbstractLoads = NoLoads()

    def __init__(self, V0, Omega0, eta0, eta_dot0, t_end, gravity=True, *,
                 euler0=(0.0, 0.0, 0.0), position0=(0.0, 0.0, 0.0), external=None):
        self.V0, self.Omega0, self.eta0, self.eta_dot0 = V0, Omega0, eta0, eta_dot0
        self.duration = t_end
        self.with_gravity = bool(gravity)
        self.euler0, self.position0 = euler0, position0
        self.external = NoLoads() if external is None else external

    def __check_init__(self):
        for name in ("V0", "Omega0", "euler0", "position0"):
            if getattr(self, name).shape != (3,):
                raise ValueError(f"FreeFlight.{name} has shape {getattr(self, name).shape}, expected (3,)")
        if self.eta0.shape != self.eta_dot0.shape or self.eta0.ndim != 1:
            raise ValueError(
                f"FreeFlight.eta0 {self.eta0.shape} and eta_dot0 {self.eta_dot0.shape} "
                "must both have shape (n_modes,)"
            )

    def event_durations_s(self) -> tuple[float, ...]:
        return ()  # its external loads' own time scales are the user's (give t_out or n_out to resolve them)

    def initial_state(self, system: EOMSystem) -> State:
        n = system.n_modes
        if self.eta0.shape != (n,):
            raise ValueError(
                f"FreeFlight.eta0 has {self.eta0.shape[0]} modal coordinates, the "
                f"model has {n} modes"
            )
        return State(self.position0, quaternion_from_euler(self.euler0), self.V0,
                     self.Omega0, self.eta0, self.eta_dot0)

    @property
    def t_end(self):
        return self.duration

    @property
    def gravity(self):
        return jnp.asarray(STANDARD_GRAVITY if self.with_gravity else 0.0)

    @property
    def loads(self) -> AbstractLoads:
        return self.external

    @property
    def system(self) -> None:
        return None

    @property
    def name(self) -> str:
        return "free_flight"

    @property
    def flight_control(self) -> None:
        """None: a free flight's controls, if any, are in its loads."""
        return None

    @property
    def control_names(self) -> tuple[str, ...]:
        return ()

    def control_history(self, ts, states, system):
        return None, None
