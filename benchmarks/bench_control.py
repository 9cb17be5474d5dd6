"""What flight control in the loop costs: open loop against the example laws.

Run: python benchmarks/bench_control.py [--out benchmarks/results/bench_control.json] [--coarse]

Model: the embedded generic transport (default mesh, 20 modes; `--coarse`
for the coarse mesh), Mach 0.55, 3000 m. Timed after compilation (compile
apart), each open loop and through `flexjax.control.control_laws`:

- one vector-field evaluation;
- the CS 25.349 roll maneuver from a 1.67 g pull-up (6 s, dt 5 ms,
  quasi-steady aerodynamics), open loop and flown by the laws;
- a 60 m vertical gust (2 s, dt 5 ms) with the nodal RFA, open loop and
  through the laws with load alleviation.
"""

import time

import numpy as np
from _common import mesh_arguments, per_evaluation, write_result

import flexjax


def evaluation_s(case):
    """Seconds per vector-field evaluation of a case (loads, equations of
    motion and the controller, full coupling)."""
    args, y0 = flexjax.case_inputs(case, coupling="full")
    return per_evaluation(args, y0, loop=500)[0]


def timed(case, repeats=3):
    """`(compile_s, run_s)` of `run_case` (trajectory and station loads)."""
    times = []
    for _ in range(repeats + 1):
        t0 = time.perf_counter()
        np.asarray(flexjax.run_case(case, n_out=101, integrator=flexjax.FixedStep(5e-3)).station_loads)
        times.append(time.perf_counter() - t0)
    run_s = float(np.median(times[1:]))
    return times[0] - run_s, run_s


def main():
    args, mesh = mesh_arguments(__doc__, "bench_control")
    mach, altitude = 0.55, 3000.0
    model = flexjax.models.generic_transport(n_modes=20, aero_mesh=mesh)
    extra = flexjax.models.transport_aero_correction(model, mach, altitude)
    pull_up = flexjax.trim(flexjax.FlightCondition(model, mach, altitude, load_factor=1.67, extra_loads=extra))
    level = flexjax.trim(flexjax.FlightCondition(model, mach, altitude, extra_loads=extra))
    rfa = flexjax.aero.fit_model_rfa(model, level.condition.aero, nodal=True)
    print(f"{model.name}: {model.n_modes} modes, {model.aero.panels.n_panels} panels")
    cases = {
        "roll": (flexjax.cases.roll_maneuver(pull_up),
                 flexjax.cases.roll_maneuver(pull_up, flight_control=flexjax.control.control_laws(pull_up))),
        "gust_unsteady": (
            flexjax.cases.gust_encounter(level, gradient_m=60.0, duration=2.0, rfa=rfa),
            flexjax.cases.gust_encounter(level, gradient_m=60.0, duration=2.0, rfa=rfa, flight_control=(
                flexjax.control.control_laws(level, load_alleviation=True)))),
    }
    out = {"mesh": mesh, "n_modes": model.n_modes, "n_panels": int(model.aero.panels.n_panels)}
    for name, (open_loop, closed) in cases.items():
        row = {}
        for label, case in (("open_loop", open_loop), ("closed_loop", closed)):
            compile_s, run_s = timed(case)
            row[label] = {"vector_field_s": evaluation_s(case), "compile_s": compile_s, "run_s": run_s}
        row["closed_over_open"] = row["closed_loop"]["run_s"] / row["open_loop"]["run_s"]
        out[name] = row
        o, c = row["open_loop"], row["closed_loop"]
        print(f"{name:14s}: per evaluation {o['vector_field_s'] * 1e6:6.1f} -> {c['vector_field_s'] * 1e6:6.1f} us; "
              f"per case {o['run_s']:.2f} -> {c['run_s']:.2f} s ({row['closed_over_open']:.2f}x); "
              f"compile {o['compile_s']:.1f} -> {c['compile_s']:.1f} s")
    write_result(args.out, "bench_control", out)


if __name__ == "__main__":
    main()
