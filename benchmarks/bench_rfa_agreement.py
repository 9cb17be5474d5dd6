"""The default nodal RFA (8 poles, 128 minimum-state lags on the input
directions) and Roger's form on the inputs (8 poles x 130 inputs) against the
nodal Roger RFA with 16 poles and row states, on the default transport: peak
gust increments of the right wing-root shear Fz and bending Mx, and the cost
of each.

Run: python benchmarks/bench_rfa_agreement.py [--out benchmarks/results/bench_rfa_agreement.json]

Vertical 1-cos gusts H = 9, 30, 60, 107 m (up), 2 s, from the 1 g trim at
Mach 0.6, sea level; fixed step 5 ms, coupled force summation, 201 outputs.
"""

import argparse
import time

import numpy as np
from _common import write_result

import flexjax
from flexjax import aero

MACH, GRADIENTS = 0.6, (9.0, 30.0, 60.0, 107.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/bench_rfa_agreement.json")
    args = parser.parse_args()
    model = flexjax.models.generic_transport(n_modes=20)
    condition = flexjax.FlightCondition(model, MACH, extra_loads=flexjax.models.transport_aero_correction(model, MACH))
    trim = flexjax.trim(condition)
    Q_k = aero.dlm_aic(model.aero.panels, MACH, aero.default_reduced_frequencies() / (0.5 * model.aero.chord_m))
    fits = {"minimum_state_128": aero.fit_model_rfa(model, condition.aero, Q_k=Q_k, nodal=True),
            "roger_inputs_8": aero.fit_model_rfa(model, condition.aero, Q_k=Q_k, nodal=True, states_per_pole=10**6),
            "row_states_16": aero.fit_model_rfa(model, condition.aero, Q_k=Q_k, nodal=True, n_poles=16,
                                                states="rows")}
    peaks, seconds = {}, {}
    for name, rfa in fits.items():
        peaks[name], times = [], []
        for H in GRADIENTS:
            t0 = time.perf_counter()
            run = flexjax.run_case(flexjax.cases.gust_encounter(trim, gradient_m=H, rfa=rfa, duration=2.0),
                                   n_out=201, integrator=flexjax.FixedStep(5e-3))
            root = np.asarray(run.station("wing_right_00"))
            times.append(time.perf_counter() - t0)
            peaks[name].append(np.abs(root - root[0]).max(axis=0)[[2, 3]])
        seconds[name] = float(np.median(times[1:]))
        print(f"{name}: {int(np.prod(rfa.state_shape))} lag states, max fit error {float(rfa.error.max()):.4f}, "
              f"{seconds[name]:.2f} s per case after compilation")
    reference = np.array(peaks["row_states_16"])
    difference = {k: np.array(peaks[k]) / reference - 1 for k in fits if k != "row_states_16"}
    for name, diff in difference.items():
        for H, d, x in zip(GRADIENTS, diff, peaks[name]):
            print(f"{name}, H = {H:5.1f} m: peak increments Fz {x[0] / 1e3:8.1f} kN, Mx {x[1] / 1e3:9.1f} kN m; "
                  f"against row states: Fz {100 * d[0]:+.2f} %, Mx {100 * d[1]:+.2f} %")
        print(f"{name}: largest difference {100 * np.abs(diff).max():.2f} % (target 1 %)")
    write_result(args.out, "bench_rfa_agreement", {
        "gradients_m": list(GRADIENTS), "peak_increment_Fz_Mx": {k: np.array(v).tolist() for k, v in peaks.items()},
        "relative_difference": {k: v.tolist() for k, v in difference.items()}, "seconds_per_case": seconds,
        "lag_states": {k: int(np.prod(r.state_shape)) for k, r in fits.items()},
        "max_fit_error": {k: float(r.error.max()) for k, r in fits.items()}})


if __name__ == "__main__":
    main()
