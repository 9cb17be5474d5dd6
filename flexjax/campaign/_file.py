"""The aircraft file: a TOML file (read with the standard library's
`tomllib`: data only, nothing in it is ever executed) that says everything
a campaign needs of one aircraft. `docs/aircraft.md` documents it field by
field; `load_aircraft` reads and checks it, each error naming the key.

Models come from flexjax model files (`model = "heavy.h5"`), Nastran decks
imported when first flown (`[... .nastran]`), or a model that flexjax
embeds (`builtin = "generic_transport"`, with its own options). Paths are
relative to the aircraft file.
"""

import functools
import hashlib
import os
import pathlib
import tomllib
from collections.abc import Callable, Mapping

from .._errors import InputError
from .._model._controls import ControlSetup
from .._model._io import load_model
from ..cases._speeds import DesignSpeeds
from ..nastran._read import read_nastran
from ._aircraft import Aircraft

# Models and aerodynamic databases that flexjax embeds, by name: `flexjax.models` registers the generic
# transport's (the campaign layer does not import the embedded aircraft).
BUILTIN_MODELS: dict[str, Callable[..., object]] = {}
BUILTIN_CORRECTIONS: dict[str, Callable] = {}

_TOP = {"name", "mass_cases", "design_speeds", "weights_kg", "max_operating_altitude_m", "cl_max",
        "lift_slope_per_rad", "altitudes_m", "stations", "aero_correction", "alpha_limit_deg", "defaults"}
_SPEEDS = {"vc_eas_m_s", "mc", "vd_eas_m_s", "md", "va_eas_m_s", "vb_eas_m_s"}
_LOW_SPEEDS = ("va_eas_m_s", "vb_eas_m_s")  # given instead of derived from cl_max: the Aircraft's, not DesignSpeeds'

_SOURCES = {"model", "nastran", "builtin"}
_NASTRAN = {"bulk", "matrices", "n_modes", "mass", "damping_ratio", "control_setup", "name", "reference_chord_m",
            "downwash", "station_grids"}
_SETUP = {"pitch", "roll", "yaw", "engine_grids", "trim", "limits_deg"}


