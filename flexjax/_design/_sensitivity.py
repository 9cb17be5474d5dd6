"""Load sensitivities: one differentiable function from design parameters to
the station loads of a set of load cases, and smooth envelope metrics.

The chain (all JAX, one compiled function per problem):

    Parameters -> M_gg, K_gg -> free-free modes (rigid-body modes deflated,
    custom JVP) -> coupling tensors, EOMSystem -> aerodynamic projection G
    (the AIC is fixed) -> flexible trim (Newton, differentiated implicitly)
    (and the projection of a nodal RFA) -> every case, vmapped: diffrax with a fixed step and a checkpointed
    reverse-mode adjoint (a checkpoint per step) -> coupled force summation -> station loads
    (C, T, S, 6) -> metric (KS over cases and times).

Decisions, written down:

- Fixed time step. With an adaptive controller the accepted steps depend
  on the parameters discontinuously, and the gradient is that of a
  different discretisation each time; with a fixed step the gradient is the
  exact derivative of the computed loads, which finite differences confirm.
- Aerodynamics: quasi-steady, or unsteady with a *nodal* RFA
  (`fit_model_rfa(..., nodal=True)`): its rows are grid loads, independent
  of the design, and only its projection on the modes is recomputed. A
  generalised-row RFA (`G Q(k)`, the mode shapes inside) would need a refit
  per design and is refused. Extra load models (e.g. a drag correction)
  must not capture the modes: they receive the current `EOMSystem` at each
  call.
- The c.g. may move with the design; the origin stays (see `flexjax._design`).
- Repeated or crossing elastic frequencies. The loads do not depend on the
  sign or, for equal damping, the basis of the modes, so they stay smooth
  where two retained modes cross; the eigenvector derivative does not exist
  there (`1 / (omega_i^2 - omega_j^2)`, `flexjax._modes`) and the gradient
  becomes inf/nan close to exact degeneracy. A retained mode crossing the
  first discarded one changes the truncated basis itself, and the loads
  jump. Symmetric models have no such pairs between their symmetric and
  antisymmetric families unless the frequencies coincide; if a sizing run
  meets one, keep more modes so that the crossing lies inside the basis.
- Each condition's cases must be flown from the same trim and aerodynamics
  (built by `FlightCondition.cases` from the objects it is given): those are
  recomputed from the design and substituted; everything else in the cases
  (gust gradient, direction, schedules) is design-independent data.
"""

import math
from collections.abc import Callable, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._parameters import MassItems, Parameters, parametrized_model
from .._dynamics._eom import EOMSystem, get_coupling
from .._model._model import Model
from .._dynamics._simulate import SimulationError, stepping
from .._batch._sweep import case_station_loads, stack_cases
from ..cases._trim import _elevator_map, trim, trim_solution
from ..aero._atmosphere import isa
from ..aero._forces import AeroSystem
from .._model._stations import COMPONENTS, Stations


class FlightCondition(eqx.Module):
    """A flight condition and the cases flown from its 1 g (or `load_factor`)
    flexible trim.

    **Arguments:**

    - `mach`, `altitude_m` [m]: the airspeed is `mach` times the ISA speed of
      sound at `altitude_m`.
    - `cases`: `fn(trim, aero_system) -> [case, ...]`, e.g. a list of
      `gust_encounter(trim, aero_system, names, gradient_m=H, ...)`; called
      once with the nominal trim, the design's trim is substituted later.
    - `load_factor`, `elevators`, `engines`: as for `flexjax.trim`.
    - `extra_loads`: further steady loads in trim and cases (the same object
      the cases carry as `extra`), e.g. `transport_aero_correction`.
    """

    mach: float = eqx.field(static=True)
    altitude_m: float = eqx.field(static=True)
    cases: Callable = eqx.field(static=True)
    load_factor: float = eqx.field(static=True)
    elevators: tuple[str, ...] = eqx.field(static=True)
    engines: tuple[int, ...] = eqx.field(static=True)
    extra_loads: object
    airspeed: float = eqx.field(static=True)  # [m/s], from mach and ISA

    def __init__(self, mach: float, altitude_m: float, cases: Callable, *, load_factor: float = 1.0,
                 elevators=("elevator_right", "elevator_left"), engines=(4001, 4002, 4003, 4004),
                 extra_loads=None):
        self.mach, self.altitude_m, self.cases = float(mach), float(altitude_m), cases
        self.load_factor, self.elevators, self.engines = float(load_factor), tuple(elevators), tuple(engines)
        self.extra_loads = extra_loads
        # Outside any trace: the speed of sound as a Python number.
        self.airspeed = self.mach * float(isa(self.altitude_m).speed_of_sound)


