"""The load-case matrix of a campaign as data (`case_matrix`), narrowed by
the user (`CaseMatrix.select`), and made into cases that one `sweep`
flies (`campaign_cases`)."""

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from .._dynamics._resolution import SAMPLES, resolving_n_out
from .._errors import InputError
from ..aero._gust import GRADIENT_RANGE_M
from ..aero._model_rfa import fit_model_rfa
from ..cases._condition import FlightCondition
from ..cases._maneuvers import balanced_maneuver, gust_encounter, roll_maneuver, still_air, yaw_maneuver
from ..cases._trim import TrimError, trim
from ..control._laws import control_laws
from ..control._roll_hold import hold_wings_level
from ._aircraft import Aircraft
from ._rules import (
    CAMPAIGN_GRADIENTS,
    LATERAL_COMMANDS_DEG,
    PILOT_INPUTS,
    ROLL_LOAD_FACTOR,
    SPEEDS,
    design_mach,
    flies_gusts,
    flies_rolls_and_yaws,
    gust_alleviation,
    trim_load_factors,
)

KINDS = ("gust", "balanced", "roll", "yaw")
# The sweep file's parameters of a campaign's cases: `kind` the index into KINDS; `mass_case`, `cg`, `speed`
# indices into the matrix's axes.
PARAMETERS = ("kind", "gradient_m", "lateral", "negative", "altitude_m", "mass_case", "cg", "speed", "mach",
              "trim_load_factor")


@dataclasses.dataclass(frozen=True)
class LoadCase:
    """One case of the matrix: its `kind` (of `KINDS`), mass case and c.g.
    variant (names of the `Aircraft`), altitude [m], design `speed` ("VA",
    "VB", "VC", "VD", or "fixed"), its `mach`, the trim's `load_factor`,
    and for a gust its `gradient_m` [m]; `lateral` for a lateral gust,
    `negative` for a downward or port-side gust, a roll to port, a yaw
    nose right."""

    kind: str
    mass_case: str
    cg: str
    altitude_m: float
    speed: str
    mach: float
    load_factor: float
    gradient_m: float = 0.0
    lateral: bool = False
    negative: bool = False

    @property
    def label(self) -> str:
        """A name that says what the case is, e.g.
        `mtow-aft-h8000-VC-gust-lateral-neg-H30` (no '/': it is data, not a
        path)."""
        speed = f"M{self.mach:.3f}" if self.speed == "fixed" else self.speed
        what = {"gust": f"gust-{'lateral' if self.lateral else 'vertical'}{'-neg' if self.negative else ''}"
                        f"-H{self.gradient_m:g}",
                "balanced": f"balanced-n{self.load_factor:g}",
                "roll": f"roll-{'port' if self.negative else 'starboard'}",
                "yaw": f"yaw-{'right' if self.negative else 'left'}"}[self.kind]
        return f"{self.mass_case}-{self.cg}-h{self.altitude_m:g}-{speed}-{what}"

    @property
    def point(self) -> tuple:
        """The trimmed flight point the case starts from."""
        return (self.mass_case, self.cg, self.altitude_m, self.speed, self.mach, self.load_factor)


@dataclasses.dataclass(frozen=True)
class CaseMatrix:
    """The cases of a campaign (`cases`, in the order they are built) and
    its axes: the `mass_cases`, `cgs` and `speeds` asked (a sweep file's
    parameters index into them)."""

    cases: tuple[LoadCase, ...]
    mass_cases: tuple[str, ...]
    cgs: tuple[str, ...]
    speeds: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.cases)

    def select(self, where: Callable[[LoadCase], bool] | None = None, **equal) -> "CaseMatrix":
        """The cases for which `where(case)` holds and whose fields equal
        `equal` (a value, or a tuple of accepted values), e.g.
        `matrix.select(kind="gust", altitude_m=(0.0, 4000.0))`; the axes
        stay, so the parameters of a narrowed sweep mean the same."""
        fields = {f.name for f in dataclasses.fields(LoadCase)}
        unknown = set(equal) - fields
        if unknown:
            raise InputError(f"CaseMatrix.select: no field {sorted(unknown)}; a LoadCase has {sorted(fields)}")

        def keep(c: LoadCase) -> bool:
            for name, value in equal.items():
                accepted = value if isinstance(value, tuple) else (value,)
                if getattr(c, name) not in accepted:
                    return False
            return where is None or bool(where(c))

        return dataclasses.replace(self, cases=tuple(c for c in self.cases if keep(c)))


