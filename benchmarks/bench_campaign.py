"""The generic transport as a loads engineer meets it: balance and trim of
every mass case and c.g. variant, and the full CS-25 campaign.

Run: python benchmarks/bench_campaign.py [--coarse] [--balance-only] [--quasi-steady] [--kinds 1,3]
     [--out FILE.json]

1. Balance (default mesh, 20 modes): per mass case and c.g. variant the
   c.g. and the neutral point in % MAC (panels alone, and with the example
   aerodynamic database at cruise), the static margin, the 1 g cruise trim
   (Mach 0.83, 10,668 m: alpha, stabiliser, elevator, thrust, tail load as
   a share of the weight, L/D) and the CS 25.337 trims at V_C, 3000 m.
2. The campaign of `flexjax campaign` with its defaults (3 mass cases x 3
   c.g. x 4 altitudes x V_A/V_B/V_C/V_D x 10 gradients x 4 directions, plus
   the balanced maneuvers, rolls and yaws), through the sweep machinery:
   cases, points left out, set-up and sweep times, per case, and the
   envelope's critical cases. Unsteady aerodynamics (the command's
   default) unless `--quasi-steady`; `--kinds` flies only those kinds of
   case (0 gusts, 1 balanced maneuvers, 2 rolls, 3 yaws) and skips the
   balance.
"""

import argparse
import pathlib
import tempfile
import time

import jax.numpy as jnp
import numpy as np
from _common import write_result

import flexjax
from flexjax.models import DESIGN_SPEEDS, transport_aero_correction, transport_mass_case

CRUISE = (0.83, 10_668.0)


def _tail_share(tr) -> float:
    """Lift of the HTP panels at the trim state over the weight."""
    s, state, model = tr.condition.aero, tr.state, tr.condition.model
    w = s.normalwash(state.V, state.Omega, state.eta, state.eta_dot, tr.controls, jnp.zeros_like(s.control_point))
    q = 0.5 * float(flexjax.aero.isa(float(tr.condition.altitude_m)).density) * float(jnp.sum(state.V**2))
    lift = -q * np.asarray(s.area * (s.Q @ w) * s.normal[:, 2])
    names = model.aero.panels.surface_names
    htp = np.isin(np.asarray(model.aero.panels.surface), [names.index("htp_right"), names.index("htp_left")])
    return float(lift[htp].sum() / (float(model.structure.total_mass) * 9.80665))


