"""Load sensitivities: one differentiable function from design parameters to
the station loads of a set of load cases, and smooth envelope metrics.

The chain (all JAX, one compiled function per problem):

    Parameters -> M_gg, K_gg -> free-free modes (rigid-body modes deflated,
    custom JVP) -> coupling tensors, EOMSystem -> aerodynamic projection G
    (the AIC is fixed) and the projection of a nodal RFA -> flexible trim
    (Newton, in a compiled call of its own that the loads and their
    derivatives share; in theirs only one Newton step at the solution, which
    gives the derivative) -> every case, vmapped: Tsit5 at a fixed step
    as a `lax.scan` (`ScanSteps`, each step recomputed in reverse mode;
    diffrax's loop in forward mode), the accelerations at the outputs from
    the steps' stages -> the force summation of the coupling form -> station loads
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
- The c.g. may move with the design; the origin stays (`parametrized_model`).
- Repeated or crossing elastic frequencies. The loads do not depend on the
  sign or, for equal damping, the basis of the modes, so they stay smooth
  where two retained modes cross; the eigenvector derivative does not exist
  there (`1 / (omega_i^2 - omega_j^2)`, see `free_free_modes`) and the gradient
  becomes inf/nan close to exact degeneracy. A retained mode crossing the
  first discarded one changes the truncated basis itself, and the loads
  jump. Symmetric models have no such pairs between their symmetric and
  antisymmetric families unless the frequencies coincide; if a sizing run
  meets one, keep more modes so that the crossing lies inside the basis.
- Each condition's cases must be flown from the trim that the problem's
  case builder is given: the trim (and with it the condition's systems) is
  recomputed from the design and substituted; everything else in the cases
  (gust gradient, direction, schedules) is design-independent data.
"""

from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._batch._engine import Spec, Stacked, item, map_items, with_shared
from .._dynamics._case import lean
from .._dynamics._eom import get_coupling
from .._dynamics._inputs import check_inputs
from .._dynamics._integrator import AbstractIntegrator, AbstractPath, FixedStep
from .._dynamics._resolution import check_all
from .._dynamics._simulate import SimulationError, output_times
from .._errors import InputError
from .._model._model import Model
from .._model._stations import COMPONENTS, Stations
from ..aero._model_rfa import project_nodal_rfa
from ..cases._condition import FlightCondition
from ..cases._trim import Trim, trim, trim_solution, trim_unknowns
from ..loads._case_loads import case_loads
from ._parameters import MassItems, Parameters, parametrized_model


class _Template(eqx.Module):
    """One condition's cases, stacked (`flexjax._batch._engine`): the
    `(system, stations, case)` leaves, per case or shared; the condition
    and trim, which its cases share, are replaced per design."""

    condition: FlightCondition
    leaves: list
    spec: Spec = eqx.field(static=True)
    n_cases: int = eqx.field(static=True)
    level: bool = eqx.field(static=True, default=False)  # n_z = 1: the trim needs one solve


