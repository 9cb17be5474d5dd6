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

    Lists of names give gain 1 to each. Names must be control surfaces of the
    model's panels (checked by `Model`), grids must exist (checked by
    `validate_model`).
    """

    pitch: tuple[tuple[str, float], ...] = eqx.field(static=True)
    roll: tuple[tuple[str, float], ...] = eqx.field(static=True, default=())
    yaw: tuple[tuple[str, float], ...] = eqx.field(static=True, default=())
    engine_grids: tuple[int, ...] = eqx.field(static=True, default=())

    def __init__(self, pitch, roll=(), yaw=(), engine_grids=()):
        self.pitch = _pairs(pitch, "pitch")
        self.roll = _pairs(roll, "roll")
        self.yaw = _pairs(yaw, "yaw")
        self.engine_grids = tuple(int(g) for g in np.atleast_1d(np.asarray(engine_grids, dtype=np.int64)))

    def __repr__(self) -> str:
        return (f"ControlSetup(pitch={dict(self.pitch)}, roll={dict(self.roll)}, yaw={dict(self.yaw)}, "
                f"engine_grids={list(self.engine_grids)})")

    def surfaces(self) -> tuple[str, ...]:
        """Every surface named by a command."""
        return tuple(dict.fromkeys(n for n, _ in self.pitch + self.roll + self.yaw))

    def gains(self, command: str, control_names: tuple[str, ...]) -> np.ndarray:
        """Deflection per unit `command` ("pitch", "roll", "yaw") of every
        control surface, in the order of `control_names` `(C,)` [rad/rad]."""
        pairs = {"pitch": self.pitch, "roll": self.roll, "yaw": self.yaw}[command]
        if not pairs:
            raise ValueError(f"the model's ControlSetup has no {command} surfaces; give ControlSetup({command}=...)")
        gains = np.zeros(len(control_names))
        for name, gain in pairs:
            if name not in control_names:
                raise ModelError(f"control_setup/{command}: no control surface {name!r}; the model has {control_names}")
            gains[control_names.index(name)] += gain
        return gains
