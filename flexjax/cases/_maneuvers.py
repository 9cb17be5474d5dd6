"""CS/FAR 25 maneuvers and gusts from a trimmed flight condition.

A `Maneuver` flies from a `Trim` with control commands given as plain data
(a piecewise-linear `ControlSchedule` of deflection increments on the trim
deflections), quasi-steady or unsteady (RFA) aerodynamics, the trim thrust,
an optional gust and the condition's extra loads (e.g. an aerodynamic
correction table). The surfaces each command moves come from the model's
`ControlSetup`, never from names assumed here.
Constructors: `roll_maneuver` (25.349), `checked_pitch_maneuver` (25.331(c)),
`yaw_maneuver` (25.351), `gust_encounter` (25.341(a)), `balanced_maneuver`
(25.331(b), 25.337: the steady pull-up or push-over of a trim at n_z).

Deflection signs (`flexjax.aero`): trailing edge down positive on horizontal
surfaces, trailing edge to port on the rudder. A roll command `+1` rolls to
starboard (right ailerons trailing edge up, left down).
"""


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._dynamics._case import AbstractCase, lean
from .._dynamics._eom import STANDARD_GRAVITY, EOMSystem
from .._dynamics._flight_control import PILOT, AbstractFlightControl
from .._errors import InputError
from .._forcing import AbstractLoads, SumOfLoads
from ..aero._forces import AeroSystem, QuasiSteadyAerodynamics, UnsteadyAerodynamics
from ..aero._gust import AbstractGust, OneMinusCosineGust, design_gust_velocity
from ..aero._rfa import RationalApproximation
from ._trim import Trim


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
        return _piecewise_linear(t, self.times, self.values)

    def padded(self, n_times: int) -> "ControlSchedule":
        """The same commands on `n_times` breakpoints (the last value held at
        1 s intervals after the last time), so that schedules of several
        maneuvers stack into one sweep."""
        extra = n_times - self.times.shape[0]
        if extra < 0:
            raise ValueError(f"ControlSchedule.padded({n_times}): the schedule has {self.times.shape[0]} times")
        times = jnp.concatenate([self.times, self.times[-1] + jnp.arange(1.0, extra + 1.0)])
        values = jnp.concatenate([self.values, jnp.repeat(self.values[-1:], extra, axis=0)])
        return ControlSchedule(times, values)


def _segment(t, times):
    """Segment index `i` (times[i] <= t < times[i+1], clipped to the ends)
    and the fraction of it `t` has covered (0 before, 1 after the schedule)."""
    # (All comparisons at once: one fused operation, where the default binary search is a loop.)
    i = jnp.clip(jnp.searchsorted(times, t, side="right", method="compare_all") - 1, 0, times.shape[0] - 2)
    h = times[i + 1] - times[i]
    h = jnp.where(h > 0, h, 1.0)  # a repeated time (a step) is a segment of no length
    return i, jnp.clip((t - times[i]) / h, 0.0, 1.0), h


@jax.custom_jvp
def _piecewise_linear(t, times, values):
    """`values (K, C)` interpolated linearly at `t`, held beyond the ends;
    its derivative is the segment's slope (cheap inside the vector field,
    where unsteady aerodynamics need the control rates)."""
    i, frac, _ = _segment(t, times)
    return values[i] + frac * (values[i + 1] - values[i])


@_piecewise_linear.defjvp
def _piecewise_linear_jvp(primals, tangents):
    t, times, values = primals
    dt, dtimes, dvalues = tangents
    i, frac, h = _segment(t, times)
    step = values[i + 1] - values[i]
    inside = (t >= times[0]) & (t < times[-1])
    dfrac = jnp.where(inside, (dt - dtimes[i] * (1 - frac) - dtimes[i + 1] * frac) / h, 0.0)
    return values[i] + frac * step, dvalues[i] + frac * (dvalues[i + 1] - dvalues[i]) + dfrac * step


