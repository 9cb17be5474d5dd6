"""`flexjax flutter` and `flexjax turbulence`: the linearised aircraft's
flutter sweep (V-g, V-f) and its CS 25.341(b) continuous-turbulence loads,
each as one job with its figures and an HDF5 file."""

import pathlib

import h5py
import numpy as np

from flexjax import (
    FlightCondition,
    continuous_turbulence,
    design_turbulence_intensity,
    flutter_sweep,
    linearize,
    mode_symmetry,
    trim,
)
from flexjax.aero import fit_model_rfa
from flexjax.campaign import Aircraft, gust_alleviation
from flexjax.models import GOLAND_ALTITUDE_M, goland_wing, transport_aircraft

from .._errors import ModelError
from .._files import atomic_path
from ._plots import flutter_diagram, spanwise_a_bar, turbulence_spectra


def point_model(aircraft: Aircraft, mass_case: str | None, cg: str | None):
    """`(mass case, c.g., model)` of a one-point job: by default the
    aircraft's "mtow" (else its first mass case) at "mid" (else its first
    variant)."""
    mass = mass_case or ("mtow" if "mtow" in aircraft.mass_cases else aircraft.mass_cases[0])
    loadings = aircraft.loadings(mass)
    cg = cg or ("mid" if "mid" in loadings else loadings[0])
    return mass, cg, aircraft.model(mass, cg)


