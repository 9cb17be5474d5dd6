"""The generic transport as a loads engineer meets it: balance and trim of
every mass case and c.g. variant, and the CS-25 campaign end to end.

Run: python benchmarks/bench_campaign.py [--mode slice|full|balance|chunks] [--runs cold,warm] [--coarse]
     [--quasi-steady] [--out FILE.json]

- `slice` (default): `flexjax campaign` on two mass cases (MTOW, MZFW),
  two altitudes (0, 8000 m) and two gradients (9, 107 m), every c.g.
  variant, speed and maneuver, default mesh: 504 cases.
- `full`: `flexjax campaign` with its defaults (3 mass cases x 3 c.g. x 4
  altitudes x V_A/V_B/V_C/V_D x 10 gradients x 4 directions, plus the
  balanced maneuvers, rolls and yaws): 3864 cases.

  Each run is the command as a user runs it, in a fresh process, timed from
  process start to its exit (envelope and figures written), against the
  time of its own sweep (the command's "swept in"): `cold` with empty
  aerodynamic and compilation caches (in a temporary folder), `warm` the
  same command again on the caches the cold run left. The critical cases
  of a few stations are read from the warm run's sweep file.
- `chunks`: a 216-case unsteady campaign on the coarse mesh (MTOW, two
  c.g. variants, two altitudes, three gradients, every speed and
  maneuver), once to fill the caches and then warm at each `--chunks`
  size (default 16, 32, 64): the sweep's time against its chunk size.
- `balance` (default mesh, 20 modes): per mass case and c.g. variant the
  c.g. and the neutral point in % MAC (panels alone, and with the example
  aerodynamic database at cruise), the static margin, the 1 g cruise trim
  (Mach 0.83, 10,668 m: alpha, stabiliser, elevator, thrust, tail load as
  a share of the weight, L/D) and the CS 25.337 trims at V_C, 3000 m.

The record goes to `benchmarks/results/bench_campaign_<mode>.json`
(tracked).
"""

import argparse
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time

import jax.numpy as jnp
import numpy as np
from _common import write_result

import flexjax
from flexjax.models import DESIGN_SPEEDS, transport_aero_correction, transport_mass_case

CRUISE = (0.83, 10_668.0)


def _tail_share(tr) -> float:
    """Lift of the HTP panels at the trim state over the weight."""
    s, state, model = tr.condition.aero, tr.state, tr.condition.model
    w = s.normalwash(state.V, state.Omega, state.eta, state.eta_dot, tr.controls, jnp.zeros_like(s.control_point))
    q = 0.5 * float(flexjax.aero.isa(float(tr.condition.altitude_m)).density) * float(jnp.sum(state.V**2))
    lift = -q * np.asarray(s.area * (s.Q @ w) * s.normal[:, 2])
    names = model.aero.panels.surface_names
    htp = np.isin(np.asarray(model.aero.panels.surface), [names.index("htp_right"), names.index("htp_left")])
    return float(lift[htp].sum() / (float(model.structure.total_mass) * 9.80665))


