"""Linearisation, flutter sweep and continuous turbulence on the default transport.

Run: python benchmarks/bench_linear.py [--out benchmarks/results/bench_linear.json] [--coarse]

Model: the embedded generic transport (default mesh, 20 modes; `--coarse`
for the coarse mesh), Mach 0.8, with its nodal RFA (unsteady aerodynamics;
the lag states are states). Timed, each after its compilation (compile
times apart):

- one linearisation about the 1 g trim at 6000 m, V_C (`flexjax.linearize`):
  the first call (trace and compile) and a repeat at another airspeed;
- one flutter sweep over 50 airspeeds, 0.6 to 1.4 V_D at sea level, the
  aircraft trimmed at 1 g at each (`flexjax.flutter_sweep`);
- one continuous-turbulence analysis of every station load and load factor
  (`flexjax.continuous_turbulence`: 4000 frequencies), vertical.

The set-up (model, DLM, RFA fit) is reported apart.
"""

import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from _common import mesh_arguments, write_result

import flexjax
from flexjax.models import DESIGN_SPEEDS


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main():
    args, mesh = mesh_arguments(__doc__, "bench_linear")
    mach, altitude = 0.8, 6000.0

    def setup():
        model = flexjax.models.transport_mass_case("mtow", n_modes=20, aero_mesh=mesh)
        condition = flexjax.FlightCondition(model, mach, altitude, extra_loads=flexjax.models.transport_aero_correction(
            model, mach, altitude))
        return model, condition, flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True)

    (model, condition, rfa), setup_s = timed(setup)
    print(f"{model.name}: {model.n_modes} modes, {model.aero.panels.n_panels} panels; set-up {setup_s:.1f} s")
    v_c = float(DESIGN_SPEEDS.vc(altitude))
    flown = eqx.tree_at(lambda c: c.airspeed, condition, jnp.asarray(v_c))
    trimmed, trim_s = timed(lambda: flexjax.trim(flown))
    linear, first_s = timed(lambda: flexjax.linearize(trimmed, rfa=rfa))
    other = flexjax.trim(eqx.tree_at(lambda c: c.airspeed, condition, jnp.asarray(0.9 * v_c)))
    _, repeat_s = timed(lambda: flexjax.linearize(other, rfa=rfa).A.block_until_ready())
    n_states = linear.A.shape[0]
    print(f"linearisation: {n_states} states, {linear.n_panels} gust inputs, {len(linear.output_names)} outputs; "
          f"first {first_s:.2f} s (with compile), repeat {repeat_s:.3f} s; trim {trim_s:.2f} s")

    turbulence, turbulence_s = timed(lambda: flexjax.continuous_turbulence(linear))
    print(f"continuous turbulence: {len(turbulence.names)} outputs x {turbulence.omega.size} frequencies "
          f"{turbulence_s:.2f} s")

    sea_level = flexjax.FlightCondition(model, mach, 0.0, extra_loads=flexjax.models.transport_aero_correction(
        model, mach, 0.0))
    v_d = float(DESIGN_SPEEDS.vd(0.0))
    speeds = np.linspace(0.6, 1.4, 50) * v_d
    flutter, flutter_s = timed(lambda: flexjax.flutter_sweep(sea_level, speeds, rfa=rfa))
    print(f"flutter sweep: 50 speeds {speeds[0]:.0f}-{speeds[-1]:.0f} m/s {flutter_s:.1f} s "
          f"({flutter_s / 50:.2f} s per speed: trim, linearise, eigenvalues, tracking); "
          f"lowest instability {min(flutter.speed('flutter'), flutter.speed('divergence')):.0f} m/s, "
          f"margin {flutter.margin(v_d):.2f}")
    write_result(args.out, "bench_linear", {
        "mesh": mesh, "n_modes": model.n_modes, "n_panels": int(model.aero.panels.n_panels),
        "n_states": int(n_states), "n_outputs": len(linear.output_names), "setup_s": setup_s,
        "trim_s": trim_s, "linearize_first_s": first_s, "linearize_repeat_s": repeat_s,
        "turbulence_s": turbulence_s, "turbulence_frequencies": int(turbulence.omega.size),
        "flutter_sweep_50_s": flutter_s, "flutter_crossings": list(flutter.crossings),
        "flutter_margin": flutter.margin(v_d) if np.isfinite(flutter.margin(v_d)) else None})  # None: none found


if __name__ == "__main__":
    main()