def balance(mesh: str) -> list[dict]:
    rows = []
    deg = lambda x: float(np.degrees(float(x)))
    for mass in ("mtow", "mzfw", "oew"):
        for cg in ("forward", "mid", "aft") if mass != "oew" else ("mid",):  # OEW: no payload, one loading
            model = transport_mass_case(mass, n_modes=20, aero_mesh=mesh, cg=cg)
            mach, altitude = CRUISE
            database = transport_aero_correction(model, mach, altitude)
            panels = flexjax.cases.longitudinal_stability(model, mach)
            st = flexjax.cases.longitudinal_stability(model, mach, extra_loads=database, altitude_m=altitude)
            tr = flexjax.trim(flexjax.FlightCondition(model, mach, altitude, extra_loads=database))
            weight = float(model.structure.total_mass) * 9.80665
            row = {"mass_case": mass, "cg": cg, "mass_kg": float(model.structure.total_mass),
                   "cg_percent_mac": st["cg_percent_mac"], "np_panels_percent_mac": panels["neutral_point_percent_mac"],
                   "np_percent_mac": st["neutral_point_percent_mac"], "static_margin_percent_mac":
                   st["static_margin_percent_mac"], "cruise_alpha_deg": deg(tr.alpha),
                   "cruise_stabiliser_deg": deg(tr.stabiliser), "cruise_elevator_deg": deg(tr.pitch),
                   "cruise_thrust_kN": float(tr.thrust_N) / 1e3, "cruise_tail_lift_per_weight": _tail_share(tr),
                   "cruise_lift_to_drag": weight / float(tr.thrust_N)}
            vc = float(DESIGN_SPEEDS.mach("VC", 3000.0))
            database = transport_aero_correction(model, vc, 3000.0)
            for n_z in (2.5, -1.0):
                m = flexjax.trim(flexjax.FlightCondition(model, vc, 3000.0, load_factor=n_z, extra_loads=database))
                row[f"vc_3000m_n{n_z:+g}_alpha_deg"] = deg(m.alpha)
                row[f"vc_3000m_n{n_z:+g}_elevator_deg"] = deg(m.pitch)
            rows.append(row)
            print(f"{mass:4s} {cg:7s} c.g. {row['cg_percent_mac']:5.1f} % MAC, NP {row['np_percent_mac']:5.1f} "
                  f"(panels {row['np_panels_percent_mac']:5.1f}), SM {row['static_margin_percent_mac']:5.1f}; cruise "
                  f"alpha {row['cruise_alpha_deg']:5.2f}, stabiliser {row['cruise_stabiliser_deg']:5.2f}, elevator "
                  f"{row['cruise_elevator_deg']:5.2f} deg, tail {100 * row['cruise_tail_lift_per_weight']:+5.1f} % W, "
                  f"L/D {row['cruise_lift_to_drag']:4.1f}; V_C 3000 m 2.5 g elevator "
                  f"{row['vc_3000m_n+2.5_elevator_deg']:5.2f}, -1 g {row['vc_3000m_n-1_elevator_deg']:5.2f} deg")
    print(markdown_table(rows))
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The balance rows as the table of docs/transport.md ("Measured")."""
    lines = ["| mass case | c.g. | c.g. [% MAC] | NP [% MAC] (panels alone) | static margin [% MAC] | cruise alpha "
             "[deg] | stabiliser [deg] | tail lift [% W] | L/D | V_C, 3000 m: elevator at 2.5 g / -1 g [deg] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mass_case']} | {r['cg'] if r['mass_case'] != 'oew' else '-'} | {r['cg_percent_mac']:.1f} | "
                     f"{r['np_percent_mac']:.1f} ({r['np_panels_percent_mac']:.1f}) | "
                     f"{r['static_margin_percent_mac']:.1f} | {r['cruise_alpha_deg']:.2f} | "
                     f"{r['cruise_stabiliser_deg']:.2f} | {100 * r['cruise_tail_lift_per_weight']:.1f} | "
                     f"{r['cruise_lift_to_drag']:.1f} | {r['vc_3000m_n+2.5_elevator_deg']:.2f} / "
                     f"{r['vc_3000m_n-1_elevator_deg']:.2f} |")
    return "\n".join(lines)


def campaign(mesh: str, quasi_steady: bool, kinds=None) -> dict:
    from flexjax.campaign import CAMPAIGN_GRADIENTS, KINDS, SPEEDS, campaign_cases, case_matrix

    left_out = []

    def say(text):  # trims as they go, on one line each; points left out kept for the record
        print(text, flush=True)
        if text.startswith("left out"):
            left_out.append(text)

    t0 = time.perf_counter()
    aircraft = flexjax.models.transport_aircraft(n_modes=20, aero_mesh=mesh)
    matrix = case_matrix(aircraft, gradients=CAMPAIGN_GRADIENTS, altitudes=(0.0, 4000.0, 8000.0, 12000.0),
                         mass_cases=("mtow", "mzfw", "oew"), speeds=SPEEDS, cgs=("forward", "mid", "aft"),
                         maneuvers=True, say=say)
    if kinds is not None:
        matrix = matrix.select(kind=tuple(KINDS[k] for k in kinds))
    cases, params, _ = campaign_cases(aircraft, matrix, quasi_steady=quasi_steady, say=say)
    setup = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        print(f"set-up {setup:.0f} s; sweeping {len(cases)} cases", flush=True)
        out = flexjax.sweep(cases, pathlib.Path(d) / "campaign.h5", parameters=params, chunk_size=64, n_out=121,
                            integrator=flexjax.FixedStep(5e-3), progress=True)
        seconds = time.perf_counter() - t0
        data = flexjax.SweepFile.read(pathlib.Path(d) / "campaign.h5")
        env = data.envelope()
        names = data.station_names
    kind = np.asarray(params["kind"])
    critical = {}
    for station in ("wing_right_00", "htp_right_root", "vtp_root", "fuselage_08"):
        for component, axis in (("Fz", 2), ("Mx", 3), ("Fy", 1)):
            for side in ("max", "min"):
                c = int(env[side]["case"][names.index(station), axis])
                critical[f"{station} {component} {side}"] = {
                    "value": float(env[side]["value"][names.index(station), axis]),
                    "n_z": float(env[side]["load_factor"][names.index(station), axis, 2]),
                    **{k: float(np.asarray(v)[c]) for k, v in params.items()}}
    result = {"quasi_steady": quasi_steady, "cases": len(cases),
              **{name: int(np.sum(kind == k)) for k, name in enumerate(("gusts", "balanced_maneuvers", "rolls", "yaws"))},
              "points_left_out": left_out, "setup_s": setup, "sweep_s": seconds,
              "sweep_s_per_case": seconds / len(cases), "failed": list(out["failed"]), "critical": critical}
    print(f"campaign ({'quasi-steady' if quasi_steady else 'unsteady'}): {result['cases']} cases ({result['gusts']} "
          f"gusts, {result['balanced_maneuvers']} balanced maneuvers, {result['rolls']} rolls, {result['yaws']} yaws), "
          f"{len(left_out)} points left out; set-up (models, trims, RFAs) {setup:.0f} s, sweep {seconds:.0f} s "
          f"({1e3 * result['sweep_s_per_case']:.0f} ms per case, compile included)")
    for key, row in critical.items():
        print(f"  {key:22s} {row['value']:12.4g}  kind {row['kind']:.0f} speed {row['speed']:.0f} mass "
              f"{row['mass_case']:.0f} c.g. {row['cg']:.0f} altitude {row['altitude_m']:.0f} m H {row['gradient_m']:.0f} "
              f"n_z {row['n_z']:.2f}")
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--coarse", action="store_true")
    parser.add_argument("--balance-only", action="store_true")
    parser.add_argument("--quasi-steady", action="store_true")
    parser.add_argument("--kinds", help="kinds of case to fly, comma separated (default all)")
    parser.add_argument("--out", default=str(pathlib.Path(__file__).parent / "results" / "bench_campaign.json"))
    args = parser.parse_args()
    mesh = "coarse" if args.coarse else "default"
    kinds = None if args.kinds is None else [int(k) for k in args.kinds.split(",")]
    figures = {"mesh": mesh} if kinds else {"mesh": mesh, "balance": balance(mesh)}
    if not args.balance_only:
        figures["campaign"] = campaign(mesh, args.quasi_steady, kinds)
        figures["campaign"]["kinds"] = kinds
    write_result(args.out, "bench_campaign", figures)


if __name__ == "__main__":
    main()
