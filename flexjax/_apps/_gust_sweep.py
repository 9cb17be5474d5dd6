"""The CS 25.341(a) gust campaign as one job: gusts over gradient x direction
x altitude x mass case, swept, enveloped and plotted."""

import pathlib

import h5py
import numpy as np

from .. import aero
from .._dynamics._eom import EOMSystem
from .._model._io import save_model
from .._batch._sweep import envelope, sweep
from ..cases._trim import trim
from ..cases import gust_encounter
from ..models import generic_transport, transport_aero_correction
from ._plots import correlated_loads, spanwise_envelope

# Mass cases of the generic transport: (fuel [kg], payload [kg]).
MASS_CASES = {"mtow": (88_000.0, 40_000.0), "mzfw": (6_000.0, 40_000.0), "oew": (6_000.0, 0.0)}


def run_gust_sweep(out_dir, *, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0),
                   mass_cases=("mtow", "mzfw"), mach: float = 0.6, aero_mesh: str = "default",
                   n_modes: int = 20, chunk_size: int = 16, dt: float = 5e-3, say=print) -> dict:
    """Sweep vertical and lateral, positive and negative 1-cos gusts from a
    1 g trim at `mach` for every gradient, altitude and mass case; write
    `sweep.h5` (sweep, envelope, model of the first mass case) and figures."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.h5"
    systems, stations, cases, params = [], [], [], {k: [] for k in
                                                      ("gradient_m", "lateral", "negative", "altitude_m", "mass_case")}
    first = None
    for im, mass in enumerate(mass_cases):
        if mass not in MASS_CASES:
            raise ValueError(f"mass case {mass!r}: choose from {sorted(MASS_CASES)}")
        fuel, payload = MASS_CASES[mass]
        model = generic_transport(n_modes=n_modes, aero_mesh=aero_mesh, fuel_mass_kg=fuel, payload_mass_kg=payload)
        first = first or model
        aero_system = aero.AeroSystem.from_model(model, mach)
        eom = EOMSystem.from_model(model)
        names = model.aero.panels.control_names
        for altitude in altitudes:
            U = mach * float(aero.isa(altitude).speed_of_sound)
            correction = transport_aero_correction(model, mach, altitude)
            tr = trim(model, aero_system, airspeed=U, altitude_m=altitude, extra_loads=correction, eom_system=eom)
            say(f"trim {mass} at {altitude:.0f} m: alpha {np.degrees(float(tr.alpha)):.2f} deg, {U:.1f} m/s")
            for H in gradients:
                for lateral in (False, True):
                    for negative in (False, True):
                        cases.append(gust_encounter(tr, aero_system, names, gradient_m=H, lateral=lateral,
                                                    negative=negative, extra=correction, label="gust",
                                                    duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0))
                        systems.append(eom)
                        stations.append(model.stations)
                        for k, v in zip(params, (H, lateral, negative, altitude, im)):
                            params[k].append(v)
    save_model(first, path) if not path.exists() else None
    say(f"{len(cases)} gust cases, chunks of {chunk_size}")
    result = sweep(systems, cases, stations, path, parameters=params, chunk_size=chunk_size, n_out=121, dt=dt)
    say(f"swept in {result['seconds']:.1f} s; failed cases: {result['failed']}")
    figures = write_envelope(path, out, say=say)
    return {**result, "figures": figures}


def write_envelope(path, out_dir, say=print) -> list:
    """Envelope of a sweep file into its `/envelope` group, plus figures:
    spanwise envelope of the right wing (Fz, Mx) and correlated-load plots
    at the right wing root (Fz-My shear-torque, Mx-My bending-torque)."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "r") as f:
        if "sweep" not in f:
            raise ValueError(f"{path}: no /sweep group (not a flexjax sweep file)")
        S = f["sweep/station_loads"][()]
        T = f["sweep/time"][()]
        valid = f["sweep/status"][()] == 1
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["sweep/station_names"][()]]
        point = f["stations/point"][()] if "stations" in f else None
    if not valid.any():
        raise ValueError(f"{path}: no finished cases to envelope")
    env = envelope(S, T, names, valid)
    with h5py.File(path, "a") as f:
        if "envelope" in f:
            del f["envelope"]
        g = f.create_group("envelope")
        g.create_dataset("station_names", data=names, dtype=h5py.string_dtype())
        for kind in ("max", "min"):
            for key, value in env[kind].items():
                g[f"{kind}/{key}"] = value
    figures = []
    wing = [i for i, n in enumerate(names) if n.startswith("wing_right_")]
    if wing:
        y = point[wing, 1] if point is not None else np.arange(len(wing))
        figures.append(spanwise_envelope(env, y, wing, out / "wing_envelope.png"))
        root = wing[0]
        figures.append(correlated_loads(S, root, names[root], (2, 4), out / "potato_root_Fz_My.png", valid))
        figures.append(correlated_loads(S, root, names[root], (3, 4), out / "potato_root_Mx_My.png", valid))
    critical = np.argsort(-np.abs(env["max"]["value"][:, 3]))[:5]
    say("largest wing-root-type bending moments Mx (max over cases and times):")
    for i in critical:
        say(f"  {names[i]:20s} Mx {env['max']['value'][i, 3] / 1e3:12.1f} kN m  case {env['max']['case'][i, 3]:4d}"
            f"  t {env['max']['time'][i, 3]:.2f} s")
    return [str(p) for p in figures]
