"""The vector field with aerodynamics at the default model size.

Run: python benchmarks/bench_aero.py [--out benchmarks/results/bench_aero.json]

Model: the generic transport, 564 panels, 20 elastic modes, Mach 0.5, sea
level, 16-pole RFA; a 1-cos gust (H = 107 m). Time per vector-field
evaluation inside a compiled loop (call overhead excluded), for: structure
only (no loads), + quasi-steady aerodynamics, + unsteady aerodynamics (RFA);
the differences are the cost of the aerodynamics. Also a 3 s gust simulation
with unsteady aerodynamics and the preprocessing times (DLM, RFA fit).
"""

import argparse
import time

import jax.numpy as jnp
import numpy as np
from _common import per_evaluation, write_result

import flexjax
from flexjax import aero


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/bench_aero.json")
    args = parser.parse_args()
    U, mach = 170.0, 0.5
    model = flexjax.models.generic_transport(n_modes=20)
    t0 = time.perf_counter()
    system = aero.AeroSystem.from_model(model, mach)
    vlm_s = time.perf_counter() - t0
    b = 0.5 * model.aero.chord_m
    k_red = aero.default_reduced_frequencies()
    t0 = time.perf_counter()
    model = aero.with_aic(model, mach, k_red / b)
    dlm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rfa = aero.fit_model_rfa(model, system, k_reduced=k_red, n_poles=16)
    fit_s = time.perf_counter() - t0
    gust = aero.OneMinusCosineGust(107.0, aero.design_gust_velocity(107.0, 0.0), (0.0, 0, -1),
                                   float(model.aero.panels.control_point[:, 0].max()) + 5.0, U)
    eom = flexjax.EOMSystem.from_model(model)
    n = model.n_modes
    y0 = flexjax.State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.array([U, 0, 2.0]), jnp.zeros(3),
                       jnp.ones(n), jnp.zeros(n), aero=jnp.zeros(rfa.state_shape))
    variants = {
        "structure_only": flexjax.NoLoads(),
        "quasi_steady": aero.QuasiSteadyAerodynamics(system, 0.0, gust=gust),
        "unsteady_rfa": aero.UnsteadyAerodynamics(system, rfa, 0.0, gust=gust),
    }
    times = {}
    for name, loads in variants.items():
        vf_args = flexjax.VectorFieldArgs(eom, flexjax.FullCoupling(), loads, jnp.asarray(0.0))
        times[name] = per_evaluation(vf_args, y0, loop=500)[0]
        print(f"{name:15s} {times[name] * 1e6:9.1f} us per vector-field evaluation")
    case = flexjax.cases.FreeFlight([U, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 3.0, gravity=False,
                                    external=variants["unsteady_rfa"])
    t0 = time.perf_counter()
    flexjax.simulate(eom, case)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    flexjax.simulate(eom, case)
    sim_s = time.perf_counter() - t0
    print(f"3 s gust, unsteady: {sim_s:.2f} s (compile {first - sim_s:.2f} s); preprocessing: VLM "
          f"{vlm_s:.2f} s, DLM {len(k_red)} k {dlm_s:.2f} s, RFA fit {fit_s:.2f} s (max error "
          f"{float(np.max(rfa.error)):.4f})")
    write_result(args.out, "bench_aero", {
        "model": {"n_panels": model.aero.panels.n_panels, "n_modes": n, "n_poles": rfa.n_poles,
                  "n_lag_states": int(np.prod(rfa.state_shape))},
        "vector_field_s": times,
        "aero_share_unsteady": 1 - times["structure_only"] / times["unsteady_rfa"],
        "gust_3s_unsteady_s": sim_s, "gust_compile_s": first - sim_s,
        "preprocessing_s": {"vlm": vlm_s, "dlm": dlm_s, "rfa_fit": fit_s},
        "rfa_max_error": float(np.max(rfa.error)),
    })


if __name__ == "__main__":
    main()
