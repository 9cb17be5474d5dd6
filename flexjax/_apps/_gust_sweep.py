"""`flexjax gust-sweep` and `flexjax envelope`: the CS 25.341(a) gust
campaign of the generic transport as one job (gusts over gradient x
direction x altitude x mass case, swept, enveloped and plotted), and the
envelope and figures of any sweep file."""

import pathlib
import time

import numpy as np

from flexjax import FixedStep, SweepFile, sweep
from flexjax.campaign import Aircraft, campaign_cases, case_matrix, output_count, record_campaign
from flexjax.models import transport_aircraft

from ._plots import correlated_loads, spanwise_envelope

N_OUT = 121  # output times per case


def run_gust_sweep(out_dir, *, gradients=(9.0, 30.0, 60.0, 107.0), altitudes=(0.0, 6000.0),
                   mass_cases=("mtow", "mzfw"), mach: float = 0.6, speeds=None, cgs=("mid",),
                   maneuvers: bool = False, aero_mesh: str = "default", n_modes: int = 20, chunk_size: int = 16,
                   dt: float = 5e-3, quasi_steady: bool = False, restart: bool = False,
                   flight_control: str | None = None, aircraft: Aircraft | None = None, say=print) -> dict:
    """Sweep the campaign of `aircraft` (default the generic transport of
    `n_modes` and `aero_mesh`): the matrix of `flexjax.campaign.case_matrix`
    (same arguments), made into cases by `flexjax.campaign.campaign_cases`
    (`quasi_steady`, `flight_control`), its recipe recorded for
    `export-loads`; write
    `sweep.h5` (sweep with the model of every mass case and c.g., envelope)
    and figures (the envelope along the aircraft's `stations`). The
    parameter `speed` is the index into `speeds` (0 for a fixed Mach). A
    `sweep.h5` of other cases is refused unless `restart`."""
    started = time.perf_counter()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.h5"
    aircraft = transport_aircraft(n_modes=n_modes, aero_mesh=aero_mesh) if aircraft is None else aircraft
    # The matrix's arguments as the sweep file records them (JSON), for export-loads to fly its cases again.
    recipe = dict(mass_cases=list(mass_cases), cgs=list(cgs), altitudes=[float(h) for h in altitudes],
                  speeds=None if speeds is None else list(speeds), mach=float(mach),
                  gradients=[float(h) for h in gradients], maneuvers=bool(maneuvers))
    matrix = case_matrix(aircraft, **recipe, say=say)
    cases, params, _ = campaign_cases(aircraft, matrix, quasi_steady=quasi_steady, flight_control=flight_control,
                                      say=say)
    if not cases:
        raise ValueError("the campaign has no case: no point of it could be trimmed (see the messages above)")
    n_out = output_count(cases, dt, at_least=N_OUT)
    kinds = np.bincount(np.asarray(params["kind"], dtype=int), minlength=4)
    say(f"{len(cases)} cases ({kinds[0]} gusts, {kinds[1]} balanced maneuvers, {kinds[2]} rolls, {kinds[3]} yaws), "
        f"chunks of {chunk_size}, {n_out} output times each; set up in {time.perf_counter() - started:.1f} s "
        "(models, trims, aerodynamics)")
    result = sweep(cases, path, parameters=params, chunk_size=chunk_size, n_out=n_out,
                   integrator=FixedStep(dt), restart=restart)
    record_campaign(path, aircraft, recipe, quasi_steady=quasi_steady, flight_control=flight_control, dt=dt,
                    n_out=n_out)
    say(f"swept in {result['seconds']:.1f} s; failed cases: {result['failed']}")
    figures = write_envelope(path, out, stations=aircraft.stations or None, say=say)
    return {**result, "figures": figures}


def write_envelope(path, out_dir, *, stations=None, correlated: str | None = None, say=print) -> list:
    """Envelope of a sweep file into its `/envelope` group, plus figures: the
    envelope (Fz, Mx) along `stations` (names, in order; default all) and
    correlated-load plots (Fz-My shear-torque, Mx-My bending-torque) at
    `correlated` (default the first of `stations`)."""
    data = SweepFile.read(path)
    env = data.write_envelope()
    figures = envelope_figures(data, env, out_dir, stations=stations, correlated=correlated)
    names = data.station_names
    critical = np.argsort(-np.abs(env["max"]["value"][:, 3]))[:5]
    if data.partial:
        c = data.counts
        say(f"PARTIAL envelope: {c['done']} of {c['cases']} cases finished ({c['pending']} pending, {c['failed']} "
            "failed); it is of the finished cases only")
    say("largest bending moments Mx (max over cases and times):")
    for i in critical:
        nz = f"  n_z {env['max']['load_factor'][i, 3, 2]:5.2f}" if "load_factor" in env["max"] else ""
        case = int(env["max"]["case"][i, 3])
        say(f"  {names[i]:20s} Mx {env['max']['value'][i, 3] / 1e3:12.1f} kN m  {data.case_names[case]} (case {case})"
            f"  t {env['max']['time'][i, 3]:.2f} s{nz}")
    return [str(p) for p in figures]


def envelope_figures(data: SweepFile, env: dict, out_dir, *, stations=None, correlated: str | None = None) -> list:
    """The envelope figures of `write_envelope` from a read sweep and its envelope."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = data.station_names
    chosen = data.station_index(list(stations) if stations is not None else names)
    root = data.station_index([correlated])[0] if correlated is not None else chosen[0]
    # Along the span where the file has the station points, else in order.
    x = data.station_points[chosen, 1] if data.station_points is not None else np.arange(len(chosen))
    return [spanwise_envelope(env, x, chosen, out / "station_envelope.png"),
            correlated_loads(data.station_loads, root, names[root], (2, 4), out / "potato_Fz_My.png", data.valid),
            correlated_loads(data.station_loads, root, names[root], (3, 4), out / "potato_Mx_My.png", data.valid)]
