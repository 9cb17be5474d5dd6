"""The `flexjax` command line."""

import argparse
import pathlib
import sys
import warnings

import numpy as np

import flexjax
from flexjax import use_cpu_cores
from flexjax.aero import ALTITUDE_RANGE_M, GRADIENT_RANGE_M
from flexjax.campaign import CAMPAIGN_GRADIENTS, export_critical_loads, load_aircraft
from flexjax.models import (
    DESIGN_SPEEDS,
    TRANSPORT_CL_MAX,
    TRANSPORT_LIFT_SLOPE,
    transport_aero_correction,
    transport_aircraft,
)

from .._devices import compile_with_classic_emitters, use_compilation_cache
from .._errors import FlexjaxError, InputError
from ._demo import run_demo, update_readme
from ._gust_sweep import run_gust_sweep, write_envelope
from ._linear_jobs import run_flutter, run_turbulence
from ._report import write_report
from ._size_wing import run_wing_sizing


def _setup(args):
    """A ControlSetup from `--pitch A,B --roll A:-1,B:1 --yaw C --engines 1,2`, or None."""
    def pairs(text):
        out = []
        for item in filter(None, (text or "").split(",")):
            name, _, gain = item.partition(":")
            out.append((name, float(gain) if gain else 1.0))
        return out

    if not (args.pitch or args.roll or args.yaw or args.engines):
        return None
    engines = [int(g) for g in (args.engines or "").split(",") if g]
    return flexjax.ControlSetup(pitch=pairs(args.pitch), roll=pairs(args.roll), yaw=pairs(args.yaw),
                                engine_grids=engines)


def _load(args):
    """A model file, a Nastran deck (with --matrices), or the embedded transport."""
    if not args.model:
        return flexjax.models.generic_transport()
    if args.matrices or len(args.model) > 1 or not args.model[0].endswith((".h5", ".hdf5")):
        if not args.matrices:
            raise InputError("a Nastran deck needs --matrices (KGG, MGG, GM of the Nastran run)")
        return flexjax.read_nastran(args.model, matrices=args.matrices, n_modes=args.n_modes,
                                    control_setup=_setup(args), reference_chord_m=args.reference_chord,
                                    downwash=False if args.no_camber else None, station_grids=args.station_grids)
    return flexjax.load_model(args.model[0])


def _info(args) -> int:
    model = _load(args)
    print(model.summary())
    if model.aero is not None:
        st = flexjax.cases.longitudinal_stability(model, 0.0)
        print(f"  wing MAC {st['mac_m']:.3f} m, leading edge at x = {st['x_le_mac_m']:.3f} m; c.g. at "
              f"{st['cg_percent_mac']:.1f} % MAC, neutral point at {st['neutral_point_percent_mac']:.1f} % MAC, "
              f"static margin {st['static_margin_percent_mac']:.1f} % MAC (VLM, Mach 0, rigid, controls fixed)")
    if not args.model:
        _transport_cruise(model)
    res = flexjax.mean_axes_residuals(model)
    print("  mean-axes residuals (relative): " + ", ".join(f"{k} {v:.1e}" for k, v in res.items()))
    f = np.asarray(model.modes.frequency_hz)
    print("  mode  frequency [Hz]  damping [-]")
    for a in range(len(f)):
        print(f"  {a:4d}  {f[a]:14.4f}  {float(model.modes.damping_ratio[a]):11.4f}")
    if args.save:
        flexjax.save_model(model, args.save)
        print(f"  written to {args.save}")
    return 0


