"""`flexjax gust-sweep` and `flexjax envelope`: the CS 25.341(a) gust
campaign of the generic transport as one job (gusts over gradient x
direction x altitude x mass case, swept, enveloped and plotted), and the
envelope and figures of any sweep file."""

import pathlib

import equinox as eqx
import numpy as np

from .._batch._file import SweepFile
from .._batch._sweep import sweep
from .._errors import InputError
from ..cases import gust_encounter
from ..cases._condition import FlightCondition
from ..cases._trim import trim
from ..models import MASS_CASES, RIGHT_WING_STATIONS, transport_aero_correction, transport_mass_case
from ._plots import correlated_loads, spanwise_envelope

# A campaign's ten gust gradients, 9 to 107 m (CS 25.341(a)(2): enough of
# them to find the critical one), about evenly spaced in H^(1/2).
CAMPAIGN_GRADIENTS = (9.0, 15.0, 22.0, 30.0, 40.0, 50.0, 62.0, 76.0, 91.0, 107.0)
# Balanced maneuvers of CS 25.337 at each design speed: n_z = 2.5 from V_A
# to V_D, -1 from V_A to V_C, falling linearly to 0 at V_D. At V_B the
# campaign flies gusts only (CS 25.341(a)(5)(i)), at V_A maneuvers only.
MANEUVER_LOAD_FACTORS = {"VA": (2.5, -1.0), "VB": (), "VC": (2.5, -1.0), "VD": (2.5, 0.0), "fixed": (2.5, -1.0)}
GUST_SPEEDS = ("VB", "VC", "VD", "fixed")
# CS 25.349(a) rolls from 2/3 of the positive maneuvering load factor and
# 25.351 yaw from 1 g, to either side, at V_A, V_C and V_D. Open loop the
# command sizes are set per speed: at V_A the full aileron travel (25 deg)
# and 10 deg of rudder, 15 and 10 deg at V_C, half of those at V_D
# (25.349(a)(2) asks a third of the V_C roll rate at V_D; a rudder limiter
# halves the travel). A limiter of the class leaves more rudder at V_A, but
# the transport sideslips 1.2-1.5 deg per deg of rudder, and beyond 10 deg
# the ailerons cannot hold its wings level against the dihedral effect. The
# open-loop yaws hold the wings level (`hold_wings_level`).
# Through the example control laws (`flight_control`) the pilot's stick and
# pedal take full travel at V_A and V_C, half at V_D (`PILOT_INPUTS`): the
# roll-rate law gives the same rate at V_A and V_C.
ROLL_LOAD_FACTOR = 2.5 * 2 / 3
LATERAL_COMMANDS_DEG = {"VA": (25.0, 10.0), "VC": (15.0, 10.0), "VD": (7.5, 5.0), "fixed": (15.0, 10.0)}
PILOT_INPUTS = {"VA": (1.0, 1.0), "VC": (1.0, 1.0), "VD": (0.5, 0.5), "fixed": (1.0, 1.0)}
SPEEDS = ("VA", "VB", "VC", "VD")
# At V_A the 2.5 g maneuver is at C_L,max by definition (CS 25.335(c)): the
# linear panels reach that lift at 15-16 deg (the tail's download and the
# elastic wash-out add to the rigid 14 deg), so the campaign's trims accept
# up to 18 deg; `trim`'s own default is 15.
ALPHA_LIMIT_DEG = 18.0
PARAMETERS = ("kind", "gradient_m", "lateral", "negative", "altitude_m", "mass_case", "cg", "speed", "mach",
              "trim_load_factor")