class Maneuver(AbstractCase):
    """A flight from `trim` with scheduled controls (see module docs), on
    the trim's own condition: its model, aerodynamics and extra loads.

    `rfa = None` flies quasi-steady aerodynamics (k = 0), else unsteady with
    that rational approximation (fitted for the same model and Mach number).

    `flight_control` (a `flexjax.control.AbstractFlightControl`), if given,
    moves the surfaces instead of the schedule (which must then be zero):
    the deflections are its actuators' states.
    """

    trim: Trim
    schedule: ControlSchedule
    duration: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    rfa: RationalApproximation | None = None
    gust: AbstractGust | None = None
    label: str = eqx.field(static=True, default="maneuver")
    g: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float), default=STANDARD_GRAVITY)
    flight_control: AbstractFlightControl | None = None

    def __check_init__(self):
        n_controls = self.trim.controls.shape[-1]
        if self.schedule.values.shape[-1] != n_controls:
            raise ValueError(f"Maneuver {self.label!r}: the schedule has {self.schedule.values.shape[-1]} control "
                             f"columns, the trim's aerodynamics {n_controls} surfaces")
        if self.flight_control is not None:
            try:
                scheduled = bool(np.any(np.asarray(self.schedule.values) != 0))
            except Exception:  # traced: checked where concrete
                return
            if scheduled:
                raise ValueError(f"Maneuver {self.label!r}: flown by a flight control, its surfaces follow the "
                                 "actuators; give the pilot's inputs to the controller (flown_by) and leave the "
                                 "schedule at zero")

    def controls(self, t, state=None) -> Float[Array, " C"]:
        """Control deflections [rad] at time t: trim plus schedule, or the
        flight control's actuators (then `state` is needed)."""
        if self.flight_control is not None:
            if state is None:
                raise ValueError(f"Maneuver {self.label!r} is flown by its flight control: its deflections are "
                                 "states, pass the state")
            return self.flight_control.deflection(t, state)
        return self.trim.controls + self.schedule(t)

    def control_history(self, ts, states, system):
        if self.flight_control is None:
            return jax.vmap(self.controls)(ts), None
        return (jax.vmap(self.controls)(ts, states),
                jax.vmap(lambda t, y: self.flight_control.commands(t, y, system))(ts, states))

    @property
    def control_names(self) -> tuple[str, ...]:
        return self.aero_system.control_names

    def control_rates(self, t, state) -> Float[Array, " C"]:
        """Deflection rates [rad/s] of a case flown by its flight control."""
        return self.flight_control.deflection_rate(t, state, self.system)

    def initial_state(self, system):
        return self.trim.state

    def event_durations_s(self) -> tuple[float, ...]:
        # The case's own schedule and any its flight control flies (a pilot's, a wings-level hold's).
        schedules = [x for x in jax.tree_util.tree_leaves((self.schedule, self.flight_control),
                                                          is_leaf=lambda x: isinstance(x, ControlSchedule))
                     if isinstance(x, ControlSchedule)]
        events = [d for schedule in schedules for d in _ramps(schedule)]
        if isinstance(self.gust, OneMinusCosineGust) and float(self.gust.velocity) != 0.0:
            events.append(2.0 * float(self.gust.gradient_m) / float(self.gust.airspeed))
        return tuple(events)

    @property
    def aero_system(self) -> AeroSystem:
        return self.trim.condition.aero

    @property
    def system(self) -> EOMSystem:
        return self.trim.condition.eom

    @property
    def t_end(self):
        return self.duration

    @property
    def gravity(self):
        return self.g

    @property
    def aerodynamics(self) -> AbstractLoads:
        c = self.trim.condition
        # The methods bound to the case without its Model: the solve needs
        # none of it, and its cached DLM matrices (complex) would travel in
        # the vector field's arguments.
        case = lean(self)
        if self.rfa is None:
            return QuasiSteadyAerodynamics(c.aero, c.altitude_m, case.controls, self.gust)
        rates = None if self.flight_control is None else case.control_rates
        return UnsteadyAerodynamics(c.aero, self.rfa, c.altitude_m, case.controls, self.gust, control_rates=rates)

    @property
    def loads(self) -> AbstractLoads:
        extra = self.trim.condition.extra_loads
        if extra is not None and self.gust is not None:
            extra = extra.in_gust(self.gust)  # an aerodynamic database sees the relative wind
        return SumOfLoads((self.aerodynamics, self.trim.thrust_loads()) + (() if extra is None else (extra,)))

    @property
    def name(self) -> str:
        return self.label