def case_matrix(aircraft: Aircraft, *, mass_cases=None, cgs=("mid",), altitudes=None, speeds=None,
                mach: float = 0.6, gradients=CAMPAIGN_GRADIENTS, maneuvers: bool = True,
                say=print) -> CaseMatrix:
    """The CS-25 load-case matrix of `aircraft` (module `_rules` for the
    rules): for every mass case (default all), c.g. variant (`cgs`; a mass
    case with one loading is flown once, as its own), altitude (default the
    aircraft's) and speed (`speeds` from "VA", "VB", "VC", "VD" at the
    design speeds; `None`: every altitude at `mach`), a trim per load factor
    (`trim_load_factors`), then vertical and lateral, positive and negative
    1-cos gusts of every gradient (V_B, V_C, V_D), and with `maneuvers` the
    balanced maneuvers (CS 25.337), the rolls (25.349) and the yaws
    (25.351). Builds each model once (the Mach numbers of V_A and V_B
    depend on its mass)."""
    mass_cases = aircraft.mass_cases if mass_cases is None else tuple(mass_cases)
    altitudes = aircraft.altitudes_m if altitudes is None else tuple(float(h) for h in altitudes)
    cgs = tuple(cgs)
    if speeds is not None and not set(speeds) <= set(SPEEDS):
        raise InputError(f"campaign: speeds = {speeds!r}: choose from {SPEEDS}")
    if speeds is not None and not maneuvers and not any(flies_gusts(s) for s in speeds):
        raise InputError(f"campaign: speeds = {speeds!r} without maneuvers flies nothing (V_A has maneuvers only): "
                         "add a gust speed (VB, VC, VD) or the maneuvers")
    if speeds is None and not 0.0 < float(mach) < 1.0:
        raise InputError(f"campaign: mach = {mach!r}: the panel aerodynamics need 0 < mach < 1")
    low, high = GRADIENT_RANGE_M
    if not all(low <= float(h) <= high for h in gradients):
        raise InputError(f"campaign: gradients = {gradients!r}: CS 25.341(a) gust gradients are {low:g}-{high:g} m")
    if not cgs:
        raise InputError("campaign: cgs is empty: give at least one c.g. variant")
    cases = []
    for mass in mass_cases:
        loadings = aircraft.loadings(mass)
        flown = [cg for cg in cgs if cg in loadings]
        if len(loadings) == 1:  # one loading: flown once, whatever the variants asked
            if loadings[0] not in cgs:
                say(f"{mass}: one loading ({loadings[0]!r}), flown once")
            flown = [loadings[0]]
        elif not flown:
            raise InputError(f"campaign: mass case {mass!r} has none of the c.g. variants {cgs}; it has {loadings}")
        for cg in flown:
            model = aircraft.model(mass, cg)
            for altitude in altitudes:
                for speed in speeds or ("fixed",):
                    m = float(mach) if speeds is None else design_mach(aircraft, model, speed, altitude)
                    point = dict(mass_case=mass, cg=cg, altitude_m=altitude, speed=speed, mach=m)
                    for n_z in trim_load_factors(speed, maneuvers):
                        if n_z == ROLL_LOAD_FACTOR:
                            cases += [LoadCase("roll", **point, load_factor=n_z, lateral=True, negative=side)
                                      for side in (False, True)]
                        elif n_z != 1.0:
                            cases.append(LoadCase("balanced", **point, load_factor=n_z, negative=n_z < 0))
                        else:
                            if flies_rolls_and_yaws(speed, maneuvers):
                                cases += [LoadCase("yaw", **point, load_factor=n_z, lateral=True, negative=side)
                                          for side in (False, True)]
                            cases += [LoadCase("gust", **point, load_factor=n_z, gradient_m=float(H), lateral=lat,
                                               negative=neg)
                                      for H in (gradients if flies_gusts(speed) else ())
                                      for lat in (False, True) for neg in (False, True)]
    return CaseMatrix(tuple(cases), mass_cases, cgs, tuple(speeds or ("fixed",)))


