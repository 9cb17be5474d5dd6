"""How many output times a case needs: the peak loads lost between outputs.

Run: python benchmarks/bench_output_sampling.py [--out FILE.json]

Coarse transport (MTOW, mid c.g., 12 modes), Mach 0.85 at 6000 m, vertical
1-cos gusts of 9, 30 and 107 m, quasi-steady. Each gust is integrated once
with a fixed step of 1 ms and its loads kept at every step (the reference);
outputs every `s` ms are then those of its samples with that stride, at
every phase. The measure: the largest loss of a station's peak incremental
load (max over time of |load - 1 g load|) over the stations, relative to
that component's largest peak over the stations (Fz, Mx, My), at the worst
phase. Spacings are given per gust length (2 H / V, what
`flexjax/_dynamics/_resolution.py` sees) and per period of the highest
retained mode (what the structure responds at).
"""

import argparse
import pathlib

import numpy as np
from _common import write_result

import flexjax
from flexjax.models import transport_aircraft

DT = 1e-3
GRADIENTS = (9.0, 30.0, 107.0)
PER_EVENT = (2, 4, 6, 8, 12, 16)
PER_MODE_PERIOD = (4, 8, 16, 20)
COMPONENTS = {"Fz": 2, "Mx": 3, "My": 4}


def worst_loss(increments: np.ndarray, stride: int) -> float:
    """The worst loss (over phases, stations, components) of the peaks of
    `increments` `(T, S, 6)` sampled every `stride` steps, relative to the
    component's largest peak over the stations."""
    peaks = np.abs(increments).max(axis=0)
    worst = 0.0
    for phase in range(stride):
        sampled = np.abs(increments[phase::stride]).max(axis=0)
        for c in COMPONENTS.values():
            worst = max(worst, float(((peaks[:, c] - sampled[:, c]) / peaks[:, c].max()).max()))
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(pathlib.Path(__file__).parent / "results" / "bench_output_sampling.json"))
    args = parser.parse_args()
    model = transport_aircraft(n_modes=12, aero_mesh="coarse").model("mtow", "mid")
    condition = flexjax.FlightCondition(model, 0.85, 6000.0)
    trim = flexjax.trim(condition)
    f_max = float(np.max(model.modes.frequency_hz))
    mode_period = 1.0 / f_max
    lengths, losses = {}, {"gust length": {}, "mode period": {}}
    for H in GRADIENTS:
        case = flexjax.cases.gust_encounter(trim, gradient_m=H)
        event = case.event_durations_s()[0]
        lengths[f"H{H:g}"] = event
        n = int(round(float(case.t_end) / DT)) + 1
        loads = np.asarray(flexjax.run_case(case, n_out=n, integrator=flexjax.FixedStep(DT)).station_loads)
        increments = loads - loads[0]
        for basis, span, counts in (("gust length", event, PER_EVENT), ("mode period", mode_period, PER_MODE_PERIOD)):
            for samples in counts:
                stride = max(1, int(round(span / samples / DT)))
                loss = worst_loss(increments, stride)
                losses[basis].setdefault(f"H{H:g}", {})[str(samples)] = loss
                print(f"H {H:5.0f} m (2H/V {1e3 * event:4.0f} ms): {samples:2d} per {basis} "
                      f"(every {stride:3d} ms): worst station loses {100 * loss:5.2f} % of its peak", flush=True)
    write_result(args.out, "bench_output_sampling",
                 {"dt_s": DT, "highest_mode_hz": f_max, "mach": 0.85, "altitude_m": 6000.0, "gust_length_s": lengths,
                  "worst_loss_per_gust_length": losses["gust length"],
                  "worst_loss_per_mode_period": losses["mode period"]})


if __name__ == "__main__":
    main()