def campaign_cases(*, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0), mass_cases=("mtow", "mzfw"),
                   mach: float = 0.6, speeds=None, cgs=("mid",), maneuvers: bool = False,
                   aero_mesh: str = "default", n_modes: int = 20, quasi_steady: bool = False,
                   flight_control: str | None = None, say=print):
    """The cases of a CS-25 loads campaign of the generic transport: for
    every mass case, c.g. variant (`cgs`: "mid", "forward", "aft"; a mass
    case without payload has one loading, flown once), altitude and speed a
    1 g trim (stabiliser), then vertical and lateral, positive and negative
    1-cos gusts of every gradient (CS 25.341(a)), and with `maneuvers` the
    balanced maneuvers of CS 25.337 at that speed (`MANEUVER_LOAD_FACTORS`:
    n_z 2.5 and -1 at V_A and V_C, 2.5 and 0 at V_D), trimmed with the
    elevator at the stabiliser's 1 g setting, and the CS 25.349 roll (from
    n_z 1.67, to starboard and to port) and 25.351 yaw (nose left and
    right) maneuvers (`LATERAL_COMMANDS_DEG`), the yaws with the wings held
    level (`flexjax.control.hold_wings_level`). All cases carry a gust
    (still air for the maneuvers), the same controller and schedules padded
    to one length, so that they stack into one sweep.

    `speeds=None` flies every altitude at `mach`; `speeds` from `SPEEDS`
    ("VA", "VB", "VC", "VD") at the design speeds: V_C/M_C and V_D/M_D of
    `flexjax.models.DESIGN_SPEEDS`, V_A and V_B of CS 25.335(c), (d) from
    each mass case's stall speed (`flexjax.cases.low_speeds` with
    `TRANSPORT_CL_MAX`), each not above V_C. Gusts fly at V_B, V_C and V_D
    (`U_ref` with the flight profile alleviation `F_g` of the model's
    weights at V_B and V_C, half of it at V_D: CS 25.341(a)(5)); maneuvers
    at V_A, V_C and V_D.

    Aerodynamics are unsteady (DLM once per Mach number, a nodal RFA with
    input states per mass case, c.g. and Mach: `fit_model_rfa(...,
    nodal=True)`) unless `quasi_steady`.

    `flight_control`: `None` (open loop, controls fixed in the gusts), "laws"
    (every case flown through `flexjax.control.control_laws` of its trim:
    the gusts with the stick at rest, the rolls and yaws by stick and
    pedal, `PILOT_INPUTS`) or "gla" (the same with load alleviation).

    A point the aircraft cannot trim at (`TrimError`) is reported and left
    out. **Returns:** `(cases, parameters, models)`: the parameters of
    `PARAMETERS` per case (`kind` 0 gust, 1 balanced maneuver, 2 roll, 3
    yaw, `negative` the port side for a roll or yaw; `mass_case`,
    `cg`, `speed` indices into the arguments), and the model of every
    (mass case, c.g.) in order.
    """
    import time

    from ..aero._aic import dlm_aic
    from ..aero._gust import flight_profile_alleviation
    from ..aero._model_rfa import fit_model_rfa
    from ..aero._rfa import default_reduced_frequencies
    from ..cases import balanced_maneuver, roll_maneuver, still_air, yaw_maneuver
    from ..cases._trim import TrimError
    from ..control import control_laws, hold_wings_level
    from ..models import MAX_OPERATING_ALTITUDE_M, WEIGHTS_KG

    if flight_control not in (None, "laws", "gla"):
        raise ValueError(f"campaign: flight_control = {flight_control!r}: None, 'laws' or 'gla'")
    if speeds is not None and not set(speeds) <= set(SPEEDS):
        raise InputError(f"campaign: speeds = {speeds!r}: choose from {SPEEDS}")
    if speeds is not None and not maneuvers and not set(speeds) & set(GUST_SPEEDS):
        raise InputError(f"campaign: speeds = {speeds!r} without maneuvers flies nothing (V_A has maneuvers only): "
                         "add a gust speed (VB, VC, VD) or the maneuvers")
    cases, params, models = [], {k: [] for k in PARAMETERS}, []
    aics, dlms, sensor = {}, {}, None
    w = WEIGHTS_KG
    for im, mass in enumerate(mass_cases):
        # No payload: the c.g. variants are one loading, flown once (as "mid" where it is asked).
        one = cgs.index("mid") if "mid" in cgs else 0
        for ic, cg in enumerate(cgs):
            if MASS_CASES[mass][1] == 0.0 and ic != one:
                say(f"{mass}: no payload, so no c.g. variant {cg!r}; flown once, as c.g. {cgs[one]!r}")
                continue
            model = transport_mass_case(mass, n_modes=n_modes, aero_mesh=aero_mesh, cg=cg)
            models.append(model)
            rfas = {}
            for altitude in altitudes:
                f_g = float(flight_profile_alleviation(w["mtow"], w["mlw"], w["mzfw"], MAX_OPERATING_ALTITUDE_M,
                                                       altitude))
                for i_speed, speed in enumerate(speeds or ("fixed",)):
                    m = mach if speeds is None else _design_mach(speed, model, altitude)
                    alleviation = 1.0 if speeds is None else f_g * (0.5 if speed == "VD" else 1.0)
                    loads = transport_aero_correction(model, m, altitude)
                    gusts = speed in GUST_SPEEDS
                    rolls_and_yaws = maneuvers and speed in LATERAL_COMMANDS_DEG
                    load_factors = ((1.0,) if gusts or rolls_and_yaws else ()) + (
                        MANEUVER_LOAD_FACTORS[speed] + ((ROLL_LOAD_FACTOR,) if rolls_and_yaws else ())
                        if maneuvers else ())
                    for n_z in dict.fromkeys(load_factors):
                        # One influence matrix per Mach number, shared by every mass case and load factor.
                        condition = FlightCondition(model, m, altitude, load_factor=n_z, extra_loads=loads,
                                                    aic=aics.get(m))
                        aics.setdefault(m, condition.aero.Q)
                        if not quasi_steady and m not in rfas:
                            k = default_reduced_frequencies() / (0.5 * model.aero.chord_m)
                            t0 = time.perf_counter()
                            if m not in dlms:
                                dlms[m] = dlm_aic(model.aero.panels, m, k)
                            rfas[m] = fit_model_rfa(model, condition.aero, Q_k=dlms[m], nodal=True)
                            say(f"unsteady aerodynamics, {mass} {cg} c.g., Mach {m:.3f}: DLM and RFA in "
                                f"{time.perf_counter() - t0:.1f} s, max fit error {float(rfas[m].error.max()):.4f}")
                        rfa = None if quasi_steady else rfas[m]
                        try:
                            tr = trim(condition, alpha_limit_deg=ALPHA_LIMIT_DEG)
                        except TrimError as error:
                            say(f"left out: {mass} {cg} c.g. at {altitude:.0f} m, {speed}: {error}")
                            continue
                        U = float(condition.airspeed)
                        say(f"trim {mass} {cg} c.g. at {altitude:.0f} m, {speed} Mach {m:.3f}, n_z {n_z:g}: alpha "
                            f"{np.degrees(float(tr.alpha)):.2f} deg, stabiliser {np.degrees(float(tr.stabiliser)):.2f}, "
                            f"elevator {np.degrees(float(tr.pitch)):.2f} deg, {U:.1f} m/s")
                        common = dict(altitude_m=altitude, mass_case=im, cg=ic, speed=i_speed, mach=m,
                                      trim_load_factor=n_z)
                        # One sensor grid for every case, so that the cases stack.
                        laws = None if flight_control is None else control_laws(
                            tr, load_alleviation=flight_control == "gla", sensor_grid=sensor)
                        if laws is not None and sensor is None:
                            sensor = int(model.structure.grid_id[laws.sensor_row])
                        fc = {} if laws is None else {"flight_control": laws}
                        if n_z == ROLL_LOAD_FACTOR:
                            aileron, stick = LATERAL_COMMANDS_DEG[speed][0], PILOT_INPUTS[speed][0]
                            for negative in (False, True):
                                cases.append(roll_maneuver(tr, aileron_deg=-aileron if negative else aileron,
                                                           gust=still_air(tr), label="roll", rfa=rfa,
                                                           **fc, **({} if laws is None else {"stick": stick})))
                                _append(params, kind=2, gradient_m=0.0, lateral=True, negative=negative, **common)
                            continue
                        if n_z != 1.0:
                            cases.append(balanced_maneuver(tr, duration=0.2, label="balanced", rfa=rfa, **fc))
                            _append(params, kind=1, gradient_m=0.0, lateral=False, negative=n_z < 0, **common)
                            continue
                        if rolls_and_yaws:
                            rudder, pedal = LATERAL_COMMANDS_DEG[speed][1], PILOT_INPUTS[speed][1]
                            for negative in (False, True):
                                cases.append(yaw_maneuver(tr, rudder_deg=-rudder if negative else rudder,
                                                          gust=still_air(tr), label="yaw", rfa=rfa,
                                                          **fc, **({} if laws is None else {"stick": pedal})))
                                _append(params, kind=3, gradient_m=0.0, lateral=True, negative=negative, **common)
                        for H in gradients if gusts else ():
                            for lateral in (False, True):
                                for negative in (False, True):
                                    cases.append(gust_encounter(tr, gradient_m=H, lateral=lateral, negative=negative,
                                                                alleviation=alleviation, label="gust", rfa=rfa,
                                                                duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0, **fc))
                                    _append(params, kind=0, gradient_m=H, lateral=lateral, negative=negative,
                                            **common)
    # A chunk of a sweep runs as long as its longest case: cases of like
    # duration side by side (gusts, balanced maneuvers, rolls, yaws), not a
    # yaw in every chunk. The order is the sweep file's.
    order = sorted(range(len(cases)), key=lambda i: float(cases[i].t_end))
    cases = [cases[i] for i in order]
    params = {k: [v[i] for i in order] for k, v in params.items()}
    if cases:
        n_times = max(c.schedule.times.shape[0] for c in cases)
        cases = [eqx.tree_at(lambda c: c.schedule, c, c.schedule.padded(n_times)) for c in cases]
    if cases and flight_control is None:
        # Open loop the yaws hold the wings level (CS 25.351 assumes it; left
        # alone the sideslip rolls the aircraft over), so every case carries
        # the same controller, with zero gains where it flies open loop.
        cases = [hold_wings_level(c, **({} if kind == 3 else {"K_phi": 0.0, "K_p": 0.0}))
                 for c, kind in zip(cases, params["kind"])]
    if cases and flight_control is not None:  # the pilots' schedules too
        n_times = max(c.flight_control.pilot.times.shape[0] for c in cases)
        cases = [eqx.tree_at(lambda c: c.flight_control.pilot, c, c.flight_control.pilot.padded(n_times))
                 for c in cases]
    return cases, params, models


