"""`flexjax gust-sweep` and `flexjax envelope`: the CS 25.341(a) gust
campaign of the generic transport as one job (gusts over gradient x
direction x altitude x mass case, swept, enveloped and plotted), and the
envelope and figures of any sweep file."""

import pathlib

import numpy as np

from .._batch._file import SweepFile
from .._batch._sweep import sweep
from .._model._io import save_model
from ..cases import gust_encounter
from ..cases._condition import FlightCondition
from ..cases._trim import trim
from ..models import RIGHT_WING_STATIONS, transport_aero_correction, transport_mass_case
from ._plots import correlated_loads, spanwise_envelope


def campaign_cases(*, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0), mass_cases=("mtow", "mzfw"),
                   mach: float = 0.6, speeds=None, aero_mesh: str = "default", n_modes: int = 20, say=print):
    """The cases of a CS 25.341(a) gust campaign of the generic transport:
    for every mass case, altitude and speed a 1 g trim, then vertical and
    lateral, positive and negative 1-cos gusts of every gradient.

    `speeds=None` flies every altitude at `mach`; `speeds=("VC", "VD")` at
    the design speeds of `flexjax.models.DESIGN_SPEEDS` (V_C/M_C, V_D/M_D
    at each altitude), with the flight profile alleviation `F_g` of the
    model's weights and `U_ref` at V_C, half of it at V_D (CS 25.341(a)(5)).

    **Returns:** `(cases, parameters, first model)`.
    """
    from ..aero._gust import flight_profile_alleviation
    from ..models import DESIGN_SPEEDS, MAX_OPERATING_ALTITUDE_M, WEIGHTS_KG

    keys = ("gradient_m", "lateral", "negative", "altitude_m", "mass_case", "speed", "mach")
    cases, params = [], {k: [] for k in keys}
    first = None
    w = WEIGHTS_KG
    for im, mass in enumerate(mass_cases):
        model = transport_mass_case(mass, n_modes=n_modes, aero_mesh=aero_mesh)
        first = first or model
        for altitude in altitudes:
            f_g = float(flight_profile_alleviation(w["mtow"], w["mlw"], w["mzfw"], MAX_OPERATING_ALTITUDE_M, altitude))
            for i_speed, speed in enumerate(speeds or ("fixed",)):
                m = mach if speeds is None else float(DESIGN_SPEEDS.mach(speed, altitude))
                alleviation = 1.0 if speeds is None else f_g * (0.5 if speed == "VD" else 1.0)
                condition = FlightCondition(model, m, altitude, extra_loads=transport_aero_correction(model, m, altitude))
                tr = trim(condition)
                U = float(condition.airspeed)
                say(f"trim {mass} at {altitude:.0f} m, {speed} Mach {m:.3f}: alpha {np.degrees(float(tr.alpha)):.2f} "
                    f"deg, {U:.1f} m/s")
                for H in gradients:
                    for lateral in (False, True):
                        for negative in (False, True):
                            cases.append(gust_encounter(tr, gradient_m=H, lateral=lateral, negative=negative,
                                                        alleviation=alleviation, label="gust",
                                                        duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0))
                            for k, v in zip(keys, (H, lateral, negative, altitude, im, i_speed, m)):
                                params[k].append(v)
    return cases, params, first


def run_gust_sweep(out_dir, *, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0),
                   mass_cases=("mtow", "mzfw"), mach: float = 0.6, speeds=None, aero_mesh: str = "default",
                   n_modes: int = 20, chunk_size: int = 16, dt: float = 5e-3, say=print) -> dict:
    """Sweep the campaign of `campaign_cases` (same arguments); write
    `sweep.h5` (sweep, envelope, model of the first mass case) and figures.
    The parameter `speed` is the index into `speeds` (0 for a fixed Mach)."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.h5"
    cases, params, first = campaign_cases(gradients=gradients, altitudes=altitudes, mass_cases=mass_cases,
                                          mach=mach, speeds=speeds, aero_mesh=aero_mesh, n_modes=n_modes, say=say)
    if not path.exists():
        save_model(first, path)
    say(f"{len(cases)} gust cases, chunks of {chunk_size}")
    result = sweep(cases, path, parameters=params, chunk_size=chunk_size, n_out=121, dt=dt)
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
