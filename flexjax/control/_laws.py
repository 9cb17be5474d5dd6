"""Example control laws of a transport's EFCS: load-factor command in pitch,
roll-rate command with bank-angle hold, a yaw damper with turn coordination,
and load alleviation on the ailerons.

The pilot's inputs `(stick_pitch, stick_roll, pedal)` (-1..1; pull, right,
nose left positive) are commands to the laws, not deflections:

    pitch  = -(K_n e_n + K_i int e_n) + K_q (q - q_0),
             e_n = n_0 + dn_max stick_pitch + (1/cos(phi) - 1) - n_z,f
    roll   = K_ff p_c + K_p (p_c - (p - p_0)) + K_phi (phi_ref - phi),
             p_c = p_max stick_roll,
             phi_ref_dot = p_c - K_ret (phi_ref - clip(phi_ref, -phi_lim, phi_lim))
    yaw    = K_r r_w + K_ny n_y,f + delta_pedal pedal,
             r_w = (r - r_0 - r_turn) washed out over tau_w,
             r_turn = g0 sin(phi) cos(theta) / U (the rate of a coordinated turn)
    gla    = K_gla (n_z,f - n_0)

The bank reference switches between two laws: below `phi_lim` (33 deg)
the bank is held where the pilot leaves it; beyond it the reference
returns to `phi_lim` at the rate `K_ret`, and full stick holds at most
`phi_lim + p_max / K_ret` (63 deg), as a transport's bank-angle protection.
The switch is the smooth clip of the actuators (`smooth_clip`, corner 1
deg), so the vector field stays smooth across it.

The bank term holds the level-turn load factor; the roll feedforward `K_ff`
gives most of the roll rate, so that the feedback gain `K_p` can stay low:
the sensor on the fuselage turns with the first antisymmetric mode (15.4
rad/s on the transport), and `K_p = 1` already makes that mode unstable
(an aeroservoelastic coupling the elastic sensor shows; a real design adds
a notch filter). The lateral acceleration feedback `K_ny` coordinates the
turn (sideslip makes side force).

`n_z,f` is the sensor's load factor through a first-order filter (time
constant `tau_sensor`), `p, q, r, phi, theta` the sensor's rates and
attitudes (`Sensors`), `n_0`, `p_0, q_0, r_0` their trim values, so that
every command is zero at the trim. The commands move the surfaces through
the model's `ControlSetup` gains: `pitch` as its pitch command (positive
trailing edge down, nose down), `roll` as its roll command (positive rolls
to starboard), `yaw` as its yaw command (positive nose left), `gla` on the
roll surfaces symmetrically, trailing edge up (it unloads the outer wing).
The stabiliser keeps its trim setting. The integral has no anti-windup: the
laws are examples for loads cases, not a certified design.

Gains are per command unit (rad of command) and are stated in `LawGains`;
the defaults are for the generic transport. Its coarse-mesh closed loop
is stable at Mach 0.5 sea level, 0.55 / 3000 m, 0.7 / 6000 m and 0.83 /
10 668 m, with and without load alleviation, except for the slow speed
root (theory §13).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._dynamics._eom import STANDARD_GRAVITY, EOMSystem
from .._dynamics._flight_control import PILOT, AbstractFlightControl
from .._kinematics import body_to_earth
from .._state import State
from ..cases._maneuvers import ControlSchedule
from ..cases._trim import Trim
from ._actuators import Actuators, smooth_clip
from ._sensors import Sensors

COMMANDS = ("pitch", "roll", "yaw", "gla")

_float = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731


class LawGains(eqx.Module):
    """Gains of `ControlLaws` (module docs); arrays, so that loads can be
    differentiated with respect to them.

    - `dn_max`: load factor increment at full pull (1.5: n = 2.5 from 1 g).
    - `K_n` [rad/g], `K_i` [rad/(g s)], `K_q` [rad/(rad/s)]: the pitch law.
    - `p_max` [rad/s] roll rate at full stick (15 deg/s); `K_ff`, `K_p`
      [rad/(rad/s)], `K_phi` [rad/rad]: the roll law.
    - `K_r` [rad/(rad/s)], `tau_washout_s` [s]: the yaw damper; `K_ny`
      [rad/g] turn coordination; `pedal_rad`: the yaw command at full pedal
      (10 deg).
    - `bank_limit_rad` (33 deg), `K_return` [1/s] (0.5): the bank-angle
      protection.
    - `K_gla` [rad/g]: load alleviation (0: off).
    - `tau_sensor_s` [s]: the load factor filter.
    """

    dn_max: Float[Array, ""] = eqx.field(converter=_float, default=1.5)
    K_n: Float[Array, ""] = eqx.field(converter=_float, default=0.03)
    K_i: Float[Array, ""] = eqx.field(converter=_float, default=0.1)
    K_q: Float[Array, ""] = eqx.field(converter=_float, default=1.0)
    p_max: Float[Array, ""] = eqx.field(converter=_float, default=float(np.radians(15.0)))
    K_ff: Float[Array, ""] = eqx.field(converter=_float, default=0.75)
    K_p: Float[Array, ""] = eqx.field(converter=_float, default=0.5)
    K_phi: Float[Array, ""] = eqx.field(converter=_float, default=0.5)
    K_r: Float[Array, ""] = eqx.field(converter=_float, default=1.5)
    tau_washout_s: Float[Array, ""] = eqx.field(converter=_float, default=2.0)
    K_ny: Float[Array, ""] = eqx.field(converter=_float, default=2.0)
    pedal_rad: Float[Array, ""] = eqx.field(converter=_float, default=float(np.radians(10.0)))
    bank_limit_rad: Float[Array, ""] = eqx.field(converter=_float, default=float(np.radians(33.0)))
    K_return: Float[Array, ""] = eqx.field(converter=_float, default=0.5)
    K_gla: Float[Array, ""] = eqx.field(converter=_float, default=0.0)
    tau_sensor_s: Float[Array, ""] = eqx.field(converter=_float, default=0.05)


class LawState(eqx.Module):
    """`State.control` of `ControlLaws`: surface `deflection (C,)` [rad]
    (the actuators), the filtered load factors `n_filtered (3,)`, the
    integral of the load factor error [g s], the bank angle reference [rad]
    and the yaw damper's washout state [rad/s]."""

    deflection: Float[Array, " C"]
    n_filtered: Float[Array, "3"]
    n_integral: Float[Array, ""]
    bank_reference: Float[Array, ""]
    washout: Float[Array, ""]