def _transport_cruise(model) -> None:
    """The embedded transport at its cruise point (Mach 0.83, 10,668 m) with
    its example aerodynamic database: stability and the 1 g trim; and its
    low design speeds (V_S1, V_A, V_B of CS 25.335) at sea level and 6000 m."""
    mach, altitude = 0.83, 10_668.0
    database = transport_aero_correction(model, mach, altitude)
    st = flexjax.cases.longitudinal_stability(model, mach, extra_loads=database, altitude_m=altitude)
    tr = flexjax.trim(flexjax.FlightCondition(model, mach, altitude, extra_loads=database))
    deg = lambda x: float(np.degrees(float(x)))
    print(f"  cruise Mach {mach}, {altitude:.0f} m, with the example database: neutral point at "
          f"{st['neutral_point_percent_mac']:.1f} % MAC, static margin {st['static_margin_percent_mac']:.1f} % MAC; "
          f"1 g trim alpha {deg(tr.alpha):.2f} deg, stabiliser {deg(tr.stabiliser):.2f} deg, elevator "
          f"{deg(tr.pitch):.2f} deg, thrust {float(tr.thrust_N) / 1e3:.0f} kN")

    mass = float(model.structure.total_mass)
    for h in (0.0, 6000.0):
        low = flexjax.cases.low_speeds(DESIGN_SPEEDS, mass, model.aero.area_m2, model.aero.chord_m,
                                       cl_max=TRANSPORT_CL_MAX, lift_slope=TRANSPORT_LIFT_SLOPE, altitude_m=h)
        print(f"  {h:6.0f} m (C_L,max {TRANSPORT_CL_MAX}): V_S1 {float(low['vs1_eas']):.1f}, V_A "
              f"{float(low['va_eas']):.1f}, V_B {float(low['vb_eas']):.1f}, V_C {float(low['vc_eas']):.1f} m/s EAS")


def _import(args) -> int:
    model = _load(args)
    print(model.summary())
    flexjax.save_model(model, args.out)
    print(f"  written to {args.out}")
    return 0


def _example_deck(args) -> int:
    deck = flexjax.models.write_example_deck(args.out, boxes="coarse" if args.coarse else "fine")
    print("bulk data: " + " ".join(str(p) for p in deck.bulk))
    print(f"matrices:  {deck.matrices}")
    print(f"controls:  {deck.control_setup!r}")
    print(f"aircraft:  {deck.aircraft} (for flexjax campaign --aircraft)")
    return 0


def _deck_arguments(p, required: bool) -> None:
    p.add_argument("model", nargs="+" if required else "*",
                   help="model HDF5 file, or Nastran bulk-data file(s) read as one deck (default: the embedded "
                        "generic transport)")
    p.add_argument("--matrices", nargs="+", metavar="FILE",
                   help="Nastran matrices (MSC HDF5 .h5, .op4, DMIG punch) with KGG (and MGG, GM)")
    p.add_argument("--n-modes", type=int, default=20, help="elastic modes to keep from the deck (default 20)")
    p.add_argument("--pitch", help="AESURF labels that pitch (trim), NAME[:GAIN],...")
    p.add_argument("--roll", help="AESURF labels that roll, NAME[:GAIN],... (+1 rolls to starboard)")
    p.add_argument("--yaw", help="AESURF labels that yaw, NAME[:GAIN],...")
    p.add_argument("--engines", help="engine grid ids, comma separated")
    p.add_argument("--reference-chord", type=float, metavar="M",
                   help="reference chord [m] of a deck without an AEROS card")
    p.add_argument("--no-camber", action="store_true", help="leave the deck's W2GJ camber and twist out")
    p.add_argument("--station-grids", choices=("set", "cluster"), default="set",
                   help="a MONPNT1 set that cuts an RBE2 cluster counts the set's grids only (set, as Nastran) "
                        "or the whole cluster (cluster)")


def _demo(args) -> int:
    summary = run_demo(args.out, aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes)
    if args.readme:
        update_readme(args.readme, summary["markdown"])
        print(f"table written into {args.readme}")
    return 0


def _floats(text):
    return tuple(float(x) for x in text.split(","))


def _list(text: str, option: str, choices) -> tuple[str, ...]:
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in items if x not in choices]
    if bad or not items:
        raise InputError(f"{option} {text!r}: choose from {', '.join(choices)} (comma separated)")
    return items


def _numbers(text: str, option: str, low: float, high: float, unit: str) -> tuple[float, ...]:
    try:
        values = _floats(text)
    except ValueError:
        raise InputError(f"{option} {text!r}: give numbers [{unit}], comma separated") from None
    bad = [v for v in values if not low <= v <= high]
    if bad:
        raise InputError(f"{option}: {bad[0]:g} {unit} is outside {low:g}..{high:g} {unit}")
    return values


def _mach(mach: float) -> None:
    if not 0.0 < mach < 1.0:
        raise InputError(f"--mach {mach:g}: the doublet-lattice aerodynamics need 0 < Mach < 1")


def _aircraft(args):
    """The aircraft of `--aircraft FILE`, else the generic transport, with
    `--n-modes` and `--coarse` (an aircraft file's own unless given)."""
    n_modes = getattr(args, "n_modes", None)
    if n_modes is not None and n_modes < 1:
        raise InputError(f"--n-modes {n_modes}: must be at least 1")
    mesh = "coarse" if args.coarse else None
    if args.aircraft:
        return load_aircraft(args.aircraft, n_modes=n_modes, aero_mesh=mesh)
    return transport_aircraft(n_modes=20 if n_modes is None else n_modes, aero_mesh=mesh or "default")


