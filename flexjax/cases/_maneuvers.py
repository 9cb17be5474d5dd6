"""CS/FAR 25 maneuvers and gusts from a trimmed flight condition.

A `Maneuver` flies from a `Trim` with control commands given as plain data
(a piecewise-linear `ControlSchedule` of deflection increments on the trim
deflections), quasi-steady or unsteady (RFA) aerodynamics, the trim thrust,
optional gust and extra loads (e.g. an aerodynamic correction table).
Constructors: `roll_maneuver` (25.349), `checked_pitch_maneuver` (25.331(c)),
`yaw_maneuver` (25.351), `gust_encounter` (25.341(a)).

Deflection signs (`flexjax.aero`): trailing edge down positive on horizontal
surfaces, trailing edge to port on the rudder. A roll command `+1` (roll to
starboard) moves the right ailerons trailing edge up and the left down.
"""


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._forcing import AbstractLoads, SumOfLoads
from ._trim import Trim
from ..aero._gust import OneMinusCosineGust, design_gust_velocity
from ..aero._forces import AeroSystem, QuasiSteadyAerodynamics, UnsteadyAerodynamics
from ..aero._rfa import RationalApproximation
from .._dynamics._case import AbstractCase


class ControlSchedule(eqx.Module):
    """Piecewise-linear commands: `times (K,)` [s] ascending, `values (K, C)`
    [rad] deflection increments of every control surface (held after the last
    time)."""

    times: Float[Array, " K"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    values: Float[Array, "K C"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))

    def __check_init__(self):
        if self.values.ndim != 2 or self.values.shape[0] != self.times.shape[0]:
            raise ValueError(
                f"ControlSchedule.values has shape {self.values.shape}, expected (len(times)="
                f"{self.times.shape[0]}, n_controls)"
            )

    def __call__(self, t) -> Float[Array, " C"]:
        return jax.vmap(lambda v: jnp.interp(t, self.times, v), in_axes=1)(self.values)


class Maneuver(AbstractCase):
    """A flight from `trim` with scheduled controls (see module docs).

    `rfa = None` flies quasi-steady aerodynamics (k = 0), else unsteady.
    """

    trim: Trim
    schedule: ControlSchedule
    aero_system: AeroSystem
    duration: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    rfa: RationalApproximation | None = None
    gust: OneMinusCosineGust | None = None
    extra: AbstractLoads | None = None
    label: str = eqx.field(static=True, default="maneuver")
    g: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float), default=9.80665)

    def controls(self, t, state=None) -> Float[Array, " C"]:
        """Control deflections [rad] at time t: trim plus schedule."""
        return self.trim.controls + self.schedule(t)

    def initial_state(self, system):
        return self.trim.state

    @property
    def t_end(self):
        return self.duration

    @property
    def gravity(self):
        return self.g

    @property
    def aerodynamics(self) -> AbstractLoads:
        if self.rfa is None:
            return QuasiSteadyAerodynamics(self.aero_system, self.trim.altitude_m, self.controls, self.gust)
        return UnsteadyAerodynamics(self.aero_system, self.rfa, self.trim.altitude_m, self.controls, self.gust)

    @property
    def loads(self) -> AbstractLoads:
        parts = (self.aerodynamics, self.trim.thrust_loads())
        return SumOfLoads(parts + (() if self.extra is None else (self.extra,)))

    @property
    def name(self) -> str:
        return self.label


def _schedule(names, times, commands: dict[str, np.ndarray]) -> ControlSchedule:
    values = np.zeros((len(times), len(names)))
    for surface, profile in commands.items():
        if surface not in names:
            raise ValueError(f"no control surface {surface!r}; the model has {names}")
        values[:, names.index(surface)] = profile
    return ControlSchedule(np.asarray(times, float), values)


