"""Unsteady gust loads at speed, beside quasi-steady in the same run.

Run: python benchmarks/bench_unsteady.py [--cases 512] [--out benchmarks/results/bench_unsteady.json]

Gusts: 2 s vertical and lateral 1-cos gusts (H = 9-107 m) from a 1 g trim at
Mach 0.6, sea level; fixed step 5 ms, loads by the coupled force summation
at all stations, 101 outputs. Unsteady aerodynamics: the default nodal RFA
(DLM at 15 reduced frequencies up to 1.2, 8 poles, lag states per input
direction; `flexjax.aero.fit_model_rfa(..., nodal=True)`).

(a) one case after compilation on the fine transport (1040 panels, 20
    modes; `run_case`, the least of 7 after the first, and their median), (b) `--cases` cases on the default transport (564 panels, 20
    modes), sweep chunks of 64, (c) per model: one vector-field evaluation
    (compiled loop; and its flops and bytes by XLA's cost analysis, which do
    not vary with the machine's load), the sweep's compile time, the set-up (DLM, RFA fit with
    every projection). Targets of issue 13 beside each figure.
"""

import argparse
import time

import jax.numpy as jnp
import numpy as np
from _common import evaluation_cost, per_evaluation, write_result
from bench_sweep import timed_sweep

import flexjax
from flexjax import aero

MACH = 0.6


def setup(model):
    """Trim, DLM and RFA of a model, timed."""
    condition = flexjax.FlightCondition(model, MACH, extra_loads=flexjax.models.transport_aero_correction(model, MACH))
    trim = flexjax.trim(condition)
    t0 = time.perf_counter()
    trim = flexjax.trim(condition)
    trim_s = time.perf_counter() - t0
    k = aero.default_reduced_frequencies() / (0.5 * model.aero.chord_m)
    t0 = time.perf_counter()
    model = aero.with_aic(model, MACH, k)
    dlm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rfa = aero.fit_model_rfa(model, condition.aero, nodal=True)
    fit_s = time.perf_counter() - t0
    return trim, rfa, {"trim_repeat_s": trim_s, "dlm_s": dlm_s, "rfa_fit_and_projections_s": fit_s,
                       "rfa_max_error": float(np.max(rfa.error)), "n_lag_states": int(np.prod(rfa.state_shape)),
                       "lag_state_shape": list(rfa.state_shape)}


def gusts(trim, n, rfa):
    H = np.linspace(9.0, 107.0, n)
    return [flexjax.cases.gust_encounter(trim, gradient_m=float(h), lateral=bool(i % 2), duration=2.0, rfa=rfa,
                                         label="gust") for i, h in enumerate(H)]


def evaluation_s(case, panel_wise: bool = False):
    """Seconds per vector-field evaluation of a case's loads (all of them:
    aerodynamics, thrust, drag table) with full coupling, as the integrator
    evaluates them (`for_integration`: the 1-cos gust in closed form), or
    `panel_wise` (the gust evaluated at every panel, as before issue 13)."""
    eom = case.system
    y0 = case.initial_state(eom)
    state = case.loads.initial_state(eom)
    if state is not None:
        y0 = flexjax.State(y0.position, y0.quaternion, y0.V, y0.Omega, y0.eta, y0.eta_dot, aero=state)
    loads = case.loads if panel_wise else case.loads.for_integration(eom)
    args = flexjax.VectorFieldArgs(eom, flexjax.FullCoupling(), loads, jnp.asarray(9.80665))
    return per_evaluation(args, y0, loop=500)[0], evaluation_cost(args, y0)


def timed_cases(cases):
    """Compile time, and the least and the median seconds per case of
    `run_case` (trajectory and station loads), compiled once for the first
    case. The least is the code's cost (what a run on this shared machine
    adds to it, up to 1.5x, is not the code's), as `timeit` reports it."""
    times = []
    for case in cases:
        t0 = time.perf_counter()
        np.asarray(flexjax.run_case(case, n_out=101, integrator=flexjax.FixedStep(5e-3)).station_loads)
        times.append(time.perf_counter() - t0)
    return times[0] - float(np.median(times[1:])), float(np.min(times[1:])), float(np.median(times[1:]))