def _ramps(schedule: ControlSchedule) -> list[float]:
    """The durations [s] of a schedule's intervals in which a command moves."""
    times, values = np.asarray(schedule.times, float), np.asarray(schedule.values, float)
    moving = np.any(values[1:] != values[:-1], axis=-1)
    return [float(d) for d in np.diff(times)[moving]]


def _schedule(trim: Trim, times, commands: dict[str, np.ndarray]) -> ControlSchedule:
    """Schedule of commands ("pitch", "roll", "yaw") [rad] through the
    model's `ControlSetup` gains."""
    condition = trim.condition
    setup, names = condition.model.control_setup, condition.aero.control_names
    values = np.zeros((len(times), len(names)))
    for command, profile in commands.items():
        if setup is None:
            raise ValueError(f"model {condition.model.name!r} has no ControlSetup: no {command} surfaces to move")
        values += np.asarray(profile, float)[:, None] * setup.gains(command, names)[None, :]
    return ControlSchedule(np.asarray(times, float), values)


def _flown(trim: Trim, times, command: str, profile, duration, label, flight_control, stick, kwargs) -> Maneuver:
    """A maneuver of one command: open loop, the profile [rad] through the
    `ControlSetup` gains; through `flight_control`, the profile's shape
    (peak 1) times `stick` as the pilot's input of that axis."""
    if flight_control is None:
        return Maneuver(trim, _schedule(trim, times, {command: profile}), duration, label=label, **kwargs)
    axis = {"pitch": "stick_pitch", "roll": "stick_roll", "yaw": "pedal"}[command]
    peak = np.max(np.abs(profile))
    shape = np.asarray(profile, float) / (peak if peak > 0 else 1.0)
    pilot = np.zeros((len(times), len(PILOT)))
    pilot[:, PILOT.index(axis)] = stick * shape
    schedule = ControlSchedule(np.asarray(times, float), np.zeros((len(times), trim.controls.shape[-1])))
    return Maneuver(trim, schedule, duration, label=label,
                    flight_control=flight_control.flown_by(ControlSchedule(np.asarray(times, float), pilot)), **kwargs)


def roll_maneuver(trim: Trim, *, aileron_deg: float = 15.0, duration: float = 6.0, label: str = "roll",
                  flight_control=None, stick: float = 1.0, **kwargs) -> Maneuver:
    """CS/FAR 25.349(a) rolling maneuver as flown in [R] section V: from the
    trim (there a 1.67 g pull-up) the roll surfaces of the model's
    `ControlSetup` roll the aircraft to starboard (`aileron_deg` of roll
    command, ramp 0.5-1.0 s, hold) to reach a high roll rate near 3.5 s,
    then full opposite command (3.5-4.0 s, hold to 4.5 s) for a high roll
    acceleration, then neutral by 5 s.

    With `flight_control` (e.g. `flexjax.control.control_laws(trim)`) the
    pilot flies the same profile with the stick (`stick` = 1: full stick
    in, hold, full opposite), and the laws move the surfaces."""
    times = [0.0, 0.5, 1.0, 3.5, 4.0, 4.5, 5.0, max(duration, 5.0)]
    roll = np.radians(aileron_deg) * np.array([0, 0, 1, 1, -1, -1, 0, 0.0])
    return _flown(trim, times, "roll", roll, duration, label, flight_control, stick, kwargs)


def checked_pitch_maneuver(trim: Trim, *, elevator_deg: float = 8.0, duration: float = 5.0,
                           label: str = "checked_pitch", flight_control=None, stick: float = 1.0,
                           **kwargs) -> Maneuver:
    """CS/FAR 25.331(c)(2) checked maneuver: pitch command nose-up (elevator
    trailing edge up by `elevator_deg`) ramped in 0.2-0.7 s, held to 1.5 s,
    checked by an opposite command of half the amplitude (1.5-2.3 s),
    neutral by 3 s. With `flight_control`: the stick pulled to `stick`
    (1: full pull, the law's `dn_max`) and checked by half of it."""
    times = [0.0, 0.2, 0.7, 1.5, 2.3, 3.0, max(duration, 3.0)]
    pitch = -np.radians(elevator_deg) * np.array([0, 0, 1, 1, -0.5, 0, 0.0])
    return _flown(trim, times, "pitch", pitch, duration, label, flight_control, -stick, kwargs)


