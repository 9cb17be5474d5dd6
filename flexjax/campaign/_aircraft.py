"""What a loads campaign needs to know of one aircraft."""

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from .._errors import InputError
from .._model._model import Model
from ..aero._atmosphere import ALTITUDE_RANGE_M
from ..cases._speeds import DesignSpeeds


@dataclasses.dataclass(frozen=True, eq=False)
class Aircraft:
    """One aircraft for a CS-25 loads campaign (`flexjax.campaign`).

    **Arguments:**

    - `name`: the aircraft's name.
    - `models`: `{mass case: {c.g. variant: model}}`, each model a
      `flexjax.Model` or a function of no argument that builds one (built
      once, when first needed). A mass case without payload usually has one
      loading (one variant): it is then flown once, whatever c.g. variants a
      campaign asks.
    - `design_speeds`: V_C/M_C and V_D/M_D (`flexjax.cases.DesignSpeeds`).
    - `weights_kg`: `{"mtow", "mlw", "mzfw"}` [kg], for the flight profile
      alleviation `F_g` of CS 25.341(a)(6).
    - `max_operating_altitude_m`: `Z_mo` [m] of the same rule.
    - `cl_max`: the clean maximum lift coefficient and `lift_slope`
      [1/rad] the aircraft's `C_L,alpha`, for V_A and V_B (CS 25.335(c),
      (d)).
    - `va_eas_m_s`, `vb_eas_m_s` [m/s EAS]: V_A and V_B given instead (for
      every mass case, each not above V_C); `None`: from `cl_max`.
    - `altitudes_m`: the campaign's default altitudes [m].
    - `stations`: monitoring stations to draw the envelope along (names, in
      order, e.g. root to tip); empty: all.
    - `aero_correction`: `fn(model, mach, altitude_m) -> loads` of an
      aerodynamic database in trim and every case (e.g.
      `flexjax.models.transport_aero_correction`), or `None`.
    - `alpha_limit_deg`: the largest trim incidence accepted [deg] (the V_A
      maneuver is at C_L,max by definition, and the linear panels reach it
      beyond trim's default 15 deg).
    - `source`: where it was read from (`load_aircraft` sets it): `{"file":
      absolute path, "sha256": of its text, "n_modes", "aero_mesh"}` (the
      overrides), so that a sweep's critical cases can be flown again.
    """

    name: str
    models: Mapping[str, Mapping[str, Model | Callable[[], Model]]]
    design_speeds: DesignSpeeds
    weights_kg: Mapping[str, float]
    max_operating_altitude_m: float
    cl_max: float
    lift_slope: float
    altitudes_m: tuple[float, ...] = (0.0,)
    stations: tuple[str, ...] = ()
    aero_correction: Callable | None = None
    alpha_limit_deg: float = 18.0
    va_eas_m_s: float | None = None
    vb_eas_m_s: float | None = None
    source: Mapping | None = None
    _built: dict = dataclasses.field(default_factory=dict, init=False, repr=False)

    def __post_init__(self):
        what = f"Aircraft {self.name!r}"
        if not self.models or not all(isinstance(v, Mapping) and v for v in self.models.values()):
            raise InputError(f"{what}: models = {self.models!r}: give {{mass case: {{c.g. variant: model}}}}, "
                             "at least one of each")
        if not isinstance(self.design_speeds, DesignSpeeds):
            raise InputError(f"{what}: design_speeds must be a flexjax.cases.DesignSpeeds")
        missing = {"mtow", "mlw", "mzfw"} - set(self.weights_kg)
        if missing:
            raise InputError(f"{what}: weights_kg lacks {sorted(missing)} (the F_g of CS 25.341(a)(6) needs MTOW, "
                             "MLW and MZFW)")
        w = {k: float(v) for k, v in self.weights_kg.items()}
        if not 0 < w["mzfw"] <= w["mlw"] <= w["mtow"]:
            raise InputError(f"{what}: weights_kg = {w}: expected 0 < MZFW <= MLW <= MTOW [kg]")
        for field, value, low, high in (("max_operating_altitude_m", self.max_operating_altitude_m, 1.0, 20000.0),
                                        ("cl_max", self.cl_max, 0.1, 5.0), ("lift_slope", self.lift_slope, 0.5, 12.0),
                                        ("alpha_limit_deg", self.alpha_limit_deg, 1.0, 30.0)):
            if not (np.isfinite(float(value)) and low <= float(value) <= high):
                raise InputError(f"{what}: {field} = {value!r}: expected {low:g} to {high:g}")
        for field in ("va_eas_m_s", "vb_eas_m_s"):
            value = getattr(self, field)
            if value is not None and not (np.isfinite(float(value)) and 0 < float(value) <= self.design_speeds.vd_eas_m_s):
                raise InputError(f"{what}: {field} = {value!r}: a positive speed [m/s EAS], not above V_D")
        low, high = ALTITUDE_RANGE_M
        if not self.altitudes_m or not all(low <= float(h) <= high for h in self.altitudes_m):
            raise InputError(f"{what}: altitudes_m = {self.altitudes_m!r}: at least one, each in {low:g}..{high:g} m")
        object.__setattr__(self, "weights_kg", w)
        object.__setattr__(self, "altitudes_m", tuple(float(h) for h in self.altitudes_m))
        object.__setattr__(self, "stations", tuple(self.stations))

    @property
    def mass_cases(self) -> tuple[str, ...]:
        return tuple(self.models)

    def loadings(self, mass_case: str) -> tuple[str, ...]:
        """The c.g. variants of `mass_case`."""
        self._check(mass_case)
        return tuple(self.models[mass_case])

    def model(self, mass_case: str, cg: str) -> Model:
        """The model of `mass_case` at c.g. variant `cg`, built once."""
        self._check(mass_case)
        if cg not in self.models[mass_case]:
            raise InputError(f"Aircraft {self.name!r}: mass case {mass_case!r} has no c.g. variant {cg!r}; it has "
                             f"{self.loadings(mass_case)}")
        key = (mass_case, cg)
        if key not in self._built:
            given = self.models[mass_case][cg]
            model = given if isinstance(given, Model) else given()
            if not isinstance(model, Model):
                raise InputError(f"Aircraft {self.name!r}: models[{mass_case!r}][{cg!r}] gave a "
                                 f"{type(model).__name__}, not a flexjax.Model")
            self._built[key] = model
        return self._built[key]

    def extra_loads(self, model: Model, mach: float, altitude_m: float):
        """The aerodynamic database's loads at this point, or `None`."""
        return None if self.aero_correction is None else self.aero_correction(model, mach, altitude_m)

    def _check(self, mass_case: str) -> None:
        if mass_case not in self.models:
            raise InputError(f"Aircraft {self.name!r}: no mass case {mass_case!r}; it has {self.mass_cases}")