def _sweep_options(args) -> dict:
    """The campaign's arguments, checked before any model is built."""
    _mach(args.mach)
    if args.chunk < 1:
        raise InputError(f"--chunk {args.chunk}: must be at least 1")
    aircraft = _aircraft(args)
    # Without --aircraft the command's own defaults for the transport, with one the aircraft's.
    own = args.aircraft is not None
    mass_cases = args.mass_cases or (",".join(aircraft.mass_cases) if own else args.transport_mass_cases)
    variants = tuple(dict.fromkeys(cg for m in aircraft.mass_cases for cg in aircraft.loadings(m)))
    cgs = args.cgs or (",".join(variants) if own else args.transport_cgs)
    altitudes = args.altitudes or (",".join(f"{h:g}" for h in aircraft.altitudes_m) if own
                                   else args.transport_altitudes)
    return dict(gradients=_numbers(args.gradients, "--gradients", *GRADIENT_RANGE_M, "m"),
                altitudes=_numbers(altitudes, "--altitudes", *ALTITUDE_RANGE_M, "m"),
                mass_cases=_list(mass_cases, "--mass-cases", aircraft.mass_cases),
                cgs=_list(cgs, "--cgs", variants),
                speeds=_list(args.speeds, "--speeds", ("VA", "VB", "VC", "VD")) if args.speeds else None,
                mach=args.mach, maneuvers=args.maneuvers, chunk_size=args.chunk, quasi_steady=args.quasi_steady,
                restart=args.restart, flight_control=args.flight_control, aircraft=aircraft)


def _gust_sweep(args) -> int:
    run_gust_sweep(args.out, **_sweep_options(args))
    return 0


def _sweep_arguments(p, *, gradients, altitudes, mass_cases, speeds, cgs, maneuvers) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--aircraft", metavar="FILE.toml",
                   help="the aircraft file to fly (docs/aircraft.md; `flexjax example-deck` writes one beside its "
                        "deck); default the embedded generic transport")
    p.add_argument("--gradients", default=gradients, help=f"gust gradients H [m], comma separated (default {gradients})")
    p.add_argument("--altitudes", help=f"altitudes [m], comma separated (default: the aircraft file's; the "
                                       f"transport {altitudes})")
    p.add_argument("--mass-cases", help=f"mass cases of the aircraft, comma separated (default: all of an aircraft "
                                        f"file; the transport's mtow, mzfw, oew: {mass_cases})")
    p.add_argument("--cgs", help=f"c.g. variants (default: all of an aircraft file; the transport's mid, forward, "
                                 f"aft: {cgs})")
    p.set_defaults(transport_mass_cases=mass_cases, transport_cgs=cgs, transport_altitudes=altitudes)
    p.add_argument("--mach", type=float, default=0.6, help="Mach number (default 0.6; unless --speeds)")
    p.add_argument("--speeds", default=speeds,
                   help="design speeds from VA,VB,VC,VD: fly each altitude at V_A and V_B (CS 25.335(c), (d), "
                        "from each mass case's stall speed) and V_C/M_C, V_D/M_D of the transport; gusts at V_B, "
                        "V_C (U_ref) and V_D (half of it), with F_g; maneuvers at V_A, V_C, V_D "
                        f"(default {speeds or 'none: --mach'})")
    if maneuvers:
        p.add_argument("--no-maneuvers", dest="maneuvers", action="store_false",
                       help="gusts only, without the CS 25.337 balanced maneuvers")
    else:
        p.add_argument("--maneuvers", action="store_true",
                       help="also the CS 25.337 balanced maneuvers (n_z 2.5 and -1 at V_A and V_C, 2.5 and 0 at "
                            "V_D) and the 25.349 rolls and 25.351 yaws")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (96 panels)")
    p.add_argument("--quasi-steady", action="store_true",
                   help="quasi-steady aerodynamics (k = 0); default unsteady (DLM, nodal RFA with input states)")
    p.add_argument("--n-modes", type=int, help="elastic modes (default: the aircraft file's; 20)")
    p.add_argument("--flight-control", choices=("laws", "gla"),
                   help="fly every case through the example control laws (flexjax.control.control_laws): 'laws', "
                        "or 'gla' with load alleviation; rolls and yaws by stick and pedal (default: open loop)")
    p.add_argument("--chunk", type=int, default=16, help="cases per compiled chunk (default 16)")
    p.add_argument("--restart", action="store_true",
                   help="discard the sweep in DIR/sweep.h5 and start afresh (default: resume it if it is this "
                        "sweep, refuse if its cases differ)")
    p.set_defaults(run=_gust_sweep)