def one_model(model, n_cases, chunk):
    """Set-up, evaluation cost and cases of one model; `chunk = 1` flies the
    cases one at a time (`run_case`), else as a sweep in chunks."""
    trim, rfa, info = setup(model)
    out = {"n_panels": model.aero.panels.n_panels, "n_modes": model.n_modes, "n_grids": model.n_grids, **info}
    for name, r in (("quasi_steady", None), ("unsteady", rfa)):
        cases = gusts(trim, n_cases, r)
        median = None
        if chunk == 1:
            compile_s, per_case, median = timed_cases(cases)
            total, size = per_case * n_cases, 1
        else:
            size = min(chunk, n_cases)
            first = timed_sweep(cases[:size], size)
            warm = timed_sweep(cases[:size], size)
            total = warm if n_cases == size else timed_sweep(cases, size)
            compile_s, per_case = first - warm, total / n_cases
        seconds, cost = evaluation_s(cases[0])
        out[name] = {"vector_field_s": seconds, "vector_field_flops": cost["flops"],
                     "vector_field_bytes": cost["bytes"],
                     "vector_field_panel_wise_s": evaluation_s(cases[0], panel_wise=True)[0],
                     "compile_s": compile_s, "sweep_s": total,
                     "per_case_s": per_case, "per_case_median_s": median, "n_cases": n_cases, "chunk": size}
    out["unsteady_over_quasi_steady"] = out["unsteady"]["per_case_s"] / out["quasi_steady"]["per_case_s"]
    return out


def report(label, r, target_case_s=None):
    print(f"{label}: {r['n_panels']} panels, {r['n_modes']} modes, {r['n_grids']} grids; lag states "
          f"{r['lag_state_shape']} = {r['n_lag_states']}; RFA max error {r['rfa_max_error']:.4f}")
    print(f"  set-up: DLM {r['dlm_s']:.1f} s, RFA fit and projections {r['rfa_fit_and_projections_s']:.2f} s "
          f"(target 5 s at ~1000 panels); repeated trim {r['trim_repeat_s']:.3f} s (target 0.3 s)")
    for name in ("quasi_steady", "unsteady"):
        x = r[name]
        print(f"  {name:12s}: {x['vector_field_s'] * 1e6:7.1f} us per evaluation ({x['vector_field_flops'] / 1e3:.0f} "
              f"kflop, {x['vector_field_bytes'] / 1e6:.2f} MB by XLA's cost analysis; gust panel by panel "
              f"{x['vector_field_panel_wise_s'] * 1e6:.1f} us); {x['n_cases']} cases in "
              f"{x['sweep_s']:.2f} s ({x['per_case_s']:.3f} s per case"
              f"{'' if x['per_case_median_s'] is None else ' least, %.3f s median' % x['per_case_median_s']}, "
              f"chunks of {x['chunk']}); compile "
              f"{x['compile_s']:.1f} s (target 20 s)")
    ratio = r["unsteady_over_quasi_steady"]
    print(f"  unsteady / quasi-steady per case: {ratio:.2f} (target 2)")
    if target_case_s is not None:
        s = r["unsteady"]["per_case_s"]
        verdict = "met" if s <= target_case_s else f"missed by {s / target_case_s:.1f}x"
        m = r["unsteady"]["per_case_median_s"]
        print(f"  unsteady per case {s:.3f} s (least of 7; median {m:.3f} s) against {target_case_s} s: {verdict}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=512)
    parser.add_argument("--out", default="benchmarks/results/bench_unsteady.json")
    args = parser.parse_args()
    fine = one_model(flexjax.models.generic_transport(n_modes=20, aero_mesh="fine"), 8, 1)
    report("(a) fine transport, one case at a time", fine, 0.25)
    default = one_model(flexjax.models.generic_transport(n_modes=20), args.cases, 64)
    report(f"(b) default transport, {args.cases} cases", default)
    total = default["unsteady"]["sweep_s"]
    print(f"  {args.cases} unsteady cases in {total:.1f} s against 30 s: "
          f"{'met' if total <= 30 else f'missed by {total - 30:.1f} s'}")
    write_result(args.out, "bench_unsteady", {"a_fine_one_case": fine, "b_default_sweep": default, "targets": {
        "a_per_case_s": 0.25, "b_512_cases_s": 30.0, "unsteady_over_quasi_steady": 2.0, "compile_s": 20.0,
        "rfa_setup_s": 5.0, "trim_repeat_s": 0.3}})


if __name__ == "__main__":
    main()
