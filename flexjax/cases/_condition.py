"""The operating point: one mass case at one Mach number, altitude and load
factor, with everything derived from it built once.

A `FlightCondition` holds the model (the mass case), the flight numbers,
the derived true airspeed, the model's `EOMSystem` and `AeroSystem`, the
resolved trim controls and engine grids of its `ControlSetup`, and extra
steady loads that trim and every case flown from it share (e.g. an
aerodynamic correction table). `flexjax.trim(condition)` gives a `Trim`
that keeps its condition, and every maneuver or gust flown from the trim
takes its aerodynamics from there: a case cannot be paired with another
model's aerodynamics.
"""

import copy
import warnings

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._dynamics._eom import EOMSystem
from .._errors import InputError
from .._forcing import AbstractLoads
from .._model._model import Model
from ..aero._atmosphere import ALTITUDE_RANGE_M, isa
from ..aero._forces import AeroSystem, Thrust

_f64 = lambda x: jnp.asarray(x, dtype=float)


def _check_load_factor(load_factor) -> None:
    if not np.isfinite(float(load_factor)):
        raise InputError(f"FlightCondition: load_factor = {load_factor}: must be finite")


class FlightCondition(eqx.Module):
    """A mass case at a flight condition (see module docs).

    **Arguments:**

    - `model`: the `Model` (one mass case).
    - `mach` [-], `altitude_m` [m] (ISA): the Mach number of the
      aerodynamics (the influence matrices); the true airspeed is `mach`
      times the speed of sound at `altitude_m` unless given.
    - `airspeed_m_s` [m/s TAS] or `eas_m_s` [m/s EAS]: fly this speed on
      `mach`'s aerodynamics instead, the standard set-up of loads tools
      (e.g. 70 m/s on Mach 0.27 influence matrices). The speed must be
      subsonic at `altitude_m`; a Mach number that differs from the
      aerodynamics' by more than 0.1 is warned of (compressibility then
      differs noticeably from the speed flown).
    - `load_factor`: `n_z` [-] of the trim (1: level flight; the paper's roll
      maneuver starts from a 1.67 g pull-up).
    - `extra_loads`: further steady loads in trim and in every case, e.g.
      `flexjax.models.transport_aero_correction(model, mach, altitude_m)`.
    - `aic`: the steady panel influence matrix `Q (P, P)` to use instead of
      computing it (panelaero VLM at `mach`).

    **Fields** (derived once): `airspeed` [m/s], `eom` (`EOMSystem`), `aero`
    (`AeroSystem`, `None` for a model without panels), `pitch_gains (C,)`
    (deflection of each control surface per unit trim command: the model's
    `ControlSetup.trim` surfaces, else its pitch surfaces),
    `elevator_gains (C,)` (per unit pitch command, where the setup has
    separate trim surfaces, else `None`) and `engine_rows (E,)` (grid rows of the
    engines), both `None` without a `ControlSetup`.

    Numbers are arrays, so conditions of one model at several altitudes or
    speeds stack along a case axis in a sweep.
    """

    model: Model
    mach: Float[Array, ""] = eqx.field(converter=_f64)
    altitude_m: Float[Array, ""] = eqx.field(converter=_f64)
    load_factor: Float[Array, ""] = eqx.field(converter=_f64)
    airspeed: Float[Array, ""]
    eom: EOMSystem
    aero: AeroSystem | None
    pitch_gains: Float[Array, " C"] | None
    elevator_gains: Float[Array, " C"] | None
    engine_rows: Int[Array, " E"] | None
    extra_loads: AbstractLoads | None

    def __init__(self, model: Model, mach: float, altitude_m: float = 0.0, *, load_factor: float = 1.0,
                 extra_loads: AbstractLoads | None = None, aic=None, airspeed_m_s: float | None = None,
                 eas_m_s: float | None = None):
        if not isinstance(model, Model):
            raise TypeError(f"FlightCondition: model must be a flexjax.Model, got {type(model).__name__}")
        if not 0.0 < float(mach) < 1.0:
            raise InputError(f"FlightCondition: mach = {mach}: subsonic panel methods need 0 < mach < 1")
        low, high = ALTITUDE_RANGE_M
        if not low <= float(altitude_m) <= high:
            raise InputError(f"FlightCondition: altitude_m = {altitude_m}: the ISA model holds for "
                             f"{low:g}..{high:g} m (geopotential altitude, metres)")
        _check_load_factor(load_factor)
        self.model = model
        self.mach, self.altitude_m, self.load_factor = mach, altitude_m, load_factor
        self.airspeed = _airspeed(mach, altitude_m, airspeed_m_s, eas_m_s)
        self.eom = EOMSystem.from_model(model)
        self.aero = None if model.aero is None else AeroSystem.from_model(model, float(mach), Q=aic)
        setup = model.control_setup
        if setup is None or self.aero is None:
            self.pitch_gains = self.elevator_gains = self.engine_rows = None
        else:
            self.pitch_gains = jnp.asarray(setup.gains("trim", self.aero.control_names))
            self.elevator_gains = jnp.asarray(setup.gains("pitch", self.aero.control_names)) if setup.trim else None
            self.engine_rows = jnp.asarray(model.structure.index_of(list(setup.engine_grids)), dtype=int)
        self.extra_loads = extra_loads

    def with_load_factor(self, load_factor: float) -> "FlightCondition":
        """The same condition trimmed at another `load_factor` `n_z` [-]:
        the systems and influence matrices are kept, not built again."""
        _check_load_factor(load_factor)
        # A shallow copy with one field set: `eqx.tree_at` would rebuild every node (the systems' too), and the
        # cases of a sweep tell shared parts apart by object.
        new = copy.copy(self)
        object.__setattr__(new, "load_factor", _f64(load_factor))
        return new

    def with_model(self, model: Model) -> "FlightCondition":
        """The same condition for another design of the same model (same
        grids, panels and controls): `eom` and the aerodynamic projection are
        rebuilt from `model`, the influence matrix kept. Traceable, for
        `jax.grad` with respect to the model."""
        aero = None if self.aero is None else AeroSystem.from_model(model, self.aero.mach, Q=self.aero.Q)
        new = eqx.tree_at(lambda c: (c.model, c.eom), self, (model, EOMSystem.from_model(model)))
        return new if aero is None else eqx.tree_at(lambda c: c.aero, new, aero)

    def thrust(self, thrust_N) -> Thrust:
        """Total thrust `thrust_N` [N] along body x, shared equally by the engines."""
        if self.engine_rows is None:
            raise ValueError(_no_setup(self.model, "thrust"))
        e = self.engine_rows.shape[0]
        t = jnp.asarray(thrust_N, dtype=float)
        return Thrust(self.engine_rows, jnp.tile(jnp.stack([t / e, jnp.zeros_like(t), jnp.zeros_like(t)]), (e, 1)))

    def __repr__(self) -> str:
        return (f"FlightCondition({self.model.name!r}, mach={float(self.mach):g}, altitude_m={float(self.altitude_m):g}, "
                f"load_factor={float(self.load_factor):g}, airspeed={float(self.airspeed):.2f} m/s)")