class ControlLaws(AbstractFlightControl):
    """The example laws of the module docs with their actuators. Build with
    `control_laws(trim, ...)`."""

    gains: LawGains
    actuators: Actuators
    allocation: Float[Array, "C 4"]
    trim_deflection: Float[Array, " C"]
    pilot: ControlSchedule
    n_trim: Float[Array, "3"]
    rates_trim: Float[Array, "3"]
    sensor_row: int = eqx.field(static=True)

    def initial_state(self) -> LawState:
        zero = jnp.zeros(())
        return LawState(self.trim_deflection, self.n_trim, zero, zero, zero)

    def flown_by(self, pilot: ControlSchedule) -> "ControlLaws":
        """The same laws with the pilot's inputs `pilot` (3 columns: `PILOT`)."""
        if pilot.values.shape[-1] != len(PILOT):
            raise ValueError(f"ControlLaws.flown_by: the pilot schedule has {pilot.values.shape[-1]} columns, "
                             f"expected {len(PILOT)} {PILOT}")
        return eqx.tree_at(lambda c: c.pilot, self, pilot)

    def _laws(self, t, state: State, system: EOMSystem):
        g, c = self.gains, state.control
        stick_pitch, stick_roll, pedal = self.pilot(t)
        s = Sensors(system, state, self.sensor_row)
        p, q, r = s.rates() - self.rates_trim
        phi, theta, _ = s.attitude()
        bank = 1.0 / jnp.cos(smooth_clip(phi, -1.2, 1.2, 0.02)) - 1.0  # a level turn's n, to 69 deg
        n_error = self.n_trim[2] + g.dn_max * stick_pitch + bank - c.n_filtered[2]
        p_command = g.p_max * stick_roll
        r_turn = STANDARD_GRAVITY * jnp.sin(phi) * jnp.cos(theta) / s.airspeed()
        r_washed = r - r_turn - c.washout
        commands = jnp.stack([
            -(g.K_n * n_error + g.K_i * c.n_integral) + g.K_q * q,
            g.K_ff * p_command + g.K_p * (p_command - p) + g.K_phi * (c.bank_reference - phi),
            g.K_r * r_washed + g.K_ny * (c.n_filtered[1] - self.n_trim[1]) + g.pedal_rad * pedal,
            g.K_gla * (c.n_filtered[2] - self.n_trim[2]),
        ])
        phi_ref = c.bank_reference
        excess = phi_ref - smooth_clip(phi_ref, -g.bank_limit_rad, g.bank_limit_rad, float(np.radians(1.0)))
        rates = dict(n_integral=n_error, bank_reference=p_command - g.K_return * excess,
                     washout=(r - r_turn - c.washout) / g.tau_washout_s)
        return commands, rates

    def surface_commands(self, t, state: State, system: EOMSystem) -> Float[Array, " C"]:
        """What the laws command each surface [rad] (before the actuators)."""
        return self._surfaces(self._laws(t, state, system)[0])

    def _surfaces(self, commands) -> Float[Array, " C"]:
        return self.trim_deflection + self.allocation @ commands

    def deflection(self, t, state: State) -> Float[Array, " C"]:
        return state.control.deflection

    def deflection_rate(self, t, state: State, system: EOMSystem) -> Float[Array, " C"]:
        return self.actuators.rate(state.control.deflection, self.surface_commands(t, state, system))

    def state_rate(self, t, state: State, system: EOMSystem, accelerations, gravity_b) -> LawState:
        commands, rates = self._laws(t, state, system)
        measured = Sensors(system, state, self.sensor_row, accelerations, gravity_b).load_factor()
        c = state.control
        return LawState(
            deflection=self.actuators.rate(c.deflection, self._surfaces(commands)),
            n_filtered=(measured - c.n_filtered) / self.gains.tau_sensor_s,
            n_integral=rates["n_integral"],
            bank_reference=rates["bank_reference"],
            washout=rates["washout"],
        )

    def commands(self, t, state: State, system: EOMSystem) -> dict[str, Float[Array, ""]]:
        commands = self._laws(t, state, system)[0]
        pilot = self.pilot(t)
        return {**{name: commands[i] for i, name in enumerate(COMMANDS)},
                **{name: pilot[i] for i, name in enumerate(PILOT)}}