def campaign_cases(aircraft: Aircraft, matrix: CaseMatrix, *, quasi_steady: bool = False,
                   flight_control: str | None = None, say=print):
    """The cases of `matrix`, ready for one `flexjax.sweep`: each flight
    point trimmed once (stabiliser at 1 g, elevator at that setting in the
    balanced maneuvers), the aerodynamics unsteady (the DLM once per Mach
    number, a nodal RFA with input states per model and Mach:
    `fit_model_rfa(..., nodal=True)`) unless `quasi_steady`, and every case
    carrying a gust (still air for the maneuvers), the same controller and
    schedules padded to one length, so that they stack.

    `flight_control`: `None` (open loop, controls fixed in the gusts; the
    yaws hold the wings level, `flexjax.control.hold_wings_level`), "laws"
    (every case through `flexjax.control.control_laws` of its trim: the
    gusts with the stick at rest, the rolls and yaws by stick and pedal,
    `PILOT_INPUTS`) or "gla" (the same with load alleviation).

    A point the aircraft cannot trim at (`TrimError`) is reported and its
    cases left out. **Returns:** `(cases, parameters, models)`: cases in
    order of duration, each labelled `LoadCase.label`; the parameters of
    `PARAMETERS` per case; the model of every (mass case, c.g.) flown.
    """
    if flight_control not in (None, "laws", "gla"):
        raise InputError(f"campaign: flight_control = {flight_control!r}: None, 'laws' or 'gla'")
    cases, params, models, kinds = [], {k: [] for k in PARAMETERS}, [], []
    aics, conditions, rfas, trims, sensor = {}, {}, {}, {}, None
    for spec in matrix.cases:
        model = aircraft.model(spec.mass_case, spec.cg)
        if not any(model is m for m in models):
            models.append(model)
        if spec.point not in trims:
            trims[spec.point] = _trimmed(aircraft, model, spec, aics, conditions, say)
        tr = trims[spec.point]
        if tr is None:
            continue
        rfa = None
        if not quasi_steady:
            key = (spec.mass_case, spec.cg, spec.mach)
            if key not in rfas:
                t0 = time.perf_counter()  # (the DLM once per Mach number, the fit once: both kept on disk)
                rfas[key] = fit_model_rfa(model, tr.condition.aero, nodal=True)
                say(f"unsteady aerodynamics, {spec.mass_case} {spec.cg} c.g., Mach {spec.mach:.3f}: DLM and RFA in "
                    f"{time.perf_counter() - t0:.1f} s, max fit error {float(rfas[key].error.max()):.4f}")
            rfa = rfas[key]
        laws = None if flight_control is None else control_laws(tr, load_alleviation=flight_control == "gla",
                                                                sensor_grid=sensor)
        if laws is not None and sensor is None:  # one sensor grid for every case, so that the cases stack
            sensor = int(model.structure.grid_id[laws.sensor_row])
        fc = {} if laws is None else {"flight_control": laws}
        cases.append(_case(aircraft, spec, tr, rfa, fc, laws))
        kinds.append(KINDS.index(spec.kind))
        for name, value in (("kind", KINDS.index(spec.kind)), ("gradient_m", spec.gradient_m),
                            ("lateral", spec.lateral), ("negative", spec.negative), ("altitude_m", spec.altitude_m),
                            ("mass_case", matrix.mass_cases.index(spec.mass_case)),
                            ("cg", matrix.cgs.index(spec.cg) if spec.cg in matrix.cgs else 0),
                            ("speed", matrix.speeds.index(spec.speed)), ("mach", spec.mach),
                            ("trim_load_factor", spec.load_factor)):
            params[name].append(value)
    # A chunk of a sweep runs as long as its longest case: cases of like duration side by side (gusts,
    # balanced maneuvers, rolls, yaws), not a yaw in every chunk. The order is the sweep file's.
    order = sorted(range(len(cases)), key=lambda i: float(cases[i].t_end))
    cases = [cases[i] for i in order]
    params = {k: [v[i] for i in order] for k, v in params.items()}
    kinds = [kinds[i] for i in order]
    if cases:
        n_times = max(c.schedule.times.shape[0] for c in cases)
        # (replaced, not `eqx.tree_at`, which rebuilds every node: the cases of a trim keep sharing it)
        cases = [dataclasses.replace(c, schedule=c.schedule.padded(n_times)) for c in cases]
    if cases and flight_control is None:
        # Open loop the yaws hold the wings level (CS 25.351 assumes it; left alone the sideslip rolls the
        # aircraft over), so every case carries the same controller, with zero gains where it flies open loop.
        cases = [hold_wings_level(c, **({} if kind == 3 else {"K_phi": 0.0, "K_p": 0.0}))
                 for c, kind in zip(cases, kinds)]
    if cases and flight_control is not None:  # the pilots' schedules too
        n_times = max(c.flight_control.pilot.times.shape[0] for c in cases)
        cases = [dataclasses.replace(c, flight_control=dataclasses.replace(
            c.flight_control, pilot=c.flight_control.pilot.padded(n_times))) for c in cases]
    return cases, params, models