def _design_mach(speed: str, model, altitude_m: float) -> float:
    """Mach number of design speed `speed` ("VA", "VB", "VC", "VD") of the
    transport in mass case `model` at `altitude_m`."""
    from ..aero._atmosphere import isa
    from ..cases import low_speeds
    from ..models import DESIGN_SPEEDS, TRANSPORT_CL_MAX, TRANSPORT_LIFT_SLOPE

    if speed in ("VC", "VD"):
        return float(DESIGN_SPEEDS.mach(speed, altitude_m))
    low = low_speeds(DESIGN_SPEEDS, float(model.structure.total_mass), model.aero.area_m2, model.aero.chord_m,
                     cl_max=TRANSPORT_CL_MAX, lift_slope=TRANSPORT_LIFT_SLOPE, altitude_m=altitude_m)
    return float(low[speed.lower() + "_tas"]) / float(isa(altitude_m).speed_of_sound)


def _append(params: dict, **values) -> None:
    for k, v in values.items():
        params[k].append(v)


def run_gust_sweep(out_dir, *, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0),
                   mass_cases=("mtow", "mzfw"), mach: float = 0.6, speeds=None, cgs=("mid",),
                   maneuvers: bool = False, aero_mesh: str = "default", n_modes: int = 20, chunk_size: int = 16,
                   dt: float = 5e-3, quasi_steady: bool = False, restart: bool = False,
                   flight_control: str | None = None, say=print) -> dict:
    """Sweep the campaign of `campaign_cases` (same arguments); write
    `sweep.h5` (sweep with the model of every mass case and c.g., envelope)
    and figures. The parameter `speed` is the index into `speeds` (0 for a
    fixed Mach). A `sweep.h5` of other cases is refused unless `restart`."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.h5"
    cases, params, models = campaign_cases(gradients=gradients, altitudes=altitudes, mass_cases=mass_cases,
                                           mach=mach, speeds=speeds, cgs=cgs, maneuvers=maneuvers,
                                           aero_mesh=aero_mesh, n_modes=n_modes, quasi_steady=quasi_steady,
                                           flight_control=flight_control, say=say)
    if not cases:
        raise ValueError("the campaign has no case: no point of it could be trimmed (see the messages above)")
    kinds = np.bincount(np.asarray(params["kind"], dtype=int), minlength=4)
    say(f"{len(cases)} cases ({kinds[0]} gusts, {kinds[1]} balanced maneuvers, {kinds[2]} rolls, {kinds[3]} yaws), "
        f"chunks of {chunk_size}")
    result = sweep(cases, path, parameters=params, chunk_size=chunk_size, n_out=121, dt=dt, restart=restart)
    say(f"swept in {result['seconds']:.1f} s; failed cases: {result['failed']}")
    figures = write_envelope(path, out, stations=RIGHT_WING_STATIONS, say=say)
    return {**result, "figures": figures}


def write_envelope(path, out_dir, *, stations=None, correlated: str | None = None, say=print) -> list:
    """Envelope of a sweep file into its `/envelope` group, plus figures: the
    envelope (Fz, Mx) along `stations` (names, in order; default all) and
    correlated-load plots (Fz-My shear-torque, Mx-My bending-torque) at
    `correlated` (default the first of `stations`)."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = SweepFile.read(path)
    env = data.write_envelope()
    names = data.station_names
    chosen = data.station_index(list(stations) if stations is not None else names)
    root = data.station_index([correlated])[0] if correlated is not None else chosen[0]
    # Along the span where the file has the station points, else in order.
    x = data.station_points[chosen, 1] if data.station_points is not None else np.arange(len(chosen))
    figures = [spanwise_envelope(env, x, chosen, out / "station_envelope.png"),
               correlated_loads(data.station_loads, root, names[root], (2, 4), out / "potato_Fz_My.png", data.valid),
               correlated_loads(data.station_loads, root, names[root], (3, 4), out / "potato_Mx_My.png", data.valid)]
    critical = np.argsort(-np.abs(env["max"]["value"][:, 3]))[:5]
    say("largest bending moments Mx (max over cases and times):")
    for i in critical:
        nz = f"  n_z {env['max']['load_factor'][i, 3, 2]:5.2f}" if "load_factor" in env["max"] else ""
        say(f"  {names[i]:20s} Mx {env['max']['value'][i, 3] / 1e3:12.1f} kN m  case {env['max']['case'][i, 3]:4d}"
            f"  t {env['max']['time'][i, 3]:.2f} s{nz}")
    return [str(p) for p in figures]