class _Template(eqx.Module):
    """One condition's cases, stacked: `(system, stations, case)` leaves with
    their vmap axes; the trim, aerodynamics and system are replaced per design."""

    leaves: list
    treedef: object = eqx.field(static=True)
    axes: tuple = eqx.field(static=True)
    Q: Float[Array, "P P"]
    elevator: Float[Array, " C"]
    engine_rows: Array
    n_cases: int = eqx.field(static=True)


class LoadsProblem(eqx.Module):
    """Station loads of every case of some flight conditions, as a function
    of design `Parameters` (see module docs).

    **Arguments:**

    - `model`: the nominal model (element stiffness needed).
    - `conditions`: `FlightCondition`s.
    - `items`: `MassItems` the design scales (e.g. wing structure), or None.
    - `stations`: defaults to `model.stations`.
    - `coupling`: "full" (coupled EOM and FSM) or "none".
    - `dt`: fixed step [s]; `n_out`: output times per case.

    Building it trims the nominal model (raising `TrimError` if it cannot)
    and builds the nominal cases. `station_loads(parameters)` then gives
    `(C, T, S, 6)` [N, N m], cases in condition order.
    """

    model: Model
    conditions: tuple[FlightCondition, ...]
    templates: tuple[_Template, ...]
    items: MassItems | None
    stations: Stations
    coupling: str = eqx.field(static=True)
    dt: float = eqx.field(static=True)
    n_out: int = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    case_names: tuple[str, ...] = eqx.field(static=True)

    def __init__(self, model: Model, conditions: Sequence[FlightCondition], *, items: MassItems | None = None,
                 stations: Stations | None = None, coupling: str = "full", dt: float = 5e-3, n_out: int = 101):
        stations = model.stations if stations is None else stations
        if stations is None:
            raise ValueError(f"model {model.name!r} has no monitoring stations; pass stations=")
        Parameters.nominal(model, items)  # checks the stiffness kind
        eom = EOMSystem.from_model(model)
        templates, names, durations = [], [], []
        for k, cond in enumerate(conditions):
            aero = AeroSystem.from_model(model, cond.mach)
            tr = trim(model, aero, airspeed=cond.airspeed, altitude_m=cond.altitude_m,
                      load_factor=cond.load_factor, coupling=coupling, elevators=cond.elevators,
                      engines=cond.engines, extra_loads=cond.extra_loads, eom_system=eom)
            cases = list(cond.cases(tr, aero))
            if not cases:
                raise ValueError(f"FlightCondition {k}: `cases` returned no cases")
            for i, c in enumerate(cases):
                if getattr(c, "trim", None) is not tr or getattr(c, "aero_system", None) is not aero:
                    raise ValueError(f"FlightCondition {k}, case {i}: build every case from the trim and "
                                     "aero_system that `cases` is given (they are recomputed per design)")
                if getattr(c, "extra", None) is not cond.extra_loads:
                    raise ValueError(f"FlightCondition {k}, case {i}: the case's extra loads are not the "
                                     "condition's extra_loads, so the trim would not balance them; pass the "
                                     "same object to both")
                if c.rfa is not None and c.rfa.projection is None:
                    raise ValueError(f"FlightCondition {k}, case {i}: this RFA has generalised rows, which hold "
                                     "the mode shapes; fit it with fit_model_rfa(..., nodal=True) (grid rows, "
                                     "the same for every design) or use quasi-steady cases")
                if c.rfa is not cases[0].rfa:
                    raise ValueError(f"FlightCondition {k}, case {i}: all cases of a condition must share one RFA")
            leaves, treedef, axes = stack_cases([(eom, stations, c) for c in cases])
            elevator = _elevator_map(aero, model.aero.panels.control_names, cond.elevators)
            rows = jnp.asarray(model.structure.index_of(list(cond.engines)))
            templates.append(_Template(leaves, treedef, axes, aero.Q, jnp.asarray(elevator), rows, len(cases)))
            names += [f"{k}/{c.name}" for c in cases]
            durations += [float(c.t_end) for c in cases]
        # The `cases` builders are not needed any more; without them, equal
        # problems share their compiled functions.
        self.conditions = tuple(FlightCondition(c.mach, c.altitude_m, None, load_factor=c.load_factor,
                                                elevators=c.elevators, engines=c.engines, extra_loads=c.extra_loads)
                                for c in conditions)
        self.model, self.templates = model, tuple(templates)
        self.items, self.stations, self.coupling = items, stations, coupling
        self.dt, self.n_out = float(dt), int(n_out)
        self.max_steps = math.ceil(max(durations) / dt) + 2
        self.case_names = tuple(names)

    @property
    def n_cases(self) -> int:
        return len(self.case_names)

    def nominal_parameters(self) -> Parameters:
        return Parameters.nominal(self.model, self.items)

    def station_loads(self, parameters: Parameters, *, forward_mode: bool = False):
        """`(time (C, T) [s], station_loads (C, T, S, 6), ok (C,))` for the
        design `parameters`. Traceable; `forward_mode=True` for `jax.jvp`."""
        return _station_loads(self, parameters, forward_mode)


