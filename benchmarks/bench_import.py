"""From a Nastran deck to swept unsteady gust loads: where the time goes;
and the import at scale.

Run: python benchmarks/bench_import.py [--coarse] [--out ...]
     python benchmarks/bench_import.py --grids 1000,5000,20000 [--out ...]

The example loads deck (`flexjax.models.write_example_deck`: 113 grids, 134
RBE2 spar grids, 1048 boxes on 16 CAERO1, 55 MONPNT1; `--coarse`: 124 boxes)
is read, trimmed at Mach 0.8, 7000 m, its DLM nodal RFA fitted, one
unsteady 1-cos gust flown with loads (compilation included, then again
warm), and six gusts swept. Each stage is timed apart. The unsteady set-up
(the condition with its VLM, the DLM and the nodal RFA) is timed on an
empty aerodynamic cache and then again on the cache it filled (a rerun).

`--grids`: the grillage decks of `flexjax.models.write_grillage_deck` at
each grid count, each written and read (20 modes) in a process of its own,
whose peak memory (`ru_maxrss`) is that of the import; the memory of the
process before the read (Python, JAX, flexjax) is given apart. Targets:
5000 grids in <= 60 s and <= 2 GB on 2 cores.
"""

import argparse
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
from _common import write_result

import flexjax


def one_size(grids: int, folder: str) -> dict:
    """Write and read the grillage deck of `grids` grids (in this process)."""
    rss = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
    before = rss()
    t0 = time.perf_counter()
    deck = flexjax.models.write_grillage_deck(folder, grids=grids)
    write_s = time.perf_counter() - t0
    after_write = rss()
    t0 = time.perf_counter()
    model = flexjax.read_nastran(deck.bulk, matrices=deck.matrices, n_modes=20)
    read_s = time.perf_counter() - t0
    k = model.stiffness
    return {"grids": model.n_grids, "dof": 6 * model.n_grids, "stiffness_entries": int(k.values.size),
            "boxes": model.aero.panels.n_panels, "stations": model.stations.n_stations,
            "first_frequencies_hz": np.asarray(model.modes.frequency_hz)[:3].round(4).tolist(),
            "write_s": write_s, "read_s": read_s, "peak_gb": rss() / 1e9,
            "before_gb": before / 1e9, "after_write_gb": after_write / 1e9}


def scale(sizes: list[int], out: str) -> None:
    rows = []
    for grids in sizes:
        with tempfile.TemporaryDirectory() as d:
            run = subprocess.run([sys.executable, __file__, "--one", str(grids), "--folder", d],
                                 capture_output=True, text=True, check=False)
        if run.returncode:
            raise SystemExit(f"{grids} grids failed:\n{run.stderr[-3000:]}")
        row = json.loads(run.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{row['grids']:6d} grids  write {row['write_s']:6.2f} s  read {row['read_s']:6.2f} s  "
              f"peak {row['peak_gb']:.2f} GB (before the deck {row['before_gb']:.2f} GB)")
    write_result(out, "bench_import_scale", {"sizes": rows, "target": "5000 grids: read <= 60 s, peak <= 2 GB"})


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--out", default=None)
    parser.add_argument("--grids", help="comma-separated grid counts: the import at scale")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--folder", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one_size(args.one, args.folder)))
        return
    if args.grids:
        scale([int(g) for g in args.grids.split(",")], args.out or "benchmarks/results/bench_import_scale.json")
        return
    args.out = args.out or "benchmarks/results/bench_import.json"
    times = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        value = fn()
        times[name] = time.perf_counter() - t0
        print(f"{name:28s} {times[name]:8.2f} s")
        return value

    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        deck = timed("write example deck", lambda: flexjax.models.write_example_deck(
            d / "deck", boxes="coarse" if args.coarse else "fine"))
        model = timed("read_nastran (20 modes)", lambda: flexjax.read_nastran(
            deck.bulk, matrices=deck.matrices, n_modes=20, control_setup=deck.control_setup))
        os.environ["FLEXJAX_AERO_CACHE"] = str(d / "aero")  # empty: the first set-up computes everything

        def unsteady_setup():
            condition = flexjax.FlightCondition(model, mach=0.8, altitude_m=7000.0)
            return condition, flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True)

        condition, rfa = timed("unsteady set-up, cold cache", unsteady_setup)
        timed("unsteady set-up, warm cache", unsteady_setup)
        trim = timed("trim (VLM, flexible)", lambda: flexjax.trim(condition))
        gusts = [flexjax.cases.gust_encounter(trim, gradient_m=H, negative=neg, rfa=rfa, duration=1.5)
                 for H in (30.0, 60.0, 107.0) for neg in (False, True)]
        run = timed("first gust (with compile)", lambda: flexjax.run_case(gusts[0]))
        timed("second gust (warm)", lambda: flexjax.run_case(gusts[1]))
        out = timed("sweep of 6 gusts", lambda: flexjax.sweep(gusts, d / "gusts.h5", progress=False))
        assert not out["failed"]
        peak = flexjax.SweepFile.read(d / "gusts.h5").envelope()["max"]["value"]
    result = {
        "grids": model.n_grids, "boxes": model.aero.panels.n_panels, "stations": model.stations.n_stations,
        "alpha_deg": float(np.degrees(trim.alpha)), "elevator_deg": float(np.degrees(trim.pitch)),
        "identity_elastic": float(run.residual_elastic.max()), "identity_rigid": float(run.residual_rigid.max()),
        "peak_WR00_Mx_Nm": float(peak[model.stations.index("WR00"), 3]), "seconds": times,
    }
    print(result)
    write_result(args.out, "bench_import", {"coarse": args.coarse, **result})


if __name__ == "__main__":
    main()