def roll_maneuver(trim: Trim, aero_system: AeroSystem, names, *, aileron_deg: float = 15.0,
                  duration: float = 6.0, label: str = "roll", **kwargs) -> Maneuver:
    """CS/FAR 25.349(a) rolling maneuver as flown in the seed: from the trim
    (the seed: a 1.67 g pull-up) the ailerons roll the aircraft to starboard
    (ramp 0.5-1.0 s, hold) to reach a high roll rate near 3.5 s, then full
    opposite aileron (3.5-4.0 s, hold to 4.5 s) for a high roll acceleration,
    then neutral by 5 s. Inboard and outboard ailerons move together."""
    times = [0.0, 0.5, 1.0, 3.5, 4.0, 4.5, 5.0, max(duration, 5.0)]
    roll = np.radians(aileron_deg) * np.array([0, 0, 1, 1, -1, -1, 0, 0.0])
    commands = {}
    for s in names:
        if s.startswith("aileron_"):
            commands[s] = -roll if s.endswith("_right") else roll
    return Maneuver(trim, _schedule(names, times, commands), aero_system, duration, label=label, **kwargs)


def checked_pitch_maneuver(trim: Trim, aero_system: AeroSystem, names, *, elevator_deg: float = 8.0,
                           duration: float = 5.0, label: str = "checked_pitch", **kwargs) -> Maneuver:
    """CS/FAR 25.331(c)(2) checked maneuver: elevator nose-up (trailing edge
    up) ramped in 0.2-0.7 s, held to 1.5 s, checked by an opposite deflection
    of half the amplitude (1.5-2.3 s), neutral by 3 s."""
    times = [0.0, 0.2, 0.7, 1.5, 2.3, 3.0, max(duration, 3.0)]
    pitch = -np.radians(elevator_deg) * np.array([0, 0, 1, 1, -0.5, 0, 0.0])
    commands = {s: pitch for s in names if s.startswith("elevator_")}
    return Maneuver(trim, _schedule(names, times, commands), aero_system, duration, label=label, **kwargs)


def yaw_maneuver(trim: Trim, aero_system: AeroSystem, names, *, rudder_deg: float = 10.0,
                 duration: float = 8.0, label: str = "yaw", **kwargs) -> Maneuver:
    """CS/FAR 25.351(a): sudden rudder to the maximum (0.2-0.5 s, trailing edge
    to port: nose left), held through the overswing sideslip and the steady
    sideslip (to 5 s), then suddenly back to neutral (5.0-5.3 s)."""
    times = [0.0, 0.2, 0.5, 5.0, 5.3, max(duration, 5.3)]
    yaw = np.radians(rudder_deg) * np.array([0, 0, 1, 1, 0, 0.0])
    return Maneuver(trim, _schedule(names, times, {"rudder": yaw}), aero_system, duration, label=label, **kwargs)


def gust_encounter(trim: Trim, aero_system: AeroSystem, names, *, gradient_m: float, lateral: bool = False,
                   negative: bool = False, alleviation: float = 1.0, lead_m: float = 10.0,
                   duration: float | None = None, label: str | None = None, **kwargs) -> Maneuver:
    """CS/FAR 25.341(a) discrete 1-cos gust from the trim, controls fixed:
    vertical (upward; `negative`: downward) or lateral (from starboard;
    `negative`: from port), gradient 9-107 m, design velocity
    `U_ref F_g (H/107)^(1/6)` at the trim altitude. The gust front is
    `lead_m` ahead of the foremost panel at t = 0."""
    U = float(trim.airspeed)
    sign = -1.0 if negative else 1.0
    direction = (0.0, -sign, 0.0) if lateral else (0.0, 0.0, -sign)
    x_front = float(jnp.max(aero_system.control_point[:, 0])) + lead_m
    gust = OneMinusCosineGust(gradient_m, design_gust_velocity(gradient_m, trim.altitude_m, alleviation),
                              direction, x_front, U)
    duration = (lead_m + 2 * gradient_m + 60.0) / U + 1.0 if duration is None else duration
    label = label or f"gust_{'lateral' if lateral else 'vertical'}{'_neg' if negative else ''}_H{gradient_m:g}"
    schedule = _schedule(names, [0.0, 1.0], {})
    return Maneuver(trim, schedule, aero_system, duration, gust=gust, label=label, **kwargs)