@eqx.filter_jit
def _station_loads(problem: LoadsProblem, parameters: Parameters, forward_mode: bool):
    model = parametrized_model(problem.model, parameters, problem.items)
    eom = EOMSystem.from_model(model)
    coupling = get_coupling(problem.coupling)
    controller, dt0 = stepping(problem.dt, 1e-6, 1e-8)
    # A checkpoint at every step: the state is a few hundred numbers, and
    # with log(n) checkpoints (diffrax's default) the reverse pass would
    # recompute the forward solve several times.
    adjoint = diffrax.ForwardMode() if forward_mode else diffrax.RecursiveCheckpointAdjoint(problem.max_steps)
    method = "fsm" if problem.coupling == "full" else "conventional"
    out = []
    for cond, tpl in zip(problem.conditions, problem.templates):
        aero = AeroSystem.from_model(model, cond.mach, Q=tpl.Q)
        tr, _ = trim_solution(eom, aero, elevator=tpl.elevator, engine_rows=tpl.engine_rows,
                              airspeed=cond.airspeed, altitude_m=cond.altitude_m, load_factor=cond.load_factor,
                              coupling=problem.coupling, extra_loads=cond.extra_loads)
        first = jax.tree_util.tree_unflatten(tpl.treedef, [x if a is None else x[0] for x, a in zip(tpl.leaves, tpl.axes)])
        case = eqx.tree_at(lambda c: (c.trim, c.aero_system), first[2], (tr, aero))
        if case.rfa is not None:  # a nodal RFA: only its projection on the modes changes
            phi = jnp.concatenate([eom.rigid_modes, eom.shapes], axis=2)
            case = eqx.tree_at(lambda c: c.rfa.projection, case, phi.reshape(-1, phi.shape[2]).T)
        new, treedef = jax.tree_util.tree_flatten((eom, problem.stations, case))
        if treedef != tpl.treedef:
            raise ValueError("LoadsProblem: the design's trim or system has a different structure from the nominal")
        leaves = [n if a is None else x for n, x, a in zip(new, tpl.leaves, tpl.axes)]

        def one(*case_leaves):
            system, stations, c = jax.tree_util.tree_unflatten(tpl.treedef, case_leaves)
            return case_station_loads(system, stations, c, coupling, n_out=problem.n_out, solver=diffrax.Tsit5(),
                                      controller=controller, dt0=dt0, max_steps=problem.max_steps,
                                      method=method, adjoint=adjoint)

        out.append(jax.vmap(one, in_axes=tpl.axes, axis_size=tpl.n_cases)(*leaves))
    return tuple(jnp.concatenate(x) for x in zip(*out))


