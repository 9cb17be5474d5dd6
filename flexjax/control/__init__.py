"""Flight control in the loop: a flight control system (EFCS) with its
actuators, flown inside the one vector field (theory §13).

`AbstractFlightControl` is the interface; `control_laws(trim)` builds the
example laws of a transport (`ControlLaws`: load-factor command, roll-rate
command with bank hold, yaw damper with turn coordination, load
alleviation), `Actuators` the smooth rate- and position-limited servos,
`Sensors` what an inertial sensor on the elastic structure reads.
`hold_wings_level(case)` flies a scheduled case with the wings held level
(`RollHold`: the pilot of a CS 25.351 yaw).
"""

from .._dynamics._flight_control import AbstractFlightControl as AbstractFlightControl
from ._actuators import Actuators as Actuators, smooth_clip as smooth_clip
from ._laws import (
    COMMANDS as COMMANDS,
    PILOT as PILOT,
    ControlLaws as ControlLaws,
    LawGains as LawGains,
    LawState as LawState,
    control_laws as control_laws,
    default_actuators as default_actuators,
)
from ._roll_hold import RollHold as RollHold, hold_wings_level as hold_wings_level
from ._sensors import Sensors as Sensors
