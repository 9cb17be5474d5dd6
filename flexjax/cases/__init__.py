"""Load cases: the operating point (`FlightCondition`), trim, and equinox
Modules that define a case's initial state and loads."""

from .._dynamics._case import AbstractCase as AbstractCase
from ._free_flight import FreeFlight as FreeFlight
from ._maneuvers import (
    ControlSchedule as ControlSchedule,
    Maneuver as Maneuver,
    balanced_maneuver as balanced_maneuver,
    checked_pitch_maneuver as checked_pitch_maneuver,
    gust_encounter as gust_encounter,
    roll_maneuver as roll_maneuver,
    still_air as still_air,
    yaw_maneuver as yaw_maneuver,
)
from ._speeds import DesignSpeeds as DesignSpeeds, low_speeds as low_speeds, stall_speed_eas as stall_speed_eas
from ._stability import longitudinal_stability as longitudinal_stability
