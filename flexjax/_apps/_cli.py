"""The `flexjax` command line."""

import argparse
import sys

import numpy as np


def _setup(args):
    """A ControlSetup from `--pitch A,B --roll A:-1,B:1 --yaw C --engines 1,2`, or None."""
    import flexjax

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
    import flexjax

    if not args.model:
        return flexjax.models.generic_transport()
    if args.matrices or len(args.model) > 1 or not args.model[0].endswith((".h5", ".hdf5")):
        if not args.matrices:
            raise SystemExit("flexjax: a Nastran deck needs --matrices (KGG, MGG, GM of the Nastran run)")
        return flexjax.read_nastran(args.model, matrices=args.matrices, n_modes=args.n_modes,
                                    control_setup=_setup(args))
    return flexjax.load_model(args.model[0])


def _info(args) -> int:
    import flexjax

    model = _load(args)
    print(model.summary())
    if model.aero is not None:
        st = flexjax.aero.longitudinal_stability(model, 0.0)
        print(f"  wing MAC {st['mac_m']:.3f} m, leading edge at x = {st['x_le_mac_m']:.3f} m; c.g. at "
              f"{st['cg_percent_mac']:.1f} % MAC, neutral point at {st['neutral_point_percent_mac']:.1f} % MAC, "
              f"static margin {st['static_margin_percent_mac']:.1f} % MAC (VLM, Mach 0, rigid, controls fixed)")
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


def _import(args) -> int:
    import flexjax

    model = _load(args)
    print(model.summary())
    flexjax.save_model(model, args.out)
    print(f"  written to {args.out}")
    return 0


def _example_deck(args) -> int:
    import flexjax

    deck = flexjax.models.write_example_deck(args.out, boxes="coarse" if args.coarse else "fine")
    print("bulk data: " + " ".join(str(p) for p in deck.bulk))
    print(f"matrices:  {deck.matrices}")
    print(f"controls:  {deck.control_setup!r}")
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


def _demo(args) -> int:
    from ._demo import run_demo

    run_demo(args.out, aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes)
    return 0


def _floats(text):
    return tuple(float(x) for x in text.split(","))


def _gust_sweep(args) -> int:
    from ._gust_sweep import run_gust_sweep

    speeds = tuple(args.speeds.split(",")) if args.speeds else None
    run_gust_sweep(args.out, gradients=_floats(args.gradients), altitudes=_floats(args.altitudes),
                   mass_cases=tuple(args.mass_cases.split(",")), mach=args.mach, speeds=speeds,
                   aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes,
                   chunk_size=args.chunk)
    return 0


def _envelope(args) -> int:
    import pathlib

    from ._gust_sweep import write_envelope

    stations = args.stations.split(",") if args.stations else None
    write_envelope(args.file, args.out or str(pathlib.Path(args.file).parent), stations=stations,
                   correlated=args.correlated)
    return 0


def _size_wing(args) -> int:
    from ._size_wing import run_wing_sizing

    _, result = run_wing_sizing(args.out, aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes,
                                gradients=_floats(args.gradients), allowable_Pa=args.allowable_mpa * 1e6,
                                max_iterations=args.max_iterations)
    return 0 if result.success else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="flexjax",
        description="Flight loads of free-flying elastic aircraft with inertially coupled equations of motion.",
    )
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
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (100 panels) for a quick run")
    p.add_argument("--n-modes", type=int, default=30, help="elastic modes (default 30)")
    p.set_defaults(run=_demo)
    p = sub.add_parser(
        "gust-sweep",
        help="CS 25.341(a) 1-cos gusts over gradient x direction x altitude x mass case, with envelope",
        description="Trim each mass case at each altitude (1 g), sweep vertical and lateral, positive and "
        "negative gusts of each gradient, stream the station loads to DIR/sweep.h5 (resumable), then "
        "write the envelope and figures.",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--gradients", default="9,30,60,107", help="gust gradients H [m], comma separated")
    p.add_argument("--altitudes", default="0,6000", help="altitudes [m], comma separated")
    p.add_argument("--mass-cases", default="mtow,mzfw", help="mass cases: mtow, mzfw, oew")
    p.add_argument("--mach", type=float, default=0.6, help="Mach number (default 0.6; unless --speeds)")
    p.add_argument("--speeds", help="design speeds VC,VD: fly each altitude at V_C/M_C and V_D/M_D of the "
                                    "transport, gusts U_ref at V_C and half at V_D, with F_g")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (100 panels)")
    p.add_argument("--n-modes", type=int, default=20, help="elastic modes (default 20)")
    p.add_argument("--chunk", type=int, default=16, help="cases per compiled chunk (default 16)")
    p.set_defaults(run=_gust_sweep)
    p = sub.add_parser("envelope", help="envelope and figures from a sweep file",
                       description="Compute the envelope of a sweep HDF5 file (written into its /envelope group) "
                       "and draw the envelope along the chosen stations and correlated-load plots.")
    p.add_argument("file", help="sweep HDF5 file")
    p.add_argument("--out", help="folder for the figures (default: the file's folder)")
    p.add_argument("--stations", help="stations to plot along, comma separated, in order (default: all)")
    p.add_argument("--correlated", help="station of the correlated-load plots (default: the first plotted)")
    p.set_defaults(run=_envelope)
    p = sub.add_parser(
        "size-wing", help="gradient-based wing sizing against a gust envelope (load sensitivities by autodiff)",
        description="Size the generic transport's wing box (one thickness factor per spanwise segment, scaling "
        "stiffness, structural mass and section modulus) for minimum mass with the KS bending stress of every "
        "segment over vertical 1-cos gusts below the allowable; SLSQP with JAX gradients. Writes DIR/sizing.h5 "
        "and figures.",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (100 panels)")
    p.add_argument("--n-modes", type=int, default=20, help="elastic modes (default 20)")
    p.add_argument("--gradients", default="30,60,107", help="gust gradients H [m], comma separated")
    p.add_argument("--allowable-mpa", type=float, default=150.0, help="allowable bending stress [MPa]")
    p.add_argument("--max-iterations", type=int, default=40, help="SLSQP iterations (default 40)")
    p.set_defaults(run=_size_wing)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
