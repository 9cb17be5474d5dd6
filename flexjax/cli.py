"""The `flexjax` command line."""

import argparse
import sys

import numpy as np


def _info(args) -> int:
    import flexjax

    model = flexjax.load_model(args.model) if args.model else flexjax.models.generic_transport()
    print(model.summary())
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


def _demo(args) -> int:
    from ._demo import run_demo

    run_demo(args.out, aero_mesh="coarse" if args.coarse else "default", n_modes=args.n_modes)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="flexjax",
        description="Flight loads of free-flying elastic aircraft with inertially coupled equations of motion.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="summary of a model: mass, c.g., inertia, modes")
    p.add_argument("model", nargs="?", help="model HDF5 file (default: the embedded generic transport)")
    p.add_argument("--save", metavar="PATH", help="also write the model to this HDF5 file")
    p.set_defaults(run=_info)
    p = sub.add_parser(
        "demo",
        help="the seed's example: 1.67 g pull-up, CS 25.349 roll, coupled vs uncoupled loads",
        description="Trim the generic transport at 1.67 g, fly the roll maneuver with full and with no "
        "inertial coupling, recover loads (coupled and conventional force summation) and write "
        "results.h5 plus PNG figures.",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--coarse", action="store_true", help="coarse panel mesh (100 panels) for a quick run")
    p.add_argument("--n-modes", type=int, default=30, help="elastic modes (default 30)")
    p.set_defaults(run=_demo)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
