"""`flexjax size-wing`: the wing sizing example on the embedded transport."""

import pathlib

from flexjax import size_wing
from flexjax.models import transport_wing_sizing_problem

from ._plots import sizing_distribution, sizing_history


def run_wing_sizing(out, *, max_iterations: int = 80, sizing=None, **kwargs):
    """Size the wing, write `out/sizing.h5` and two figures, print a table.
    `sizing`: a `WingSizing` (default: `transport_wing_sizing_problem(**kwargs)`).
    **Returns:** `(sizing, result)`."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sizing = transport_wing_sizing_problem(**kwargs) if sizing is None else sizing
    print(f"{sizing.problem.n_cases} gust cases, {sizing.n_segments} wing segments, "
          f"allowable {sizing.allowable_Pa / 1e6:.0f} MPa")
    result = size_wing(sizing, max_iterations=max_iterations)
    result.save(out / "sizing.h5")
    edges = sizing.edges_y_m
    sizing_history(result, out / "sizing_history.png")
    sizing_distribution(result, edges, sizing.EI_Nm2, out / "sizing_distribution.png")
    print(f"{'segment':>7} {'y [m]':>7} {'x start':>8} {'x sized':>8} {'ratio start':>12} {'ratio sized':>12}")
    for k in range(sizing.n_segments):
        print(f"{k:7d} {float(edges[k]):7.2f} {result.x0[k]:8.3f} {result.x[k]:8.3f} {result.ratio0[k]:12.4f} "
              f"{result.ratio_max[k]:12.4f}")
    print(f"wing structural mass {result.wing_mass0_kg:.0f} kg -> {result.wing_mass_kg:.0f} kg "
          f"({result.iterations} iterations, {result.evaluations} load evaluations ({result.jacobians} with the Jacobian), {result.seconds:.0f} s; "
          f"{result.message})")
    print(f"written {out / 'sizing.h5'}, {out / 'sizing_history.png'}, {out / 'sizing_distribution.png'}")
    return sizing, result