def load_aircraft(path: str | os.PathLike, *, n_modes: int | None = None, aero_mesh: str | None = None) -> Aircraft:
    """The `Aircraft` of the TOML file at `path` (module docs,
    `docs/aircraft.md`). Checks every key before any model is built; models
    are built or read when first flown. `n_modes` and `aero_mesh` override
    the file's (`n_modes` of every deck and embedded model, `aero_mesh` of
    the embedded ones), e.g. for a quick run."""
    path = pathlib.Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
        data = tomllib.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where}: no such aircraft file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{where}: not a valid TOML file: {error}") from None
    source = {"file": str(path.resolve()), "sha256": hashlib.sha256(raw).hexdigest(), "n_modes": n_modes,
              "aero_mesh": aero_mesh}
    _known(data, _TOP, where, "")
    for key in ("name", "mass_cases", "design_speeds", "weights_kg", "max_operating_altitude_m", "cl_max",
                "lift_slope_per_rad"):
        if key not in data:
            raise InputError(f"{where}: the key {key!r} is missing (docs/aircraft.md lists what an aircraft file "
                             "holds)")
    name = _string(data["name"], where, "name")
    defaults = _table(data.get("defaults", {}), where, "defaults")
    _known(defaults, {"builtin", "nastran"}, where, "defaults.")
    override = {k: v for k, v in (("n_modes", n_modes), ("aero_mesh", aero_mesh)) if v is not None}
    mass_cases = _table(data["mass_cases"], where, "mass_cases")
    if not mass_cases:
        raise InputError(f"{where}: mass_cases is empty: give at least one [mass_cases.<name>.<c.g.>] table")
    models = {}
    for mass, variants in mass_cases.items():
        variants = _table(variants, where, f"mass_cases.{mass}")
        if not variants:
            raise InputError(f"{where}: mass_cases.{mass} has no c.g. variant: give [mass_cases.{mass}.mid] "
                             "(or another variant name) with its model")
        models[mass] = {cg: _source(_table(spec, where, f"mass_cases.{mass}.{cg}"), defaults, override, path.parent,
                                    where, f"mass_cases.{mass}.{cg}")
                        for cg, spec in variants.items()}
    speeds = _table(data["design_speeds"], where, "design_speeds")
    _known(speeds, _SPEEDS, where, "design_speeds.")
    for key in ("vc_eas_m_s", "mc"):
        if key not in speeds:
            raise InputError(f"{where}: design_speeds.{key} is missing (V_C [m/s EAS] and M_C)")
    try:
        design_speeds = DesignSpeeds(**{k: _number(v, where, f"design_speeds.{k}") for k, v in speeds.items()
                                        if k not in _LOW_SPEEDS})
    except ValueError as error:
        raise InputError(f"{where}: design_speeds: {error}") from None
    weights = _table(data["weights_kg"], where, "weights_kg")
    _known(weights, {"mtow", "mlw", "mzfw"}, where, "weights_kg.")
    weights = {k: _number(v, where, f"weights_kg.{k}") for k, v in weights.items()}
    correction = data.get("aero_correction")
    if correction is not None:
        correction = _string(correction, where, "aero_correction")
        if correction not in BUILTIN_CORRECTIONS:
            raise InputError(f"{where}: aero_correction = {correction!r}: flexjax has the databases "
                             f"{sorted(BUILTIN_CORRECTIONS)}; leave the key out for none")
        correction = BUILTIN_CORRECTIONS[correction]
    options = {k: _number(speeds[k], where, f"design_speeds.{k}") for k in _LOW_SPEEDS if k in speeds}
    if "altitudes_m" in data:
        options["altitudes_m"] = tuple(_number(h, where, "altitudes_m") for h in _list(data["altitudes_m"], where,
                                                                                     "altitudes_m"))
    if "stations" in data:
        options["stations"] = tuple(_string(s, where, "stations") for s in _list(data["stations"], where, "stations"))
    if "alpha_limit_deg" in data:
        options["alpha_limit_deg"] = _number(data["alpha_limit_deg"], where, "alpha_limit_deg")
    try:
        return Aircraft(name, models, design_speeds, weights,
                        _number(data["max_operating_altitude_m"], where, "max_operating_altitude_m"),
                        _number(data["cl_max"], where, "cl_max"),
                        _number(data["lift_slope_per_rad"], where, "lift_slope_per_rad"),
                        aero_correction=correction, source=source, **options)
    except InputError as error:
        raise InputError(f"{where}: {error}") from None