class LoadsProblem(eqx.Module):
    """Station loads of every case of some flight conditions, as a function
    of design `Parameters` (see module docs).

    **Arguments:**

    - `conditions`: `FlightCondition`s, all of the one model being designed
      (element stiffness needed).
    - `cases`: `fn(trim) -> [case, ...]`, e.g. a list of
      `gust_encounter(trim, gradient_m=H, ...)`, or one such function per
      condition; called once with each nominal trim, the design's trim is
      substituted later.
    - `items`: `MassItems` the design scales (e.g. wing structure), or None.
    - `stations`: defaults to the model's.
    - `coupling`: "full" (coupled EOM and FSM), "physical" or "none".
    - `integrator`: a `flexjax.FixedStep(dt)` (default 5 ms): the gradient
      is that of a fixed discretisation; `n_out`: output times per case.

    Building it trims the nominal model (raising `TrimError` if it cannot)
    and builds the nominal cases. `station_loads(parameters)` then gives
    `(C, T, S, 6)` [N, N m], cases in condition order.
    """

    model: Model
    templates: tuple[_Template, ...]
    items: MassItems | None
    stations: Stations
    coupling: str = eqx.field(static=True)
    integrator: FixedStep
    n_out: int = eqx.field(static=True)
    case_names: tuple[str, ...] = eqx.field(static=True)
    paths: dict[str, AbstractPath]  # "reverse" and "forward", chosen once for every case

    def __init__(self, conditions: Sequence[FlightCondition], cases: Callable | Sequence[Callable], *,
                 items: MassItems | None = None, stations: Stations | None = None, coupling: str = "full",
                 integrator: AbstractIntegrator = FixedStep(5e-3), n_out: int = 101):
        if not isinstance(integrator, FixedStep):
            raise InputError(f"LoadsProblem: integrator = {integrator!r}: the loads are differentiated at a fixed "
                             "step (an adaptive one's steps jump with the design); give flexjax.FixedStep(dt)")
        conditions = list(conditions)
        if not conditions:
            raise ValueError("LoadsProblem: no flight conditions")
        model = conditions[0].model
        if any(c.model is not model for c in conditions):
            raise ValueError("LoadsProblem: every FlightCondition must hold the same Model (the one being "
                             "designed); sweep other mass cases as separate problems")
        builders = list(cases) if isinstance(cases, (list, tuple)) else [cases] * len(conditions)
        if len(builders) != len(conditions):
            raise ValueError(f"LoadsProblem: {len(builders)} case builders for {len(conditions)} conditions")
        stations = model.stations if stations is None else stations
        if stations is None:
            raise ValueError(f"model {model.name!r} has no monitoring stations; pass stations=")
        Parameters.nominal(model, items)  # checks the stiffness kind
        templates, names, durations, outputs, seen = [], [], [], [], set()
        for k, (cond, build) in enumerate(zip(conditions, builders)):
            tr = trim(cond, coupling=coupling)
            flown = list(build(tr))
            if not flown:
                raise ValueError(f"FlightCondition {k}: the case builder returned no cases")
            for i, c in enumerate(flown):
                check_inputs(cond.eom, c, integrator=integrator, seen=seen)
                if getattr(c, "trim", None) is not tr:
                    raise ValueError(f"FlightCondition {k}, case {i}: build every case from the trim the builder "
                                     "is given (it is recomputed per design)")
                if c.rfa is not None and c.rfa.projection is None:
                    raise ValueError(f"FlightCondition {k}, case {i}: this RFA has generalised rows, which hold "
                                     "the mode shapes; fit it with fit_model_rfa(..., nodal=True) (grid rows, "
                                     "the same for every design) or use quasi-steady cases")
                if c.rfa is not flown[0].rfa:
                    raise ValueError(f"FlightCondition {k}, case {i}: all cases of a condition must share one RFA")
            trims: dict = {}
            stacked = Stacked.of([(cond.eom, stations, lean(c, trims)) for c in flown], "case")
            templates.append(_Template(cond, stacked.gather(np.arange(len(flown))), stacked.spec, len(flown),
                                       float(cond.load_factor) == 1.0))
            names += [f"{k}/{c.name}" for c in flown]
            durations += [float(c.t_end) for c in flown]
            outputs += [np.asarray(output_times(c, None, n_out)) for c in flown]
            check_all(flown, n_out, f"LoadsProblem, FlightCondition {k}")
        self.model, self.templates = model, tuple(templates)
        self.items, self.stations, self.coupling = items, stations, coupling
        self.integrator, self.n_out = integrator, int(n_out)
        self.case_names = tuple(names)
        # Reverse mode: the fixed steps as a scan, which JAX differentiates natively, without diffrax's
        # checkpointed loop; output times on the step grid take the accelerations from the steps' own stage
        # rates, not one more evaluation of the vector field per output.
        self.paths = {job: integrator.path(durations, outputs, job) for job in ("reverse", "forward")}

    @property
    def n_cases(self) -> int:
        return len(self.case_names)

    def nominal_parameters(self) -> Parameters:
        return Parameters.nominal(self.model, self.items)

    def station_loads(self, parameters: Parameters, *, forward_mode: bool = False):
        """`(time (C, T) [s], station_loads (C, T, S, 6), ok (C,))` for the
        design `parameters`. Traceable; `forward_mode=True` for `jax.jvp`."""
        return _station_loads(self, parameters, forward_mode, _trims(self, parameters))

    def trims(self, parameters: Parameters) -> tuple:
        """The design's trim solutions (`trim_unknowns`, one entry per
        condition), compiled apart: the station loads and their derivatives
        then take only the differentiable Newton step, and the Newton
        iterations compile once for both."""
        return _trims(self, parameters)


