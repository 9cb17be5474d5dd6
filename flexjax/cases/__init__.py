"""Load cases: equinox Modules that define the initial state and loads."""

from .._dynamics._case import AbstractCase as AbstractCase
from ._free_flight import FreeFlight as FreeFlight
from ._maneuvers import (
    ControlSchedule as ControlSchedule,
    Maneuver as Maneuver,
    checked_pitch_maneuver as checked_pitch_maneuver,
    gust_encounter as gust_encounter,
    roll_maneuver as roll_maneuver,
    yaw_maneuver as yaw_maneuver,
)