def _source(spec: Mapping, defaults: Mapping, override: Mapping, folder: pathlib.Path, where: str, key: str):
    """The model of one variant: a function that builds or reads it."""
    given = set(spec) & _SOURCES
    if len(given) != 1:
        raise InputError(f"{where}: {key} needs exactly one of model = \"FILE.h5\", [{key}.nastran] or builtin = "
                         f"\"NAME\"; it has {sorted(given) or 'none'}")
    (kind,) = given
    if kind == "model":
        _known(spec, {"model"}, where, f"{key}.")
        file = folder / _string(spec["model"], where, f"{key}.model")
        if not file.is_file():
            raise InputError(f"{where}: {key}.model: no model file {str(file)!r}")
        return functools.partial(load_model, file)
    if kind == "nastran":
        _known(spec, {"nastran"}, where, f"{key}.")
        deck = {**_table(defaults.get("nastran", {}), where, "defaults.nastran"),
                **_table(spec["nastran"], where, f"{key}.nastran")}
        _known(deck, _NASTRAN, where, f"{key}.nastran.")
        if "bulk" not in deck:
            raise InputError(f"{where}: {key}.nastran.bulk is missing (the bulk-data file or files)")
        bulk = [folder / _string(b, where, f"{key}.nastran.bulk")
                for b in (deck["bulk"] if isinstance(deck["bulk"], list) else [deck["bulk"]])]
        matrices = deck.get("matrices")
        if matrices is not None:
            matrices = [folder / _string(m, where, f"{key}.nastran.matrices")
                        for m in (matrices if isinstance(matrices, list) else [matrices])]
        for file in bulk + (matrices or []):
            if not file.is_file():
                raise InputError(f"{where}: {key}.nastran: no file {str(file)!r}")
        options = {k: deck[k] for k in ("n_modes", "mass", "damping_ratio", "name", "reference_chord_m",
                                        "station_grids") if k in deck}
        if options.get("station_grids", "set") not in ("set", "cluster"):
            raise InputError(f"{where}: {key}.nastran.station_grids = {options['station_grids']!r}: must be \"set\" "
                             "(a station counts its set's grids) or \"cluster\" (whole RBE2 clusters)")
        if "downwash" in deck:
            if deck["downwash"] is not False and not isinstance(deck["downwash"], str):
                raise InputError(f"{where}: {key}.nastran.downwash must be false (none) or the name of a DMI, got "
                                 f"{deck['downwash']!r}")
            options["downwash"] = deck["downwash"]
        if "n_modes" in override:
            options["n_modes"] = override["n_modes"]
        if "n_modes" in options:
            options["n_modes"] = _integer(options["n_modes"], where, f"{key}.nastran.n_modes")
        if "control_setup" in deck:
            options["control_setup"] = _control_setup(deck["control_setup"], where, f"{key}.nastran.control_setup")
        return functools.partial(read_nastran, [str(b) for b in bulk],
                                 matrices=None if matrices is None else [str(m) for m in matrices], **options)
    options = {**_table(defaults.get("builtin", {}), where, "defaults.builtin"),
               **{k: v for k, v in spec.items() if k != "builtin"}, **override}
    builtin = _string(spec["builtin"], where, f"{key}.builtin")
    if builtin not in BUILTIN_MODELS:
        raise InputError(f"{where}: {key}.builtin = {builtin!r}: flexjax embeds {sorted(BUILTIN_MODELS)}")
    try:
        return BUILTIN_MODELS[builtin](**options)
    except TypeError as error:
        raise InputError(f"{where}: {key}: {error}") from None


def _control_setup(value, where: str, key: str) -> ControlSetup:
    table = _table(value, where, key)
    _known(table, _SETUP, where, f"{key}.")
    if "pitch" not in table:
        raise InputError(f"{where}: {key}.pitch is missing (the surfaces of the pitch command)")
    if "limits_deg" in table:
        table = {**table, "limits_deg": {k: tuple(v) for k, v in _table(table["limits_deg"], where,
                                                                       f"{key}.limits_deg").items()}}
    try:
        return ControlSetup(**table)
    except (TypeError, ValueError) as error:
        raise InputError(f"{where}: {key}: {error}") from None


def _known(table: Mapping, keys: set, where: str, prefix: str) -> None:
    unknown = sorted(set(table) - keys)
    if unknown:
        raise InputError(f"{where}: unknown key {prefix}{unknown[0]} (a typo?); the keys here are {sorted(keys)}")


def _table(value, where: str, key: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: {key} must be a table, got {type(value).__name__} {value!r}")
    return value


def _list(value, where: str, key: str) -> list:
    if not isinstance(value, list):
        raise InputError(f"{where}: {key} must be a list, e.g. [0, 4000], got {value!r}")
    return value


def _string(value, where: str, key: str) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(f"{where}: {key} must be a non-empty string, got {value!r}")
    return value


def _number(value, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def _integer(value, where: str, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{where}: {key} must be a positive integer, got {value!r}")
    return value