def _envelope(args) -> int:

    stations = args.stations.split(",") if args.stations else None
    write_envelope(args.file, args.out or str(pathlib.Path(args.file).parent), stations=stations,
                   correlated=args.correlated)
    return 0


def _export_loads(args) -> int:
    stations = args.stations.split(",") if args.stations else None
    export_critical_loads(args.file, args.out, stations=stations)
    return 0


def _report(args) -> int:
    stations = args.stations.split(",") if args.stations else None
    write_report(args.out, sweep=args.sweep, flutter=args.flutter, turbulence=args.turbulence, stations=stations)
    return 0


def _size_wing(args) -> int:

    gradients = _numbers(args.gradients, "--gradients", *GRADIENT_RANGE_M, "m")
    if not args.allowable_mpa > 0:
        raise InputError(f"--allowable-mpa {args.allowable_mpa:g}: must be > 0")
    _, result = run_wing_sizing(args.out, aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes,
                                gradients=gradients, allowable_Pa=args.allowable_mpa * 1e6,
                                max_iterations=args.max_iterations, quasi_steady=args.quasi_steady)
    return 0 if result.success else 1


def _flight_point(args):
    """The aircraft of a one-point job, its arguments checked before any model is built."""
    _mach(args.mach)
    low, high = ALTITUDE_RANGE_M
    if not low <= args.altitude <= high:
        raise InputError(f"--altitude {args.altitude:g} m is outside {low:g}..{high:g} m")
    aircraft = _aircraft(args)
    if args.mass_case is not None:
        _list(args.mass_case, "--mass-case", aircraft.mass_cases)
        if args.cg is not None:
            _list(args.cg, "--cg", aircraft.loadings(args.mass_case))
    return aircraft


def _flutter(args) -> int:
    aircraft = None if args.goland else _flight_point(args)
    speeds = None
    if args.speeds:
        speeds = _numbers(args.speeds, "--speeds", 1.0, 1000.0, "m/s")
        if len(speeds) < 2 or any(b <= a for a, b in zip(speeds, speeds[1:])):
            raise InputError(f"--speeds {args.speeds!r}: give at least two increasing airspeeds [m/s]")
    run_flutter(args.out, goland=args.goland, aircraft=aircraft, mass_case=args.mass_case, cg=args.cg, mach=args.mach,
                altitude_m=args.altitude, speeds=speeds)
    return 0


def _turbulence(args) -> int:
    aircraft = _flight_point(args)
    if args.speed not in ("VC", "VD"):
        raise InputError(f"--speed {args.speed!r}: choose from VC, VD")
    run_turbulence(args.out, aircraft=aircraft, mass_case=args.mass_case, cg=args.cg, mach=args.mach,
                   altitude_m=args.altitude, speed=args.speed)
    return 0


def _point_arguments(p, *, mach: float, altitude: float) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--aircraft", metavar="FILE.toml",
                   help="the aircraft file (docs/aircraft.md); default the embedded generic transport")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh of the embedded transport (96 panels)")
    p.add_argument("--n-modes", type=int, help="elastic modes (default: the aircraft file's; 20)")
    p.add_argument("--mass-case", help="mass case of the aircraft (default mtow, else its first)")
    p.add_argument("--cg", help="c.g. variant of the mass case (default mid, else its first)")
    p.add_argument("--mach", type=float, default=mach, help=f"Mach number of the aerodynamics (default {mach})")
    p.add_argument("--altitude", type=float, default=altitude, help=f"altitude [m] (default {altitude:g})")