def output_count(cases, dt: float, *, at_least: int = 121) -> int:
    """The campaign's output times per case: `at_least`, or more where a
    case's shortest event (a short gust at high speed, a control ramp)
    needs them for 16 outputs within it (peaks within about 1.5 %,
    `flexjax/_dynamics/_resolution.py`), but no finer than the
    integration step `dt` [s]."""
    return max([int(at_least)] + [resolving_n_out(c, SAMPLES, step_s=dt) for c in cases])


def _trimmed(aircraft: Aircraft, model, spec: LoadCase, aics: dict, conditions: dict, say):
    """The trim of `spec`'s flight point, or `None` (reported) where there is none."""
    # One influence matrix per Mach number, shared by every mass case and load factor; one condition per
    # mass case, c.g., altitude and Mach number, trimmed at each load factor.
    point = spec.point[:-1]
    if point not in conditions:
        loads = aircraft.extra_loads(model, spec.mach, spec.altitude_m)
        conditions[point] = FlightCondition(model, spec.mach, spec.altitude_m, extra_loads=loads,
                                            aic=aics.get(spec.mach))
        aics.setdefault(spec.mach, conditions[point].aero.Q)
    condition = conditions[point].with_load_factor(spec.load_factor)
    where = f"{spec.mass_case} {spec.cg} c.g. at {spec.altitude_m:.0f} m, {spec.speed}"
    try:
        tr = trim(condition, alpha_limit_deg=aircraft.alpha_limit_deg)
    except TrimError as error:
        say(f"left out: {where}: {error}")
        return None
    say(f"trim {where} Mach {spec.mach:.3f}, n_z {spec.load_factor:g}: alpha {np.degrees(float(tr.alpha)):.2f} deg, "
        f"stabiliser {np.degrees(float(tr.stabiliser)):.2f}, elevator {np.degrees(float(tr.pitch)):.2f} deg, "
        f"{float(condition.airspeed):.1f} m/s")
    return tr


def _case(aircraft: Aircraft, spec: LoadCase, tr, rfa, fc: dict, laws):
    """The case of `spec` from its trim."""
    label, speed = spec.label, spec.speed
    if spec.kind == "roll":
        aileron, stick = LATERAL_COMMANDS_DEG[speed][0], PILOT_INPUTS[speed][0]
        return roll_maneuver(tr, aileron_deg=-aileron if spec.negative else aileron, gust=still_air(tr), label=label,
                             rfa=rfa, **fc, **({} if laws is None else {"stick": stick}))
    if spec.kind == "yaw":
        rudder, pedal = LATERAL_COMMANDS_DEG[speed][1], PILOT_INPUTS[speed][1]
        return yaw_maneuver(tr, rudder_deg=-rudder if spec.negative else rudder, gust=still_air(tr), label=label,
                            rfa=rfa, **fc, **({} if laws is None else {"stick": pedal}))
    if spec.kind == "balanced":
        return balanced_maneuver(tr, duration=0.2, label=label, rfa=rfa, **fc)
    U = float(tr.condition.airspeed)
    # One duration for the gusts of a point: the longest gradient's, so that they stack.
    return gust_encounter(tr, gradient_m=spec.gradient_m, lateral=spec.lateral, negative=spec.negative,
                          alleviation=gust_alleviation(aircraft, speed, spec.altitude_m), label=label, rfa=rfa,
                          duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0, **fc)