def ks_max(x, rho: float = 100.0, *, axis=None, scale=1.0):
    """Kreisselmeier-Steinhauser aggregate, a smooth upper bound of `max(x)`:

        KS = scale / rho * log(sum exp(rho x / scale)),
        max(x) <= KS <= max(x) + scale * ln(n) / rho,

    `n` the number of values aggregated. `scale` (same units as `x`) makes
    `rho` dimensionless: with `scale` the size of the peak, `rho = 100` puts
    KS within `ln(n)` % of it.
    """
    return scale * jax.nn.logsumexp(rho * jnp.asarray(x) / scale, axis=axis) / rho


class PeakLoad(eqx.Module):
    """Smooth peak of one station load component over all cases and times:
    KS of `+-L` (`absolute`) or of `L`, with `rho` and `scale` [N or N m]
    as in `ks_max`; `hard=True` gives the true max instead (its gradient is
    that of the critical case and time)."""

    station: int = eqx.field(static=True)
    component: int = eqx.field(static=True)
    scale: float = eqx.field(static=True)
    rho: float = eqx.field(static=True, default=100.0)
    absolute: bool = eqx.field(static=True, default=True)
    hard: bool = eqx.field(static=True, default=False)

    def __call__(self, station_loads: Float[Array, "C T S 6"]) -> Float[Array, ""]:
        x = station_loads[:, :, self.station, self.component].ravel()
        x = jnp.concatenate([x, -x]) if self.absolute else x
        return jnp.max(x) if self.hard else ks_max(x, self.rho, scale=self.scale)


def peak_load(problem: LoadsProblem, station: str, component: str, *, rho: float = 100.0,
              absolute: bool = True, hard: bool = False, scale: float | None = None) -> PeakLoad:
    """`PeakLoad` of `station` (name) and `component` ("Fx".."Mz"), its
    `scale` by default the nominal peak (one nominal run)."""
    if component not in COMPONENTS:
        raise ValueError(f"component {component!r}: one of {COMPONENTS}")
    s, c = problem.stations.index(station), COMPONENTS.index(component)
    if scale is None:
        _, S, ok = problem.station_loads(problem.nominal_parameters())
        _check(ok, problem)
        x = np.asarray(S)[:, :, s, c]
        scale = float(np.max(np.abs(x) if absolute else x))
    return PeakLoad(s, c, float(scale), float(rho), bool(absolute), bool(hard))


def _check(ok, problem: LoadsProblem):
    bad = np.flatnonzero(~np.asarray(ok))
    if bad.size:
        raise SimulationError(f"LoadsProblem: cases {[problem.case_names[i] for i in bad]} failed (step limit or "
                              "non-finite loads) for this design; reduce dt or check the design's bounds")


def sensitivities(problem: LoadsProblem, response: Callable, design=None, *,
                  to_parameters: Callable | None = None, mode: str = "reverse"):
    """Value and derivatives of `response(station_loads)` with respect to the design.

    **Arguments:**

    - `problem`: a `LoadsProblem`; `response`: `fn((C, T, S, 6)) -> scalar or
      (K,)` (e.g. `peak_load(...)`, or any JAX function of the loads).
    - `design`: a pytree of design variables (default: the nominal
      `Parameters`); `to_parameters(design) -> Parameters` maps it (default:
      the design is the `Parameters`).
    - `mode`: "reverse" (one backward pass per response component: many
      parameters) or "forward" (one tangent per design variable: few).

    **Returns:** `(value, derivative)`, the derivative shaped like `design`
    (with a leading `(K,)` axis for a vector response).

    **Raises:** `SimulationError` if a case fails for this design.
    """
    if mode not in ("reverse", "forward"):
        raise ValueError(f"mode = {mode!r}: 'reverse' or 'forward'")
    design = problem.nominal_parameters() if design is None else design
    value, jac, ok = _derivatives(problem, response, design, to_parameters, mode)
    _check(ok, problem)
    return value, jac


@eqx.filter_jit
def _derivatives(problem, response, design, to_parameters, mode):
    def f(d):
        p = d if to_parameters is None else to_parameters(d)
        _, S, ok = problem.station_loads(p, forward_mode=mode == "forward")
        r = response(S)
        return r, (r, ok)

    jac, (value, ok) = (jax.jacrev if mode == "reverse" else jax.jacfwd)(f, has_aux=True)(design)
    return value, jac, ok
