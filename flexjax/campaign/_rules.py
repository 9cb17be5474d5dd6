"""The CS-25 rules a loads campaign applies, as small functions of an
`Aircraft` and a design speed: which trims and maneuvers fly at which
speed, the Mach number of each design speed, and the gust intensity.

- Balanced maneuvers, CS 25.337: `n_z` 2.5 from V_A to V_D, -1 from V_A to
  V_C falling linearly to 0 at V_D (`MANEUVER_LOAD_FACTORS`).
- Gusts, CS 25.341(a)(5): at V_B and V_C of `U_ref`, at V_D of half of it,
  each with the flight profile alleviation `F_g` of 25.341(a)(6); at V_B
  gusts only (25.341(a)(5)(i)), at V_A maneuvers only.
- Rolls, CS 25.349(a): from 2/3 of the positive maneuvering load factor,
  to either side, at V_A, V_C and V_D; yaws, CS 25.351, from 1 g, nose
  left and right, with the wings held level. Open loop the command sizes
  are set per speed (`LATERAL_COMMANDS_DEG`): the full aileron travel (25
  deg) and 10 deg of rudder at V_A, 15 and 10 deg at V_C, half of those at
  V_D (25.349(a)(2) asks a third of the V_C roll rate at V_D; a rudder
  limiter halves the travel). Through control laws the pilot's stick and
  pedal take full travel at V_A and V_C, half at V_D (`PILOT_INPUTS`).

A campaign at one fixed Mach number instead of the design speeds uses the
speed name "fixed": gusts of `U_ref` without alleviation, and the maneuvers
of V_C.
"""

import numpy as np

from ..aero._atmosphere import isa
from ..aero._gust import flight_profile_alleviation
from ..cases._speeds import low_speeds

SPEEDS = ("VA", "VB", "VC", "VD")
GUST_SPEEDS = ("VB", "VC", "VD", "fixed")
# Ten gust gradients, 9 to 107 m (CS 25.341(a)(2): enough of them to find the critical one), about evenly
# spaced in H^(1/2).
CAMPAIGN_GRADIENTS = (9.0, 15.0, 22.0, 30.0, 40.0, 50.0, 62.0, 76.0, 91.0, 107.0)
MANEUVER_LOAD_FACTORS = {"VA": (2.5, -1.0), "VB": (), "VC": (2.5, -1.0), "VD": (2.5, 0.0), "fixed": (2.5, -1.0)}
ROLL_LOAD_FACTOR = 2.5 * 2 / 3
# A rudder limiter of the class leaves more rudder at V_A, but the transport sideslips 1.2-1.5 deg per deg of
# rudder, and beyond 10 deg the ailerons cannot hold its wings level against the dihedral effect. Through the
# example control laws the roll-rate law gives the same rate at V_A and V_C (`PILOT_INPUTS`).
LATERAL_COMMANDS_DEG = {"VA": (25.0, 10.0), "VC": (15.0, 10.0), "VD": (7.5, 5.0), "fixed": (15.0, 10.0)}
PILOT_INPUTS = {"VA": (1.0, 1.0), "VC": (1.0, 1.0), "VD": (0.5, 0.5), "fixed": (1.0, 1.0)}


def flies_gusts(speed: str) -> bool:
    """Whether gusts fly at `speed` (CS 25.341(a)(5): V_B, V_C, V_D)."""
    return speed in GUST_SPEEDS


def flies_rolls_and_yaws(speed: str, maneuvers: bool) -> bool:
    """Whether the 25.349 rolls and 25.351 yaws fly at `speed` (V_A, V_C, V_D)."""
    return maneuvers and speed in LATERAL_COMMANDS_DEG


def trim_load_factors(speed: str, maneuvers: bool) -> tuple[float, ...]:
    """The load factors a campaign trims at, at `speed`: 1 g for the gusts
    and the yaws, the balanced maneuvers' (CS 25.337), and 2/3 of 2.5 g for
    the rolls (CS 25.349(a)); each once, in that order."""
    lateral = flies_rolls_and_yaws(speed, maneuvers)
    one = (1.0,) if flies_gusts(speed) or lateral else ()
    more = (MANEUVER_LOAD_FACTORS[speed] + ((ROLL_LOAD_FACTOR,) if lateral else ())) if maneuvers else ()
    return tuple(dict.fromkeys(one + more))


def design_mach(aircraft, model, speed: str, altitude_m: float) -> float:
    """Mach number of design speed `speed` ("VA", "VB", "VC", "VD") of
    `aircraft` in mass case `model` at `altitude_m`: V_C/M_C and V_D/M_D
    of its `DesignSpeeds`; V_A and V_B as the aircraft gives them (EAS), or
    else of CS 25.335(c), (d) from the mass case's stall speed
    (`flexjax.cases.low_speeds` with the aircraft's `cl_max` and
    `lift_slope`); each not above V_C."""
    if speed in ("VC", "VD"):
        return float(aircraft.design_speeds.mach(speed, altitude_m))
    if speed not in ("VA", "VB"):
        raise ValueError(f"design_mach: speed = {speed!r}: choose from {SPEEDS}")
    given = aircraft.va_eas_m_s if speed == "VA" else aircraft.vb_eas_m_s
    if given is not None:
        air = isa(altitude_m)
        tas = min(float(given) * float(np.sqrt(isa(0.0).density / air.density)),
                  float(aircraft.design_speeds.vc(altitude_m)))
        return tas / float(air.speed_of_sound)
    low = low_speeds(aircraft.design_speeds, float(model.structure.total_mass), model.aero.area_m2,
                     model.aero.chord_m, cl_max=aircraft.cl_max, lift_slope=aircraft.lift_slope, altitude_m=altitude_m)
    return float(low[speed.lower() + "_tas"]) / float(isa(altitude_m).speed_of_sound)


def gust_alleviation(aircraft, speed: str, altitude_m: float) -> float:
    """The factor on the design gust velocity at `speed`: `F_g` of CS
    25.341(a)(6) from the aircraft's weights and maximum operating altitude
    at V_B and V_C, half of it at V_D (25.341(a)(5)(ii)); 1 at a fixed Mach
    number."""
    if speed == "fixed":
        return 1.0
    w = aircraft.weights_kg
    f_g = float(flight_profile_alleviation(w["mtow"], w["mlw"], w["mzfw"], aircraft.max_operating_altitude_m,
                                           altitude_m))
    return f_g * (0.5 if speed == "VD" else 1.0)