def _design_case(template: _Template, trim: Trim):
    """The template's first case flown from the design's trim."""
    first = item(template.spec, template.leaves, 0)
    case = lean(eqx.tree_at(lambda c: c.trim, first[2], trim))
    if case.rfa is not None:  # a nodal RFA: only its projection on the modes changes
        condition = trim.condition
        case = eqx.tree_at(lambda c: c.rfa, case, project_nodal_rfa(case.rfa, condition.model, condition.aero))
    return case


@eqx.filter_jit
def _trims(problem: LoadsProblem, parameters: Parameters) -> tuple:
    model = parametrized_model(problem.model, parameters, problem.items)
    return tuple(trim_unknowns(tpl.condition.with_model(model), coupling=problem.coupling, level=tpl.level)
                 for tpl in problem.templates)


@eqx.filter_jit
def _station_loads(problem: LoadsProblem, parameters: Parameters, forward_mode: bool, trims: tuple):
    model = parametrized_model(problem.model, parameters, problem.items)
    coupling = get_coupling(problem.coupling)
    path = problem.paths["forward" if forward_mode else "reverse"]
    out = []
    for tpl, known in zip(problem.templates, trims):
        condition = tpl.condition.with_model(model)
        tr, _ = trim_solution(condition, coupling=problem.coupling, level=tpl.level, known=known)
        case = _design_case(tpl, tr)
        # The leaves the cases share (the system, the trim) are the design's; the cases' own stay.
        leaves = with_shared(tpl.spec, tpl.leaves, (condition.eom, problem.stations, case))

        def one(flown):
            system, stations, c = flown
            loads = case_loads(system, c, coupling, output_times(c, None, problem.n_out), stations=stations,
                               path=path, keep_nodal=False)
            return loads.solution.ts, loads.stations, loads.ok

        out.append(map_items(one, tpl.spec, leaves, tpl.n_cases))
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
    value, jac, ok = _derivatives(problem, response, design, to_parameters, mode,
                                  _design_trims(problem, design, to_parameters))
    _check(ok, problem)
    return value, jac


def _design_trims(problem, design, to_parameters):
    if to_parameters is None:  # the program `station_loads` compiles
        return _trims(problem, design)
    return _mapped_trims(problem, design, to_parameters)


@eqx.filter_jit
def _mapped_trims(problem, design, to_parameters):
    return _trims(problem, to_parameters(design))


@eqx.filter_jit
def _derivatives(problem, response, design, to_parameters, mode, trims):
    # The trims come solved (`_design_trims`, compiled apart; the forward run compiles the same program):
    # only their Newton step is differentiated here.
    def f(d):
        p = d if to_parameters is None else to_parameters(d)
        _, S, ok = _station_loads(problem, p, mode == "forward", trims)
        r = response(S)
        return r, (r, ok)

    jac, (value, ok) = (jax.jacrev if mode == "reverse" else jax.jacfwd)(f, has_aux=True)(design)
    return value, jac, ok
