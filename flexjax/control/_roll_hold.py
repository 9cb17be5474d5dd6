"""Scheduled surfaces with the wings held level: the pilot of a CS 25.351
yaw maneuver.

The rule's yaw (rudder step, overswing, steady sideslip, rudder back)
assumes that the aircraft does not roll away: the pilot holds the wings
level with the ailerons. Flown open loop, the dihedral effect of the
sideslip rolls the aircraft over within a few seconds (on the generic
transport at V_A, 12 km: 155 deg of bank and 3 g by 8 s), and the
maneuver's loads are those of a spiral dive, not of the yaw.

`RollHold` flies the case's own schedule and adds a roll command that
holds the bank at zero,

    roll_hold = smooth_clip(-K_phi phi - K_p (p - p_0), -limit, limit),

through a first-order servo (time constant `tau_s`), on the roll surfaces
of the model's `ControlSetup`. `phi` and `p` are the rigid-body bank angle
and roll rate (the mean axes), `p_0` the trim's. The servo's position is
the controller's one state, so the deflection rates the unsteady
aerodynamics need come from the state alone. With zero gains it is the
open-loop case, state for state.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._dynamics._eom import EOMSystem
from .._dynamics._flight_control import AbstractFlightControl
from .._errors import InputError
from .._kinematics import euler_from_quaternion
from .._state import State
from ..cases._maneuvers import ControlSchedule, Maneuver
from ._actuators import smooth_clip

_float = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731


class RollHold(AbstractFlightControl):
    """The scheduled deflections `trim_deflection + schedule(t)` plus a
    wings-level roll command through a servo (module docs).

    **Arguments:** `schedule` the deflection increments [rad] (what the
    maneuver would schedule open loop); `trim_deflection (C,)` [rad];
    `roll (C,)` each surface's gain per unit roll command (positive rolls to
    starboard); `K_phi` [rad/rad], `K_p` [rad/(rad/s)]; `p_trim` [rad/s];
    `limit_rad` the largest roll command; `tau_s` [s] the servo's time
    constant.
    """

    schedule: ControlSchedule
    trim_deflection: Float[Array, " C"] = eqx.field(converter=_float)
    roll: Float[Array, " C"] = eqx.field(converter=_float)
    K_phi: Float[Array, ""] = eqx.field(converter=_float)
    K_p: Float[Array, ""] = eqx.field(converter=_float)
    p_trim: Float[Array, ""] = eqx.field(converter=_float)
    limit_rad: Float[Array, ""] = eqx.field(converter=_float)
    tau_s: Float[Array, ""] = eqx.field(converter=_float)

    def initial_state(self) -> Float[Array, ""]:
        return jnp.zeros(())

    def command(self, state: State) -> Float[Array, ""]:
        """The roll command [rad] the bank and roll rate ask for."""
        phi = euler_from_quaternion(state.quaternion)[0]
        demand = -self.K_phi * phi - self.K_p * (state.Omega[0] - self.p_trim)
        return smooth_clip(demand, -self.limit_rad, self.limit_rad, 0.02 * self.limit_rad)

    def deflection(self, t, state: State) -> Float[Array, " C"]:
        return self.trim_deflection + self.schedule(t) + self.roll * state.control

    def deflection_rate(self, t, state: State, system: EOMSystem) -> Float[Array, " C"]:
        scheduled = jax.jvp(self.schedule, (t,), (jnp.ones_like(t),))[1]
        return scheduled + self.roll * self.state_rate(t, state, system, None, None)

    def state_rate(self, t, state: State, system: EOMSystem, accelerations, gravity_b) -> Float[Array, ""]:
        return (self.command(state) - state.control) / self.tau_s

    def commands(self, t, state: State, system: EOMSystem) -> dict[str, Float[Array, ""]]:
        return {"roll_hold": self.command(state)}


def _concrete(x) -> bool:
    """Whether `x` has a value now (not a tracer: gains may be differentiated)."""
    return not isinstance(x, jax.core.Tracer)


def hold_wings_level(case: Maneuver, *, K_phi: float = 1.0, K_p: float = 1.0, tau_s: float = 0.1,
                     limit_deg: float | None = None) -> Maneuver:
    """`case` (flown open loop, by its schedule) with its wings held level
    by `RollHold`: the schedule moves into the controller. Gains [rad/rad],
    [rad/(rad/s)]; `K_phi = K_p = 0` flies the open-loop case (so that open-
    and roll-held cases stack into one sweep); `limit_deg` the largest roll
    command (default: the roll surfaces' smallest travel in the model's
    `ControlSetup.limits_deg`, else 20 deg). The model needs a
    `ControlSetup` with roll surfaces where a gain is not zero."""
    if case.flight_control is not None:
        raise ValueError(f"hold_wings_level: case {case.label!r} is already flown by a flight control")
    if _concrete(tau_s) and not (np.isfinite(float(tau_s)) and float(tau_s) > 0):
        raise InputError(f"hold_wings_level: tau_s = {tau_s!r}: the servo's time constant is a positive time [s]; "
                         "zero or negative integrates an unstable servo")
    for name, gain in (("K_phi", K_phi), ("K_p", K_p)):
        if _concrete(gain) and not (np.isfinite(float(gain)) and float(gain) >= 0):
            raise InputError(f"hold_wings_level: {name} = {gain!r}: the hold's gains are >= 0 (a negative gain "
                             "rolls the aircraft away from wings level)")
    condition = case.trim.condition
    setup, names = condition.model.control_setup, condition.aero.control_names
    roll = np.zeros(len(names)) if setup is None else setup.gains("roll", names)
    if (K_phi != 0 or K_p != 0) and not np.any(roll):
        raise ValueError(f"hold_wings_level: model {condition.model.name!r} has no roll surfaces "
                         "(ControlSetup.roll) to hold the wings level with")
    if limit_deg is None:
        # The least travel either way of the roll surfaces that have a limit (infinite where none is given).
        travel = np.full(1, np.inf)
        if setup is not None:
            lo, hi = setup.limits(names, np.inf)
            travel = np.minimum(-lo, hi)[np.asarray(roll) != 0]
        limit_deg = float(travel.min()) if np.isfinite(travel).any() else 20.0
    hold = RollHold(case.schedule, case.trim.controls, roll, K_phi, K_p, case.trim.state.Omega[0],
                    np.radians(limit_deg), tau_s)
    quiet = ControlSchedule(case.schedule.times, jnp.zeros_like(case.schedule.values))
    # (replaced, not `eqx.tree_at`: that rebuilds every node of the case, its trim and model too, so that cases of
    # one trim no longer share it, and it costs a flattening of the whole case)
    return dataclasses.replace(case, schedule=quiet, flight_control=hold)