def yaw_maneuver(trim: Trim, *, rudder_deg: float = 10.0, duration: float = 8.0, label: str = "yaw",
                 flight_control=None, stick: float = 1.0, **kwargs) -> Maneuver:
    """CS/FAR 25.351(a): sudden yaw command to `rudder_deg` (0.2-0.5 s,
    rudder trailing edge to port: nose left), held through the overswing
    sideslip and the steady sideslip (to 5 s), then suddenly back to neutral
    (5.0-5.3 s). With `flight_control`: the pedal to `stick` (1: full
    pedal, nose left) through the yaw law."""
    times = [0.0, 0.2, 0.5, 5.0, 5.3, max(duration, 5.3)]
    yaw = np.radians(rudder_deg) * np.array([0, 0, 1, 1, 0, 0.0])
    return _flown(trim, times, "yaw", yaw, duration, label, flight_control, stick, kwargs)


def gust_encounter(trim: Trim, *, gradient_m: float, lateral: bool = False, negative: bool = False,
                   alleviation: float = 1.0, lead_m: float = 10.0, duration: float | None = None,
                   label: str | None = None, **kwargs) -> Maneuver:
    """CS/FAR 25.341(a) discrete 1-cos gust from the trim, controls fixed:
    vertical (upward; `negative`: downward) or lateral (from starboard;
    `negative`: from port), gradient 9-107 m, design velocity
    `U_ref F_g (H/107)^(1/6)` at the trim altitude. The gust front is
    `lead_m` ahead of the foremost panel at t = 0."""
    if not 0.0 < float(alleviation) <= 1.0:
        raise InputError(f"gust_encounter: alleviation = {alleviation}: the flight profile alleviation factor "
                         "F_g of CS 25.341(a)(6) is in (0, 1]")
    if not float(lead_m) >= 0.0:
        raise InputError(f"gust_encounter: lead_m = {lead_m}: the gust front starts ahead of the aircraft (>= 0 m)")
    condition = trim.condition
    U = float(condition.airspeed)
    sign = -1.0 if negative else 1.0
    direction = (0.0, -sign, 0.0) if lateral else (0.0, 0.0, -sign)
    x_front = float(jnp.max(condition.aero.control_point[:, 0])) + lead_m
    gust = OneMinusCosineGust(gradient_m, design_gust_velocity(gradient_m, condition.altitude_m, alleviation),
                              direction, x_front, U)
    duration = (lead_m + 2 * gradient_m + 60.0) / U + 1.0 if duration is None else duration
    label = label or f"gust_{'lateral' if lateral else 'vertical'}{'_neg' if negative else ''}_H{gradient_m:g}"
    n_controls = len(condition.aero.control_names)
    schedule = ControlSchedule(np.array([0.0, 1.0]), np.zeros((2, n_controls)))
    return Maneuver(trim, schedule, duration, gust=gust, label=label, **kwargs)


def balanced_maneuver(trim: Trim, *, duration: float = 0.2, label: str = "balanced", **kwargs) -> Maneuver:
    """CS 25.331(b) balanced maneuver at the trim's load factor (e.g. the
    25.337 limits n_z = 2.5 and -1.0): the steady pull-up or push-over of
    `trim` held for `duration` [s], controls at their trim setting, so the
    loads are the trim's. It carries a gust of zero velocity, so that it
    has the structure of a `gust_encounter` and stacks with gust cases in one
    sweep (a loads campaign envelopes both)."""
    n_controls = len(trim.condition.aero.control_names)
    schedule = ControlSchedule(np.array([0.0, 1.0]), np.zeros((2, n_controls)))
    return Maneuver(trim, schedule, duration, gust=still_air(trim), label=label, **kwargs)


def still_air(trim: Trim) -> OneMinusCosineGust:
    """A gust of zero velocity: what a maneuver carries (`gust=still_air(trim)`)
    to have the structure of a gust encounter and stack with gusts in one
    sweep."""
    condition = trim.condition
    x_front = float(jnp.max(condition.aero.control_point[:, 0])) + 10.0
    return OneMinusCosineGust(107.0, 0.0, (0.0, 0.0, -1.0), x_front, float(condition.airspeed))