def _airspeed(mach, altitude_m, airspeed_m_s, eas_m_s) -> Float[Array, ""]:
    """The true airspeed [m/s] of a condition (`FlightCondition`'s arguments)."""
    air = isa(altitude_m)
    if airspeed_m_s is None and eas_m_s is None:
        return _f64(mach) * air.speed_of_sound
    if airspeed_m_s is not None and eas_m_s is not None:
        raise InputError("FlightCondition: give airspeed_m_s (TAS) or eas_m_s, not both")
    name, given = ("airspeed_m_s", airspeed_m_s) if airspeed_m_s is not None else ("eas_m_s", eas_m_s)
    if not (np.isfinite(float(given)) and float(given) > 0):
        raise InputError(f"FlightCondition: {name} = {given!r}: a positive speed [m/s]")
    tas = float(given) if airspeed_m_s is not None else float(given) * float(
        jnp.sqrt(isa(0.0).density / air.density))
    flown = tas / float(air.speed_of_sound)
    if not flown < 1.0:
        raise InputError(f"FlightCondition: {name} = {given!r} is Mach {flown:.2f} at {float(altitude_m):g} m: the "
                         "subsonic panel aerodynamics need a Mach number below 1")
    if abs(flown - float(mach)) > 0.1:
        warnings.warn(f"FlightCondition: the speed flown, Mach {flown:.3f} ({tas:.1f} m/s TAS at {float(altitude_m):g} "
                      f"m), is far from the aerodynamics' Mach {float(mach):g}: their compressibility is not the "
                      "speed's", stacklevel=3)
    return _f64(tas)


def _no_setup(model: Model, what: str) -> str:
    return (f"model {model.name!r} has no ControlSetup (Model.control_setup), so there is no {what}: build the "
            "model with control_setup=flexjax.ControlSetup(pitch=..., roll=..., yaw=..., engine_grids=...)")


def check_trimmable(condition: FlightCondition) -> None:
    """Raise a `ValueError` that says what is missing for a trim."""
    if condition.aero is None:
        raise ValueError(f"model {condition.model.name!r} has no aerodynamic panels (Model.aero): it cannot be trimmed")
    if condition.pitch_gains is None:
        raise ValueError(_no_setup(condition.model, "pitch control to trim with"))
    if condition.engine_rows.shape[0] == 0:
        raise ValueError(f"model {condition.model.name!r}: ControlSetup.engine_grids is empty; trim needs thrust")
    if not np.any(np.asarray(condition.pitch_gains)):
        raise ValueError(f"model {condition.model.name!r}: ControlSetup.pitch names no surface")