def main(argv=None) -> int:

    with warnings.catch_warnings():  # (called from Python after JAX has started: it keeps its devices)
        warnings.simplefilter("ignore")
        use_cpu_cores()  # before any JAX computation: sweeps shard their cases over every core
        compile_with_classic_emitters()
    use_compilation_cache()

    parser = argparse.ArgumentParser(
        prog="flexjax",
        description="Flight loads of free-flying elastic aircraft with inertially coupled equations of motion.",
    )
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="summary of a model or a Nastran deck: mass, c.g., inertia, modes")
    _deck_arguments(p, required=False)
    p.add_argument("--save", metavar="PATH", help="also write the model to this HDF5 file")
    p.set_defaults(run=_info)
    p = sub.add_parser("import", help="read a Nastran deck and its matrices, write flexjax's model file",
                       description="Read a Nastran bulk-data deck (one or several files) with the KGG/MGG/GM "
                                   "matrices of a SOL 103 run and write a flexjax model file (docs/nastran.md).")
    _deck_arguments(p, required=True)
    p.add_argument("--out", required=True, metavar="MODEL.h5", help="flexjax model file to write")
    p.set_defaults(run=_import)
    p = sub.add_parser("example-deck", help="write the example Nastran loads deck (the generic transport)")
    p.add_argument("--out", required=True, metavar="DIR", help="directory for the deck and its matrices")
    p.add_argument("--coarse", action="store_true", help="124 instead of 1048 aerodynamic boxes")
    p.set_defaults(run=_example_deck)
    p = sub.add_parser(
        "demo",
        help="the paper's example: 1.67 g pull-up, CS 25.349 roll, coupled vs uncoupled loads",
        description="Trim the generic transport at 1.67 g, fly the roll maneuver with full and with no "
        "inertial coupling, recover loads (coupled and conventional force summation) and write "
        "results.h5 plus PNG figures.",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (96 panels) for a quick run")
    p.add_argument("--n-modes", type=int, default=30, help="elastic modes (default 30)")
    p.add_argument("--readme", metavar="README.md",
                   help="also write the results table (DIR/table.md) into this file between its demo-table markers")
    p.set_defaults(run=_demo)
    p = sub.add_parser(
        "gust-sweep",
        help="CS 25.341(a) 1-cos gusts over gradient x direction x altitude x mass case, with envelope",
        description="Trim each mass case at each altitude (1 g), sweep vertical and lateral, positive and "
        "negative gusts of each gradient, stream the station loads to DIR/sweep.h5 (resumable), then "
        "write the envelope and figures.",
    )
    _sweep_arguments(p, gradients="9,30,60,107", altitudes="0,6000", mass_cases="mtow,mzfw", speeds=None,
                     cgs="mid", maneuvers=False)
    p = sub.add_parser(
        "campaign",
        help="a CS-25 loads campaign: mass x c.g. x altitude x V_A/V_B/V_C/V_D x 10 gust gradients x 4 "
             "directions, plus balanced maneuvers, rolls and yaws, with envelope",
        description="The full matrix of gust-sweep with the campaign's defaults: every mass case and c.g. "
        "variant, four altitudes, V_A, V_B, V_C and V_D, ten gust gradients 9-107 m in four directions (at V_B, V_C, "
        "V_D), the CS 25.337 balanced maneuvers and the 25.349 rolls and 25.351 yaws (at V_A, V_C, V_D); resumable, with progress; envelope with critical case, time, n_z and correlated "
        "loads per station.",
    )
    _sweep_arguments(p, gradients=",".join(f"{h:g}" for h in CAMPAIGN_GRADIENTS), altitudes="0,4000,8000,12000",
                     mass_cases="mtow,mzfw,oew", speeds="VA,VB,VC,VD", cgs="forward,mid,aft", maneuvers=True)
    p = sub.add_parser("envelope", help="envelope and figures from a sweep file",
                       description="Compute the envelope of a sweep HDF5 file (written into its /envelope group) "
                       "and draw the envelope along the chosen stations and correlated-load plots.")
    p.add_argument("file", help="sweep HDF5 file")
    p.add_argument("--out", help="folder for the figures (default: the file's folder)")
    p.add_argument("--stations", help="stations to plot along, comma separated, in order (default: all)")
    p.add_argument("--correlated", help="station of the correlated-load plots (default: the first plotted)")
    p.set_defaults(run=_envelope)
    p = sub.add_parser("export-loads", help="the critical loads of a campaign's envelope as Nastran FORCE/MOMENT "
                       "load sets, with a CSV table",
                       description="Fly the critical cases of a campaign sweep again (checked against the sweep) "
                       "and write the force-summation nodal loads of each critical instant (per station and "
                       "component, max and min) as one self-equilibrated Nastran load set each, in the model's "
                       "grid ids and the basic system, plus FILE.csv: the critical cases by label with n_z and the "
                       "correlated loads.")
    p.add_argument("file", help="sweep HDF5 file of flexjax campaign or gust-sweep")
    p.add_argument("--out", required=True, metavar="FILE.bdf", help="Nastran bulk-data file to write")
    p.add_argument("--stations", help="stations whose critical loads to export, comma separated (default: all)")
    p.set_defaults(run=_export_loads)
    p = sub.add_parser("report", help="a short loads report (Markdown with figures) of a campaign, its flutter and "
                       "turbulence", description="Write DIR/report.md with the envelope along the stations, "
                       "correlated-load plots, the critical cases by label, and where given the flutter sweep's V-g "
                       "diagram and crossings and the continuous turbulence's A-bar.")
    p.add_argument("--sweep", required=True, help="sweep HDF5 file of flexjax campaign or gust-sweep")
    p.add_argument("--flutter", help="flutter.h5 of flexjax flutter")
    p.add_argument("--turbulence", help="turbulence.h5 of flexjax turbulence")
    p.add_argument("--stations", help="stations to draw along and tabulate, in order, comma separated (default: all)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=_report)
    p = sub.add_parser(
        "size-wing", help="gradient-based wing sizing against a gust envelope (load sensitivities by autodiff)",
        description="Size the generic transport's wing box (one thickness factor per spanwise segment, scaling "
        "stiffness, structural mass and section modulus) for minimum mass with the KS bending stress of every "
        "segment over vertical 1-cos gusts below the allowable; SLSQP with JAX gradients. Writes DIR/sizing.h5 "
        "and figures.",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (96 panels)")
    p.add_argument("--n-modes", type=int, default=20, help="elastic modes (default 20)")
    p.add_argument("--gradients", default="30,60,107", help="gust gradients H [m], comma separated")
    p.add_argument("--allowable-mpa", type=float, default=130.0, help="allowable bending stress [MPa]")
    p.add_argument("--max-iterations", type=int, default=80, help="SLSQP iterations (default 80)")
    p.add_argument("--quasi-steady", action="store_true",
                   help="quasi-steady aerodynamics (k = 0); default unsteady (DLM, nodal RFA with input states)")
    p.set_defaults(run=_size_wing)
    linear_jobs = {
        "flutter": (_flutter, 0.0, "flutter sweep over airspeed (V-g, V-f, flutter and divergence speeds, CS 25.629 "
                    "margin)", "Trim the generic transport at 1 g at each airspeed (fixed Mach and altitude), "
                    "linearise with unsteady aerodynamics (nodal RFA: its lag states are states), track the "
                    "aeroelastic roots mode by mode; or, with --goland, the Goland wing benchmark. Writes "
                    "DIR/flutter.h5 and DIR/flutter.png."),
        "turbulence": (_turbulence, 6000.0, "CS 25.341(b) continuous turbulence: A-bar, N0, limit loads of every "
                       "station", "Trim the generic transport at one flight point, linearise with unsteady "
                       "aerodynamics, and compute the von Karman (L = 762 m) response of every station load, "
                       "vertical and lateral: A-bar, N0, correlation coefficients and the limit loads "
                       "y_1g +- U_sigma A-bar. Writes DIR/turbulence.h5 and figures."),
    }
    for name, (run, altitude, text, description) in linear_jobs.items():
        p = sub.add_parser(name, help=text, description=description)
        _point_arguments(p, mach=0.8, altitude=altitude)
        p.set_defaults(run=run)
        if name == "flutter":
            p.add_argument("--goland", action="store_true", help="the Goland wing (Mach 0.1, 1867 m: 1.02 kg/m^3, the density of "
                           "its three-dimensional flutter point) instead")
            p.add_argument("--speeds", help="airspeeds [m/s TAS], comma separated (default 0.6-1.4 V_D; Goland "
                           "100-170)")
        else:
            p.add_argument("--speed", default="VC", help="VC (U_sigma) or VD (half of it); default VC")
    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the Python traceback of an error")
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except KeyboardInterrupt:
        print(f"flexjax {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # one line on stderr, the traceback only with --debug
        if args.debug:
            raise
        text = " ".join(str(error).split()) or type(error).__name__
        if not isinstance(error, (FlexjaxError, ValueError, KeyError, OSError)):
            text = f"internal error ({type(error).__name__}): {text}; run with --debug for the traceback"
        print(f"flexjax {args.command}: error: {text}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
