"""How a model is flown: which control surfaces answer the pitch, roll and
yaw commands, and where the engines push.

Trim and the CS-25 maneuvers read this from the model (`Model.control_setup`)
instead of assuming names, so any aircraft, embedded or imported, trims and
flies the same cases. Deflections are signed as in `flexjax.aero`: trailing
edge down on horizontal surfaces, trailing edge to port on a fin.
"""

import equinox as eqx
import numpy as np

from .._errors import ModelError


def _pairs(value, field: str) -> tuple[tuple[str, float], ...]:
    """`{name: gain}`, `[(name, gain), ...]` or `[name, ...]` (gain 1) as pairs."""
    items = value.items() if isinstance(value, dict) else value
    out = []
    for item in items:
        name, gain = (item, 1.0) if isinstance(item, str) else item
        if not np.isfinite(gain) or gain == 0.0:
            raise ModelError(f"control_setup/{field}: gain of {name!r} is {gain}; give a finite, non-zero gain")
        out.append((str(name), float(gain)))
    return tuple(out)


class ControlSetup(eqx.Module):
    """Control surfaces per command and the engine grids of a model.

    **Arguments:**

    - `pitch`: surfaces and gains of the pitch command, e.g.
      `{"elevator_right": 1.0, "elevator_left": 1.0}`: a command `d` [rad]
      deflects each surface by `gain * d`. Trim solves for `d`; the checked
      pitch maneuver schedules it (positive: trailing edge down, nose down).
    - `roll`: surfaces and gains of the roll command: `+1` rolls to
      starboard (right ailerons trailing edge up: gain -1 there, +1 on the
      left).
    - `yaw`: surfaces and gains of the yaw command: `+1` yaws nose left
      (rudder trailing edge to port).
    - `engine_grids`: grid ids where the thrust acts, along body x, shared
      equally.
    - `trim`: surfaces and gains that trim solves for, if not the pitch
      surfaces: e.g. an all-moving stabiliser (`{"stabiliser_right": 1,
      "stabiliser_left": 1}`), so that the elevator stays at zero in trim and
      the maneuvers move the elevator from there.
    - `limits_deg`: `{name: (min, max)}` deflection limits [deg] that trim
      respects (a `TrimError` names the surface when a trim needs more).

    Lists of names give gain 1 to each. Names must be control surfaces of the
    model's panels (checked by `Model`), grids must exist (checked by
    `validate_model`).
    """

    pitch: tuple[tuple[str, float], ...] = eqx.field(static=True)
    roll: tuple[tuple[str, float], ...] = eqx.field(static=True, default=())
    yaw: tuple[tuple[str, float], ...] = eqx.field(static=True, default=())
    engine_grids: tuple[int, ...] = eqx.field(static=True, default=())
    trim: tuple[tuple[str, float], ...] = eqx.field(static=True, default=())
    limits_deg: tuple[tuple[str, float, float], ...] = eqx.field(static=True, default=())

    def __init__(self, pitch, roll=(), yaw=(), engine_grids=(), trim=(), limits_deg=None):
        self.pitch = _pairs(pitch, "pitch")
        self.roll = _pairs(roll, "roll")
        self.yaw = _pairs(yaw, "yaw")
        self.engine_grids = tuple(int(g) for g in np.atleast_1d(np.asarray(engine_grids, dtype=np.int64)))
        self.trim = _pairs(trim, "trim")
        limits = []
        for name, (lo, hi) in dict(limits_deg or {}).items():
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ModelError(f"control_setup/limits_deg: {name!r} has ({lo}, {hi}); give finite min < max [deg]")
            limits.append((str(name), float(lo), float(hi)))
        self.limits_deg = tuple(limits)

    def __repr__(self) -> str:
        extra = (f", trim={dict(self.trim)}" if self.trim else "") + (
            f", limits_deg={ {n: (lo, hi) for n, lo, hi in self.limits_deg} }" if self.limits_deg else "")
        return (f"ControlSetup(pitch={dict(self.pitch)}, roll={dict(self.roll)}, yaw={dict(self.yaw)}, "
                f"engine_grids={list(self.engine_grids)}{extra})")

    def surfaces(self) -> tuple[str, ...]:
        """Every surface named by a command or a limit."""
        return tuple(dict.fromkeys([n for n, _ in self.pitch + self.roll + self.yaw + self.trim]
                                   + [n for n, _, _ in self.limits_deg]))

    def limits(self, control_names: tuple[str, ...], default_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """`(min, max)` deflection [deg] of every control surface, in the
        order of `control_names`; `-+default_deg` where no limit is given."""
        lo, hi = np.full(len(control_names), -default_deg), np.full(len(control_names), default_deg)
        for name, a, b in self.limits_deg:
            if name in control_names:
                lo[control_names.index(name)], hi[control_names.index(name)] = a, b
        return lo, hi

    def gains(self, command: str, control_names: tuple[str, ...]) -> np.ndarray:
        """Deflection per unit `command` ("pitch", "roll", "yaw", "trim") of
        every control surface, in the order of `control_names` `(C,)`
        [rad/rad]; "trim" is "pitch" unless `trim` names surfaces."""
        pairs = {"pitch": self.pitch, "roll": self.roll, "yaw": self.yaw, "trim": self.trim or self.pitch}[command]
        if not pairs:
            raise ValueError(f"the model's ControlSetup has no {command} surfaces; give ControlSetup({command}=...)")
        gains = np.zeros(len(control_names))
        for name, gain in pairs:
            if name not in control_names:
                raise ModelError(f"control_setup/{command}: no control surface {name!r}; the model has {control_names}")
            gains[control_names.index(name)] += gain
        return gains
