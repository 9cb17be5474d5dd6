"""Vector-field evaluation time and a 10 s free-flight simulation.

Run: python benchmarks/bench_eom.py [--out benchmarks/results/bench_eom.json]

Model: the embedded generic transport (59 grids) with n = 10, 30, 100 modes,
coupling "full", "none" and "physical". Vector-field times are per
evaluation inside a compiled loop of 2000 evaluations on changing states (so
call overhead is excluded, as inside the integrator); the simulation is a 10 s free flight with
|Omega| = 0.5 rad/s and elastic excitation, adaptive Tsit5 (rtol 1e-7, atol
1e-9, the defaults), 201 outputs. Compile times are reported apart.
"""

import argparse
import time

import jax.numpy as jnp
import numpy as np
from _common import per_evaluation, write_result

import flexjax


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/bench_eom.json")
    args = parser.parse_args()
    rows = []
    for n in (10, 30, 100):
        model = flexjax.models.generic_transport(n_modes=n)
        system = flexjax.EOMSystem.from_model(model)
        rng = np.random.default_rng(0)
        case = flexjax.cases.FreeFlight(
            [240.0, 5.0, -3.0], [0.3, -0.3, 0.25], rng.normal(size=n) * 20, rng.normal(size=n) * 20,
            10.0, gravity=False,
        )
        y0 = case.initial_state(system)
        for coupling in ("full", "none", "physical"):
            vf_args = flexjax.VectorFieldArgs(system, flexjax.get_coupling(coupling), flexjax.NoLoads(),
                                              jnp.asarray(0.0))
            vf_s, vf_compile = per_evaluation(vf_args, y0)
            t0 = time.perf_counter()
            flexjax.simulate(system, case, coupling=coupling)
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            flexjax.simulate(system, case, coupling=coupling)
            sim_s = time.perf_counter() - t0
            row = {"n_modes": n, "coupling": coupling, "vector_field_s": vf_s,
                   "vector_field_compile_s": vf_compile, "simulate_10s_s": sim_s,
                   "simulate_compile_s": first - sim_s}
            rows.append(row)
            print(f"n={n:4d} {coupling:9s} vector field {vf_s * 1e6:8.1f} us (loop compile {vf_compile:5.2f} s)"
                  f"   10 s flight {sim_s:7.3f} s (compile {first - sim_s:5.2f} s)")
    write_result(args.out, "bench_eom", {"results": rows})


if __name__ == "__main__":
    main()
