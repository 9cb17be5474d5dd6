"""Cost of load gradients: one reverse-mode gradient of the peak wing-root
bending (KS over a gust sweep) with respect to every design parameter,
relative to one forward run of the same sweep, and the peak memory of both.

Run: python benchmarks/bench_sensitivity.py [--coarse] [--modes 20] [--cases 8] [--out ...]

Gust sweep: 1-cos vertical gusts (up and down) over gradients 9..107 m, 2 s,
Mach 0.6 at sea level, the drag correction, fixed step 5 ms, 101 outputs,
coupled force summation at all 49 stations. Parameters: 58 element scale
factors, 59 grid masses, 59 x 3 offsets, 72 structural mass items (366).
Times are medians of warm repeats, compile times apart. Memory: XLA's
compiled-memory analysis (arguments + outputs + temporaries) and the
process's peak resident set.
"""

import argparse
import resource
import time

import jax
import numpy as np
from _common import write_result

import flexjax

COMPILE_TARGET_S = 20.0  # issue 13: the reverse-mode gradient compiles in at most 20 s


def _verdict(value, target, unit):
    return "met" if value <= target else f"missed by {value - target:.1f}{unit}"


def problem_for(model, items, n_cases, duration):
    mach = 0.6
    condition = flexjax.FlightCondition(model, mach, extra_loads=flexjax.models.transport_aero_correction(model, mach))
    gradients = np.linspace(9.0, 107.0, max(1, n_cases // 2))

    def gusts(trim):
        return [flexjax.cases.gust_encounter(trim, gradient_m=float(H), negative=negative, duration=duration,
                                             label="gust")
                for H in gradients for negative in (False, True)][:n_cases]

    return flexjax.LoadsProblem([condition], gusts, items=items, integrator=flexjax.FixedStep(5e-3), n_out=101)


def timed(fn, repeat=3):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        runs.append(time.perf_counter() - t0)
    run = float(np.median(runs))
    return run, first - run


def memory_bytes(fn, *args) -> int:
    m = jax.jit(fn).lower(*args).compile().memory_analysis()
    if m is None:
        return -1
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--modes", type=int, default=20)
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--out", default="benchmarks/results/bench_sensitivity.json")
    args = parser.parse_args()
    mesh = "coarse" if args.coarse else "default"
    model = flexjax.models.generic_transport(n_modes=args.modes, aero_mesh=mesh)
    items = flexjax.models.transport_structural_masses(n_modes=args.modes, aero_mesh=mesh)
    problem = problem_for(model, items, args.cases, args.duration)
    p0 = problem.nominal_parameters()
    n_parameters = sum(x.size for x in jax.tree_util.tree_leaves(p0))
    fwd_s, fwd_compile = timed(lambda: problem.station_loads(p0)[1])
    response = flexjax.peak_load(problem, "wing_right_00", "Mx")  # scale: the nominal peak
    forward = lambda p: response(problem.station_loads(p)[1])
    gradient = jax.grad(forward)
    grad_s, grad_compile = timed(lambda: flexjax.sensitivities(problem, response, p0)[1])
    fwd_mem, grad_mem = memory_bytes(forward, p0), memory_bytes(gradient, p0)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    ratio = grad_s / fwd_s
    print(f"{problem.n_cases} cases x {args.duration} s, {model.aero.panels.n_panels} panels, {args.modes} modes, "
          f"{n_parameters} parameters")
    print(f"forward  {fwd_s:7.3f} s (compile {fwd_compile:5.1f} s), memory {fwd_mem / 2**20:8.1f} MiB")
    print(f"gradient {grad_s:7.3f} s (compile {grad_compile:5.1f} s), memory {grad_mem / 2**20:8.1f} MiB")
    print(f"gradient / forward: {ratio:.2f} (target <= 5: {_verdict(ratio, 5.0, '')}), peak RSS {rss / 2**20:.0f} MiB")
    print(f"gradient compile: {grad_compile:.1f} s (target <= {COMPILE_TARGET_S:g} s: "
          f"{_verdict(grad_compile, COMPILE_TARGET_S, ' s')})")
    write_result(args.out, "bench_sensitivity", {
        "model": {"n_panels": model.aero.panels.n_panels, "n_modes": args.modes, "n_parameters": n_parameters,
                  "stations": problem.stations.n_stations},
        "cases": problem.n_cases, "duration_s": args.duration, "dt_s": problem.dt,
        "forward_s": fwd_s, "forward_compile_s": fwd_compile, "gradient_s": grad_s,
        "gradient_compile_s": grad_compile, "gradient_over_forward": ratio,
        "forward_memory_bytes": fwd_mem, "gradient_memory_bytes": grad_mem, "peak_rss_bytes": rss,
        "target": "gradient <= 5 x forward", "gradient_compile_target_s": COMPILE_TARGET_S,
        "gradient_compile_met": bool(grad_compile <= COMPILE_TARGET_S)})


if __name__ == "__main__":
    main()