def balance(mesh: str) -> list[dict]:
    rows = []
    deg = lambda x: float(np.degrees(float(x)))
    for mass in ("mtow", "mzfw", "oew"):
        for cg in ("forward", "mid", "aft") if mass != "oew" else ("mid",):  # OEW: no payload, one loading
            model = transport_mass_case(mass, n_modes=20, aero_mesh=mesh, cg=cg)
            mach, altitude = CRUISE
            database = transport_aero_correction(model, mach, altitude)
            panels = flexjax.cases.longitudinal_stability(model, mach)
            st = flexjax.cases.longitudinal_stability(model, mach, extra_loads=database, altitude_m=altitude)
            tr = flexjax.trim(flexjax.FlightCondition(model, mach, altitude, extra_loads=database))
            weight = float(model.structure.total_mass) * 9.80665
            row = {"mass_case": mass, "cg": cg, "mass_kg": float(model.structure.total_mass),
                   "cg_percent_mac": st["cg_percent_mac"], "np_panels_percent_mac": panels["neutral_point_percent_mac"],
                   "np_percent_mac": st["neutral_point_percent_mac"], "static_margin_percent_mac":
                   st["static_margin_percent_mac"], "cruise_alpha_deg": deg(tr.alpha),
                   "cruise_stabiliser_deg": deg(tr.stabiliser), "cruise_elevator_deg": deg(tr.pitch),
                   "cruise_thrust_kN": float(tr.thrust_N) / 1e3, "cruise_tail_lift_per_weight": _tail_share(tr),
                   "cruise_lift_to_drag": weight / float(tr.thrust_N)}
            vc = float(DESIGN_SPEEDS.mach("VC", 3000.0))
            database = transport_aero_correction(model, vc, 3000.0)
            for n_z in (2.5, -1.0):
                m = flexjax.trim(flexjax.FlightCondition(model, vc, 3000.0, load_factor=n_z, extra_loads=database))
                row[f"vc_3000m_n{n_z:+g}_alpha_deg"] = deg(m.alpha)
                row[f"vc_3000m_n{n_z:+g}_elevator_deg"] = deg(m.pitch)
            rows.append(row)
            print(f"{mass:4s} {cg:7s} c.g. {row['cg_percent_mac']:5.1f} % MAC, NP {row['np_percent_mac']:5.1f} "
                  f"(panels {row['np_panels_percent_mac']:5.1f}), SM {row['static_margin_percent_mac']:5.1f}; cruise "
                  f"alpha {row['cruise_alpha_deg']:5.2f}, stabiliser {row['cruise_stabiliser_deg']:5.2f}, elevator "
                  f"{row['cruise_elevator_deg']:5.2f} deg, tail {100 * row['cruise_tail_lift_per_weight']:+5.1f} % W, "
                  f"L/D {row['cruise_lift_to_drag']:4.1f}; V_C 3000 m 2.5 g elevator "
                  f"{row['vc_3000m_n+2.5_elevator_deg']:5.2f}, -1 g {row['vc_3000m_n-1_elevator_deg']:5.2f} deg")
    print(markdown_table(rows))
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The balance rows as the table of docs/transport.md ("Measured")."""
    lines = ["| mass case | c.g. | c.g. [% MAC] | NP [% MAC] (panels alone) | static margin [% MAC] | cruise alpha "
             "[deg] | stabiliser [deg] | tail lift [% W] | L/D | V_C, 3000 m: elevator at 2.5 g / -1 g [deg] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mass_case']} | {r['cg'] if r['mass_case'] != 'oew' else '-'} | {r['cg_percent_mac']:.1f} | "
                     f"{r['np_percent_mac']:.1f} ({r['np_panels_percent_mac']:.1f}) | "
                     f"{r['static_margin_percent_mac']:.1f} | {r['cruise_alpha_deg']:.2f} | "
                     f"{r['cruise_stabiliser_deg']:.2f} | {100 * r['cruise_tail_lift_per_weight']:.1f} | "
                     f"{r['cruise_lift_to_drag']:.1f} | {r['vc_3000m_n+2.5_elevator_deg']:.2f} / "
                     f"{r['vc_3000m_n-1_elevator_deg']:.2f} |")
    return "\n".join(lines)


SLICE = ["--mass-cases", "mtow,mzfw", "--altitudes", "0,8000", "--gradients", "9,107"]
# `--mode chunks`: a small unsteady campaign on the coarse mesh (216 cases of four durations).
CHUNK_SLICE = ["--coarse", "--mass-cases", "mtow", "--cgs", "mid,aft", "--altitudes", "0,8000",
               "--gradients", "9,30,107"]
STATIONS = ("wing_right_00", "htp_right_root", "vtp_root", "fuselage_08")


def run_command(arguments: list[str], caches: pathlib.Path, out: pathlib.Path) -> dict:
    """`flexjax campaign --out OUT ARGUMENTS` in a fresh process with its
    caches in `caches`: wall time from start to exit, the sweep's own time
    and the set-up's messages."""
    env = dict(os.environ, FLEXJAX_AERO_CACHE=str(caches / "aero"), FLEXJAX_JAX_CACHE=str(caches / "jax"))
    command = [sys.executable, "-m", "flexjax", "campaign", "--out", str(out), *arguments]
    t0 = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
    lines = done.stdout.splitlines()
    swept = next(float(re.search(r"swept in ([0-9.]+) s", line).group(1)) for line in lines if "swept in" in line)
    aero = [float(re.search(r"RFA in ([0-9.]+) s", line).group(1)) for line in lines if "RFA in" in line]
    setup = [float(re.search(r"set up in ([0-9.]+) s", line).group(1)) for line in lines if "set up in" in line]
    return {"end_to_end_s": wall, "sweep_s": swept, "ratio": wall / swept, "set_up_and_rest_s": wall - swept,
            "set_up_s": setup[0] if setup else None,
            "fits": len(aero), "aero_s": sum(aero), "trims": sum(line.startswith("trim ") for line in lines),
            "points_left_out": [line for line in lines if line.startswith("left out")],
            "cases_line": next((line for line in lines if " cases (" in line), "")}


