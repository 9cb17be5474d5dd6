"""How far a case's aerodynamics may sit from its Mach number: the loads
of the generic transport with the DLM and the steady VLM at `M + dM`
against those at `M` itself, all else (airspeed, density, trim rule,
database) at `M`.

Run: python benchmarks/bench_mach_grid.py [--out FILE.json]

MTOW, mid c.g., default mesh, 20 modes, unsteady (nodal RFA with input
states). Points: V_C at sea level (Mach 0.50, subsonic) and V_D at 8000 m
(Mach 0.93, near M_D). Cases: vertical 1-cos gusts of 9 m and 107 m (the
campaign's amplitude at that speed) and the balanced 2.5 g maneuver. The
measure per case and offset: the largest change of a station's peak load
(max over time of |load|) over all stations, per component Fz, Mx, My,
relative to that component's largest peak over the stations; and the
same at the wing root. A grid of Mach step `h` puts a case at most `h/2`
from its aerodynamics.
"""

import argparse
import pathlib

import numpy as np
from _common import write_result

import flexjax
from flexjax.aero import default_reduced_frequencies, dlm_aic, fit_model_rfa, vlm_aic
from flexjax.campaign import design_mach, gust_alleviation
from flexjax.models import transport_aircraft

OFFSETS = (0.0, 0.001, 0.0025, 0.005, 0.01)
POINTS = (("VC", 0.0), ("VD", 8000.0))
COMPONENTS = {"Fz": 2, "Mx": 3, "My": 4}


def peaks(aircraft, model, speed: str, altitude: float, offset: float) -> dict:
    """Peak station loads `(S, 6)` of the three cases, aerodynamics at `M + offset`."""
    mach = design_mach(aircraft, model, speed, altitude)
    aero_mach = mach + offset
    b = 0.5 * model.aero.chord_m
    k = default_reduced_frequencies()
    steady = vlm_aic(model.aero.panels, aero_mach)
    loads = aircraft.extra_loads(model, mach, altitude)
    out = {}
    for n_z in (1.0, 2.5):
        condition = flexjax.FlightCondition(model, mach, altitude, load_factor=n_z, extra_loads=loads, aic=steady)
        tr = flexjax.trim(condition, alpha_limit_deg=aircraft.alpha_limit_deg)
        rfa = fit_model_rfa(model, condition.aero, nodal=True, Q_k=dlm_aic(model.aero.panels, aero_mach, k / b))
        if n_z == 1.0:
            U = float(condition.airspeed)
            cases = {f"gust H{H:g}": flexjax.cases.gust_encounter(
                tr, gradient_m=H, alleviation=gust_alleviation(aircraft, speed, altitude), rfa=rfa,
                duration=(10.0 + 2 * 107.0 + 60.0) / U + 1.0) for H in (9.0, 107.0)}
        else:
            cases = {"balanced 2.5 g": flexjax.cases.balanced_maneuver(tr, duration=0.2, rfa=rfa)}
        for name, case in cases.items():
            r = flexjax.run_case(case, n_out=121, integrator=flexjax.FixedStep(5e-3))
            out[name] = np.abs(np.asarray(r.station_loads)).max(axis=0)
    return out, mach


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(pathlib.Path(__file__).parent / "results" / "bench_mach_grid.json"))
    args = parser.parse_args()
    aircraft = transport_aircraft(n_modes=20, aero_mesh="default")
    model = aircraft.model("mtow", "mid")
    root = model.stations.names.index("wing_right_00")
    rows = []
    for speed, altitude in POINTS:
        exact, mach = peaks(aircraft, model, speed, altitude, 0.0)
        for offset in OFFSETS[1:]:
            shifted, _ = peaks(aircraft, model, speed, altitude, offset)
            for case, ref in exact.items():
                row = {"speed": speed, "altitude_m": altitude, "mach": mach, "offset": offset, "case": case}
                for comp, c in COMPONENTS.items():
                    change = shifted[case][:, c] - ref[:, c]
                    row[f"{comp}_worst_station"] = float(np.abs(change).max() / ref[:, c].max())
                    row[f"{comp}_wing_root"] = float(change[root] / ref[root, c])
                rows.append(row)
                print(f"M {mach:.3f} ({speed}, {altitude:.0f} m) dM {offset:+.4f} {case:15s} worst station "
                      + ", ".join(f"{k} {100 * row[f'{k}_worst_station']:.3f} %" for k in COMPONENTS)
                      + "; wing root " + ", ".join(f"{k} {100 * row[f'{k}_wing_root']:+.3f} %" for k in COMPONENTS),
                      flush=True)
    worst = {f"{o:g}": max(max(r[f"{k}_worst_station"] for k in COMPONENTS) for r in rows if r["offset"] == o)
             for o in OFFSETS[1:]}
    print("worst over cases, stations and components, per offset:",
          ", ".join(f"dM {o}: {100 * w:.3f} %" for o, w in worst.items()))
    write_result(args.out, "bench_mach_grid", {"rows": rows, "worst_per_offset": worst})


if __name__ == "__main__":
    main()