def run_flutter(out_dir, *, goland: bool = False, aircraft: Aircraft | None = None, aero_mesh: str = "default",
                n_modes: int = 20, mass_case: str | None = None, cg: str | None = None, mach: float = 0.8,
                altitude_m: float = 0.0, speeds=None, say=print) -> dict:
    """A flutter sweep over airspeed at a fixed Mach number and altitude
    (non-matched), unsteady aerodynamics (nodal RFA): `aircraft` (default
    the generic transport of `n_modes` and `aero_mesh`) in `mass_case` at
    `cg` (`point_model`), trimmed at 1 g at each speed (default 0.6 to 1.4
    V_D), or with `goland` the Goland wing in straight flight (Mach 0.1,
    1867 m where the density is the published points' 1.02 kg/m^3, 120-190
    m/s). Writes `flutter.h5` and `flutter.png` (V-g, V-f) to `out_dir`."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if goland:
        model, mach, altitude_m, v_d = goland_wing(), 0.1, GOLAND_ALTITUDE_M, None
        condition = FlightCondition(model, mach, altitude_m)
        speeds = np.arange(120.0, 191.0, 5.0) if speeds is None else np.asarray(speeds, float)
    else:
        aircraft = transport_aircraft(n_modes=n_modes, aero_mesh=aero_mesh) if aircraft is None else aircraft
        mass_case, cg, model = point_model(aircraft, mass_case, cg)
        condition = FlightCondition(model, mach, altitude_m, extra_loads=aircraft.extra_loads(model, mach, altitude_m))
        v_d = float(aircraft.design_speeds.vd(altitude_m))
        speeds = np.linspace(0.6, 1.4, 17) * v_d if speeds is None else np.asarray(speeds, float)
    say(f"{model.name}: {model.n_modes} modes, {model.aero.panels.n_panels} panels; Mach {mach}, {altitude_m:.0f} m, "
        f"{len(speeds)} speeds {speeds[0]:.1f}-{speeds[-1]:.1f} m/s" + ("" if v_d is None else f", V_D {v_d:.1f} m/s"))
    rfa = fit_model_rfa(model, condition.aero, nodal=True)
    result = flutter_sweep(condition, speeds, rfa=rfa, trimmed=not goland)
    symmetry = {1: "symmetric ", -1: "antisymmetric ", 0: ""}
    try:
        sign = mode_symmetry(model)
    except ModelError:  # not mirror-symmetric: modes without the label
        sign = np.zeros(model.n_modes, dtype=int)
    for c in result.crossings:
        where = (f"already unstable at the first speed {c['speed_m_s']:.1f} m/s (below the sweep)" if c["at_start"]
                 else f"at {c['speed_m_s']:.1f} m/s")
        say(f"  {c['kind']} of {symmetry[sign[c['mode']]]}mode {c['mode']} {where}, {c['frequency_hz']:.2f} Hz"
            + (f" (beyond the RFA's fit range k <= {result.k_fit_max:g}: refit wider to trust it)"
               if c["outside_fit"] else ""))
    if not result.crossings:
        say("  no flutter or divergence in the sweep")
    if v_d is not None:
        margin = result.margin(v_d)
        if result.unstable_at_start:
            say("  CS 25.629: NOT shown: unstable at the sweep's first speed already (margin 0); sweep from lower")
        elif np.isfinite(margin):
            say(f"  CS 25.629: lowest instability / (1.15 V_D) = {margin:.2f} ({'met' if margin > 1 else 'NOT met'})")
        else:  # nothing in the sweep: the margin is at least its last speed's
            bound = speeds[-1] / (1.15 * v_d)
            say(f"  CS 25.629: no instability up to {speeds[-1]:.1f} m/s, so lowest instability / (1.15 V_D) >= "
                f"{bound:.2f} ({'met' if bound > 1 else 'not shown: extend the sweep'})")
    path = out / "flutter.h5"
    with atomic_path(path) as partial, h5py.File(partial, "w") as f:
        g = f.create_group("flutter")
        g.attrs.update(model=model.name, mach=mach, altitude_m=altitude_m, units="airspeed m/s, frequency Hz",
                       mass_case="" if goland else mass_case, cg="" if goland else cg)
        g["airspeed"], g["frequency_hz"], g["damping_ratio"] = result.airspeed, result.frequency_hz, \
            result.damping_ratio
        g["eigenvalue_real"], g["eigenvalue_imag"] = result.eigenvalue.real, result.eigenvalue.imag
        g["crossing_speed"] = np.array([c["speed_m_s"] for c in result.crossings])
        g["crossing_mode"] = np.array([c["mode"] for c in result.crossings], dtype=int)
        g["crossing_frequency_hz"] = np.array([c["frequency_hz"] for c in result.crossings])
        g.create_dataset("crossing_kind", data=[c["kind"] for c in result.crossings], dtype=h5py.string_dtype())
        g["crossing_at_start"] = np.array([c["at_start"] for c in result.crossings], dtype=bool)
        g["crossing_outside_fit"] = np.array([c["outside_fit"] for c in result.crossings], dtype=bool)
        g["outside_fit"] = result.outside_fit
        g.attrs["k_fit_max"] = result.k_fit_max
    figure = flutter_diagram(result, out / "flutter.png", v_d=v_d)
    return {"result": result, "path": str(path), "figures": [str(figure)]}


def run_turbulence(out_dir, *, aircraft: Aircraft | None = None, aero_mesh: str = "default", n_modes: int = 20,
                   mass_case: str | None = None, cg: str | None = None, mach: float = 0.8, altitude_m: float = 6000.0,
                   speed: str = "VC", say=print) -> dict:
    """CS 25.341(b) continuous turbulence of `aircraft` (default the generic
    transport of `n_modes` and `aero_mesh`) in `mass_case` at `cg`
    (`point_model`) at one flight point (1 g trim, unsteady aerodynamics):
    A-bar, N0 and the limit loads `y_1g +- U_sigma A-bar` of every station,
    vertical and lateral, with `U_sigma` of the altitude, the aircraft's
    `F_g` and `speed` ("VC", or "VD" for half). Writes `turbulence.h5` and
    figures to `out_dir`."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    aircraft = transport_aircraft(n_modes=n_modes, aero_mesh=aero_mesh) if aircraft is None else aircraft
    mass_case, cg, model = point_model(aircraft, mass_case, cg)
    condition = FlightCondition(model, mach, altitude_m, extra_loads=aircraft.extra_loads(model, mach, altitude_m))
    f_g = gust_alleviation(aircraft, "VC", altitude_m)
    intensity = float(design_turbulence_intensity(altitude_m, f_g, speed))
    say(f"{model.name} {mass_case}: Mach {mach}, {altitude_m:.0f} m, {float(condition.airspeed):.1f} m/s; "
        f"U_sigma {intensity:.2f} m/s TAS (F_g {f_g:.3f}, {speed})")
    tr = trim(condition)
    rfa = fit_model_rfa(model, condition.aero, nodal=True)
    path, figures, results = out / "turbulence.h5", [], {}
    with atomic_path(path) as partial, h5py.File(partial, "w") as f:
        f.attrs.update(model=model.name, mass_case=mass_case, mach=mach, altitude_m=altitude_m,
                       intensity_m_s=intensity, alleviation=f_g, speed=speed, scale_m=762.0)
        for direction in ("vertical", "lateral"):
            result = continuous_turbulence(linearize(tr, rfa=rfa, lateral=direction == "lateral"))
            results[direction] = result
            high, low = result.limit_loads(intensity)
            g = f.create_group(direction)
            g.create_dataset("names", data=list(result.names), dtype=h5py.string_dtype())
            for key, value in (("a_bar", result.a_bar), ("n0_hz", result.n0_hz), ("n0_change", result.n0_change),
                               ("y_1g", result.y0), ("limit_max", high), ("limit_min", low),
                               ("correlation", result.correlation)):
                g[key] = value
            g.attrs["n0_cutoff_rad_s"] = result.n0_cutoff_rad_s
            root = _reported_output(result, aircraft, direction)
            i = result.names.index(root)
            n0 = (f"N0 {result.n0_hz[i]:.2f} Hz (to {result.n0_cutoff_rad_s:.0f} rad/s"
                  + ("" if result.n0_converged[i] else
                     f"; not converged: {result.n0_change[i]:+.1%} from half that, it grows with the cut-off") + ")")
            say(f"  {direction}: {root} A-bar {result.a_bar[i] / 1e3:.1f} kN m per m/s, {n0}, "
                f"limit {low[i] / 1e3:.0f} .. {high[i] / 1e3:.0f} kN m")
            unconverged = int(np.count_nonzero(~result.n0_converged))
            if unconverged:
                say(f"  {direction}: N0 of {unconverged} of {len(result.names)} outputs changes by more than 1 % "
                    f"over the grid's upper half (n0_change in {path.name}): their N0 is the grid's, not converged")
            names = [root, root.replace("Mx", "Fz" if direction == "vertical" else "Fy")]
            figures.append(turbulence_spectra(result, names, out / f"psd_{direction}.png"))
        along = list(aircraft.stations or model.stations.names)
        y = np.asarray(model.stations.point)[[model.stations.index(s) for s in along], 1]
        figures.append(spanwise_a_bar(results["vertical"], along, y, out / "a_bar_wing.png"))
    return {"results": results, "path": str(path), "figures": [str(p) for p in figures]}


def _reported_output(result, aircraft: Aircraft, direction: str) -> str:
    """The output a turbulence job prints: in vertical turbulence the
    bending at the first of the aircraft's reported stations (the wing
    root), in lateral the fin root's (`vtp_root`) where the model has one;
    else the station's bending with the largest A-bar."""
    wanted = ((aircraft.stations[0] + ".Mx") if aircraft.stations else None) if direction == "vertical" \
        else "vtp_root.Mx"
    if wanted in result.names:
        return wanted
    bending = [i for i, name in enumerate(result.names) if name.endswith(".Mx")]
    return result.names[max(bending, key=lambda i: result.a_bar[i])]
