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


def run_gust_sweep(out_dir, *, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0),
                   mass_cases=("mtow", "mzfw"), mach: float = 0.6, aero_mesh: str = "default",
                   n_modes: int = 20, chunk_size: int = 16, dt: float = 5e-3, say=print) -> dict:
    """Sweep vertical and lateral, positive and negative 1-cos gusts from a
    1 g trim at `mach` for every gradient, altitude and mass case; write
    `sweep.h5` (sweep, envelope, model of the first mass case) and figures."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.h5"
    cases, params = [], {k: [] for k in ("gradient_m", "lateral", "negative", "altitude_m", "mass_case")}
    first = None
    for im, mass in enumerate(mass_cases):
        model = transport_mass_case(mass, n_modes=n_modes, aero_mesh=aero_mesh)
        first = first or model
        for altitude in altitudes:
            condition = FlightCondition(model, mach, altitude,
                                        extra_loads=transport_aero_correction(model, mach, altitude))
            tr = trim(condition)
            U = float(condition.airspeed)
            say(f"trim {mass} at {altitude:.0f} m: alpha {np.degrees(float(tr.alpha)):.2f} deg, {U:.1f} m/s")
            for H in gradients:
                for lateral in (False, True):
                    for negative in (False, True):
                        cases.append(gust_encounter(tr, gradient_m=H, lateral=lateral, negative=negative,
                                                    label="gust", duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0))
                        for k, v in zip(params, (H, lateral, negative, altitude, im)):
                            params[k].append(v)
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