def critical_cases(path: pathlib.Path) -> dict:
    """Envelope values and critical cases of a few stations of a sweep file."""
    data = flexjax.SweepFile.read(path)
    env, names, labels = data.envelope(), data.station_names, data.case_names
    critical = {}
    for station in STATIONS:
        for component, axis in (("Fz", 2), ("Mx", 3), ("Fy", 1)):
            for side in ("max", "min"):
                c = int(env[side]["case"][names.index(station), axis])
                critical[f"{station} {component} {side}"] = {
                    "value": float(env[side]["value"][names.index(station), axis]),
                    "n_z": float(env[side]["load_factor"][names.index(station), axis, 2]), "case": labels[c]}
    return {"cases": len(labels), "failed": int(np.sum(np.asarray(data.status) == -1)), "critical": critical}


def campaign(mode: str, mesh: str, quasi_steady: bool, runs: list[str], record=lambda result: None) -> dict:
    """The runs of `mode` ("slice", "full"), one after the other on one set
    of caches; `record(result)` after each (a long run's cold figures are
    kept if the warm one is stopped)."""
    arguments = (SLICE if mode == "slice" else []) + (["--coarse"] if mesh == "coarse" else []) \
        + (["--quasi-steady"] if quasi_steady else [])
    result = {"arguments": arguments, "quasi_steady": quasi_steady}
    with tempfile.TemporaryDirectory() as d:
        caches = pathlib.Path(d) / "caches"
        for run in runs:
            out = pathlib.Path(d) / run
            result[run] = run_command(arguments, caches, out)
            r = result[run]
            print(f"{mode} {run}: end to end {r['end_to_end_s']:.1f} s, sweep {r['sweep_s']:.1f} s, ratio "
                  f"{r['ratio']:.2f}; {r['trims']} trims, {r['fits']} fits in {r['aero_s']:.1f} s; {r['cases_line']}",
                  flush=True)
            record(result)
        result["envelope"] = critical_cases(out / "sweep.h5")
    for key, row in result["envelope"]["critical"].items():
        print(f"  {key:22s} {row['value']:12.4g}  n_z {row['n_z']:5.2f}  {row['case']}")
    return result


def chunks(sizes: list[int], record=lambda result: None) -> dict:
    """`CHUNK_SLICE` once to fill the caches, then warm at each chunk size:
    a chunk runs as long as its longest case, so a larger chunk pads more
    short cases to a long one's length, against fewer compiled calls."""
    result = {"arguments": CHUNK_SLICE, "runs": {}}
    with tempfile.TemporaryDirectory() as d:
        caches = pathlib.Path(d) / "caches"
        result["fill_caches"] = run_command(CHUNK_SLICE, caches, pathlib.Path(d) / "fill")
        for size in sizes:
            r = run_command(CHUNK_SLICE + ["--chunk", str(size)], caches, pathlib.Path(d) / f"chunk{size}")
            result["runs"][str(size)] = r
            print(f"chunk {size:3d}: end to end {r['end_to_end_s']:.1f} s, sweep {r['sweep_s']:.1f} s, set-up "
                  f"{r['set_up_s']:.1f} s; {r['cases_line']}", flush=True)
            record(result)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("slice", "full", "balance", "chunks"), default="slice")
    parser.add_argument("--chunks", default="16,32,64", help="the chunk sizes of --mode chunks")
    parser.add_argument("--runs", choices=("cold,warm", "cold"), default="cold,warm",
                        help="the runs of the campaign: a cold one on empty caches, then a warm one on them")
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--quasi-steady", action="store_true")
    parser.add_argument("--out", help="default benchmarks/results/bench_campaign_<mode>.json")
    args = parser.parse_args()
    mesh = "coarse" if args.coarse else "default"
    out = args.out or str(pathlib.Path(__file__).parent / "results" / f"bench_campaign_{args.mode}.json")
    runs = args.runs.split(",")
    if args.mode == "balance":
        figures = {"mesh": mesh, "balance": balance(mesh)}
    elif args.mode == "chunks":
        figures = {"mode": "chunks", "chunks": chunks([int(c) for c in args.chunks.split(",")],
                                                      lambda r: write_result(out, "bench_campaign", {"chunks": r}))}
    else:
        head = {"mesh": mesh, "mode": args.mode}
        figures = {**head, "campaign": campaign(args.mode, mesh, args.quasi_steady, runs,
                                                lambda r: write_result(out, "bench_campaign", {**head, "campaign": r}))}
    write_result(out, "bench_campaign", figures)


if __name__ == "__main__":
    main()
