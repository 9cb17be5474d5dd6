"""Sweep throughput: 2-second 1-cos gust cases per second.

Run: python benchmarks/bench_sweep.py [--coarse] [--sizes 1,8,64,512] [--out ...]

Default model (564 panels, 20 modes), quasi-steady aerodynamics, fixed step
5 ms, loads by the coupled force summation at all 49 stations, 101 outputs.
For each batch size: the sweep (vmap, chunks of up to 64 cases, sharded over
the JAX devices) against a Python loop over the single-case compiled function
(chunks of 1; timed on up to 8 cases). Compile time is measured apart (first
chunk of a fresh shape minus a warm repeat).
"""

import argparse
import pathlib
import tempfile
import time

import numpy as np
from _common import write_result

import flexjax


def gust_cases(model, n):
    mach = 0.6
    condition = flexjax.FlightCondition(model, mach, extra_loads=flexjax.models.transport_aero_correction(model, mach))
    tr = flexjax.trim(condition)
    H = np.linspace(9.0, 107.0, n)
    return [flexjax.cases.gust_encounter(tr, gradient_m=float(h), lateral=bool(i % 2), duration=2.0, label="gust")
            for i, h in enumerate(H)]


def timed_sweep(cases, chunk):
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        out = flexjax.sweep(cases, pathlib.Path(d) / "s.h5", chunk_size=chunk, n_out=101,
                            integrator=flexjax.FixedStep(5e-3), progress=False)
        assert not out["failed"]
        return time.perf_counter() - t0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--sizes", default="1,8,64,512")
    parser.add_argument("--out", default="benchmarks/results/bench_sweep.json")
    args = parser.parse_args()
    model = flexjax.models.generic_transport(n_modes=20, aero_mesh="coarse" if args.coarse else "default")
    sizes = [int(s) for s in args.sizes.split(",")]
    all_cases = gust_cases(model, max(sizes))
    rows = []
    for n in sizes:
        cases = all_cases[:n]
        chunk = min(n, 64)
        first = timed_sweep(cases[:chunk], chunk)  # compiles this chunk shape
        warm = timed_sweep(cases[:chunk], chunk)
        total = warm if n == chunk else timed_sweep(cases, chunk)
        m = min(n, 8)
        timed_sweep(cases[:1], 1)  # compile the single-case shape
        loop = timed_sweep(cases[:m], 1) / m * n
        row = {"n_cases": n, "chunk": chunk, "sweep_s": total, "sweep_cases_per_s": n / total,
               "loop_s_estimated": loop, "loop_cases_per_s": n / loop, "compile_s": first - warm,
               "speedup": loop / total}
        rows.append(row)
        print(f"{n:4d} cases: sweep {total:7.2f} s ({n / total:6.2f} cases/s), python loop {loop:7.2f} s "
              f"({n / loop:6.2f} cases/s, from {m} cases), speed-up {loop / total:5.1f}x, compile {first - warm:5.1f} s")
    write_result(args.out, "bench_sweep", {"model": {"n_panels": model.aero.panels.n_panels, "n_modes": 20,
                                                     "stations": model.stations.n_stations},
                                           "results": rows, "target": "512 cases < 60 s after compilation"})


if __name__ == "__main__":
    main()