def _allocation(trim: Trim) -> np.ndarray:
    """`(C, 4)`: each surface's gain per pitch, roll, yaw and gla command."""
    condition = trim.condition
    setup, names = condition.model.control_setup, condition.aero.control_names
    if setup is None:
        raise ValueError(f"control_laws: model {condition.model.name!r} has no ControlSetup: the laws do not know "
                         "which surfaces pitch, roll and yaw the aircraft")
    roll = setup.gains("roll", names)
    return np.stack([setup.gains("pitch", names), roll, setup.gains("yaw", names), -np.abs(roll)], axis=1)


def default_actuators(trim: Trim) -> Actuators:
    """Servos of a transport's surfaces: bandwidth 25 rad/s and rate limit
    40 deg/s (elevator 30 deg/s, a trimmable stabiliser 0.5 deg/s), the
    deflection limits of the model's `ControlSetup` (else +-25 deg)."""
    condition = trim.condition
    setup, names = condition.model.control_setup, condition.aero.control_names
    trimmed = set() if setup is None else {n for n, _ in setup.trim}
    pitch = set() if setup is None else {n for n, _ in setup.pitch}
    rate = [0.5 if n in trimmed else 30.0 if n in pitch else 40.0 for n in names]
    lower, upper = (np.full(len(names), -25.0), np.full(len(names), 25.0)) if setup is None else \
        setup.limits(names, 25.0)
    return Actuators(np.full(len(names), 25.0), np.radians(rate), np.radians(lower), np.radians(upper))


def control_laws(trim: Trim, *, gains: LawGains | None = None, actuators: Actuators | None = None,
                 load_alleviation: bool = False, sensor_grid: int | None = None) -> ControlLaws:
    """The example laws (module docs) about `trim`, with no pilot input
    (`ControlLaws.flown_by` gives one; the maneuvers do).

    - `gains`: `LawGains` (default: its defaults, with `K_gla = 0.15` rad/g
      if `load_alleviation`).
    - `actuators`: default `default_actuators(trim)`.
    - `sensor_grid`: the grid id of the inertial sensors (default: the grid
      in the symmetry plane nearest the c.g.).
    """
    condition = trim.condition
    system = condition.eom
    gains = LawGains(K_gla=0.15 if load_alleviation else 0.0) if gains is None else gains
    actuators = default_actuators(trim) if actuators is None else actuators
    structure = condition.model.structure
    if sensor_grid is None:
        pos = np.asarray(structure.position)
        cg = np.asarray(system.tensors.center_of_gravity(trim.state.eta))
        distance = np.linalg.norm(pos - cg, axis=1) + np.where(np.abs(pos[:, 1]) < 1e-6, 0.0, np.inf)
        row = int(np.argmin(distance))
    else:
        row = int(structure.index_of([sensor_grid])[0])
    y = trim.state
    # The trim is steady in body axes: no accelerations, so the sensor reads
    # the trim's load factor; the filter starts there.
    zero = (jnp.zeros(3), jnp.zeros(3), jnp.zeros_like(y.eta))
    g_b = body_to_earth(y.quaternion).T @ jnp.array([0.0, 0.0, STANDARD_GRAVITY])
    sensors = Sensors(system, y, row, zero, g_b)
    pilot = ControlSchedule(np.array([0.0, 1.0]), np.zeros((2, len(PILOT))))
    return ControlLaws(gains, actuators, jnp.asarray(_allocation(trim)), jnp.asarray(trim.controls),
                       pilot, sensors.load_factor(), sensors.rates(), row)
