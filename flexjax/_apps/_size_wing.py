"""`flexjax size-wing`: the wing sizing example on the embedded transport."""

import pathlib

import numpy as np

from .._design._sensitivity import FlightCondition, LoadsProblem
from .._design._sizing import size, transport_wing_sizing, wing_elements


def wing_sizing_problem(*, aero_mesh: str = "default", n_modes: int = 20, mach: float = 0.6,
                        altitude_m: float = 0.0, gradients=(30.0, 60.0, 107.0), duration: float = 1.5,
                        allowable_Pa: float = 150e6, dt: float = 5e-3, n_out: int = 76):
    """The example's `WingSizing`: the generic transport at MTOW, 1 g flexible
    trim at `mach` and `altitude_m`, vertical 1-cos gusts up and down of each
    gradient [m] (CS 25.341(a) design velocity), the drag correction, loads
    by the coupled force summation; the allowable bending stress
    `allowable_Pa` (150 MPa: about the nominal root stress of this model's
    box under these gusts, so that the inboard wing is critical and the
    outboard wing has margin to give)."""
    from .. import cases, models

    kw = dict(aero_mesh=aero_mesh, n_modes=n_modes)
    model = models.generic_transport(**kw)
    names = model.aero.panels.control_names
    drag = models.transport_aero_correction(model, mach, altitude_m)

    def gusts(tr, aero):
        return [cases.gust_encounter(tr, aero, names, gradient_m=float(H), negative=negative, extra=drag,
                                     duration=duration, label="gust")
                for H in gradients for negative in (False, True)]

    condition = FlightCondition(mach, altitude_m, gusts, extra_loads=drag)
    problem = LoadsProblem(model, [condition], items=models.transport_structural_masses(**kw), dt=dt, n_out=n_out)
    return transport_wing_sizing(problem, models.transport_sections(**kw), allowable_Pa=allowable_Pa)


def segment_geometry(sizing) -> tuple[np.ndarray, np.ndarray]:
    """Spanwise ends `y (K+1,)` [m] of the sized segments (right wing, root to
    tip) and their nominal out-of-plane `EI (K,)` [N m^2]."""
    model = sizing.problem.model
    right = wing_elements(model, "right")
    conn, pos = np.asarray(model.stiffness.connectivity), np.asarray(model.structure.position)
    edges = np.append(pos[conn[right, 0], 1], pos[conn[right[-1], 1], 1])
    return edges, np.asarray(sizing.EI_Nm2)


def run_wing_sizing(out, *, max_iterations: int = 40, **kwargs):
    """Size the wing, write `out/sizing.h5` and two figures, print a table.
    **Returns:** `(sizing, result)`."""
    from . import _plots as plots

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sizing = wing_sizing_problem(**kwargs)
    print(f"{sizing.problem.n_cases} gust cases, {sizing.n_segments} wing segments, "
          f"allowable {sizing.allowable_Pa / 1e6:.0f} MPa")
    result = size(sizing, max_iterations=max_iterations)
    result.save(out / "sizing.h5")
    edges, EI = segment_geometry(sizing)
    plots.sizing_history(result, out / "sizing_history.png")
    plots.sizing_distribution(result, edges, EI, out / "sizing_distribution.png")
    y = edges[:-1]
    print(f"{'segment':>7} {'y [m]':>7} {'x start':>8} {'x sized':>8} {'ratio start':>12} {'ratio sized':>12}")
    for k in range(sizing.n_segments):
        print(f"{k:7d} {y[k]:7.2f} {result.x0[k]:8.3f} {result.x[k]:8.3f} {result.ratio0[k]:12.4f} "
              f"{result.ratio_max[k]:12.4f}")
    print(f"wing structural mass {result.wing_mass0_kg:.0f} kg -> {result.wing_mass_kg:.0f} kg "
          f"({result.iterations} iterations, {result.evaluations} load evaluations, {result.seconds:.0f} s; "
          f"{result.message})")
    print(f"written {out / 'sizing.h5'}, {out / 'sizing_history.png'}, {out / 'sizing_distribution.png'}")
    return sizing, result
