"""Time integration with diffrax, and the simulation result.

`solve_case` is the one traceable solve (integration along the path an
integrator chose, and the accelerations at the output times) that
`simulate`, `flexjax.run_case`, `flexjax.sweep` and `flexjax.LoadsProblem`
share.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import FlexjaxError, InputError
from .._forcing import AbstractLoads, SumOfLoads
from .._kinematics import euler_from_quaternion
from .._model._model import Model
from .._state import State
from ._case import AbstractCase, case_system, unlabelled
from ._eom import AbstractCoupling, CouplingName, EOMSystem, VectorFieldArgs, get_coupling, vector_field
from ._guard import MAX_RATE, deflection_bound, diverged
from ._inputs import check_inputs
from ._integrator import AbstractIntegrator, AbstractPath, Adaptive
from ._resolution import check_resolution


class SimulationError(FlexjaxError, RuntimeError):
    """The time integration failed; the message says when and why."""


class Result(eqx.Module):
    """Time histories of one simulation at the output times `t` [s].

    `states`: the `State` at every output time (leaves with a leading time
    axis): position [m] (earth axes), quaternion, `V` [m/s], `Omega`
    [rad/s], `eta`, `eta_dot`, aerodynamic lag states. Accelerations from
    the equations of motion at the same instants: `V_dot` [m/s^2],
    `Omega_dot` [rad/s^2], `eta_ddot`. Coupling quantities: `J` inertia
    tensor about the origin [kg m^2] `(T, 3, 3)` and `h` [kg m^2/s] `(T, 3)`.
    `gravity` [m/s^2], `coupling` (its name), `case_name`. The state
    components are also views: `result.V` is `result.states.V`.
    """

    t: Float[Array, " T"]
    states: State
    V_dot: Float[Array, "T 3"]
    Omega_dot: Float[Array, "T 3"]
    eta_ddot: Float[Array, "T n"]
    J: Float[Array, "T 3 3"]
    h: Float[Array, "T 3"]
    gravity: Float[Array, ""]
    coupling: str = eqx.field(static=True)
    case_name: str = eqx.field(static=True)

    @property
    def position(self) -> Float[Array, "T 3"]:
        return self.states.position

    @property
    def quaternion(self) -> Float[Array, "T 4"]:
        return self.states.quaternion

    @property
    def euler(self) -> Float[Array, "T 3"]:
        """Euler angles (phi, theta, psi) [rad]."""
        return euler_from_quaternion(self.states.quaternion)

    @property
    def V(self) -> Float[Array, "T 3"]:
        return self.states.V

    @property
    def Omega(self) -> Float[Array, "T 3"]:
        return self.states.Omega

    @property
    def eta(self) -> Float[Array, "T n"]:
        return self.states.eta

    @property
    def eta_dot(self) -> Float[Array, "T n"]:
        return self.states.eta_dot

    @property
    def accelerations(self) -> tuple[Float[Array, "T 3"], Float[Array, "T 3"], Float[Array, "T n"]]:
        """`(V_dot, Omega_dot, eta_ddot)`."""
        return self.V_dot, self.Omega_dot, self.eta_ddot


class Solution(eqx.Module):
    """What `solve_case` returns: output times, states and accelerations
    there, gravity [m/s^2], the external load model flown, diffrax's result
    code and the number of steps taken."""

    ts: Float[Array, " T"]
    states: State
    accelerations: tuple
    gravity: Float[Array, ""]
    forcing: AbstractLoads
    result: diffrax.RESULTS
    n_steps: Array


def prepare(system: EOMSystem, case: AbstractCase, coupling: AbstractCoupling, forcing: AbstractLoads):
    """Vector-field arguments, initial state (with the load model's own
    states) and end time of a case."""
    flight_control = case.flight_control
    forcing = forcing.for_integration(system)
    args = VectorFieldArgs(system, coupling, forcing, jnp.asarray(case.gravity, dtype=float), flight_control)
    y0 = case.initial_state(system)
    aero0 = forcing.initial_state(system)
    if aero0 is not None:
        y0 = eqx.tree_at(lambda y: y.aero, y0, aero0)
    if flight_control is not None:
        y0 = eqx.tree_at(lambda y: y.control, y0, flight_control.initial_state())
    return args, y0, jnp.asarray(case.t_end, dtype=float)


def solve_case(system: EOMSystem, case: AbstractCase, coupling: AbstractCoupling, ts: Float[Array, " T"], *,
               path: AbstractPath, forcing: AbstractLoads | None = None) -> Solution:
    """Integrate `case` along `path` (`AbstractIntegrator.path`) and
    evaluate the accelerations at the output times `ts` [s]. Traceable (no
    Python control flow on values); `forcing`: extra external loads added
    to the case's own."""
    forcing = case.loads if forcing is None else SumOfLoads((case.loads, forcing))
    args, y0, t1 = prepare(system, case, coupling, forcing)
    ys, dys, result, n_steps = path.solve(vector_field, y0, args, t1, ts, stop=diverged)
    if dys is None:
        dys = jax.vmap(lambda t, y: vector_field(t, y, args))(ts, ys)
    return Solution(ts, ys, (dys.V, dys.Omega, dys.eta_dot), args.gravity, forcing, result, n_steps)


def case_inputs(model: Model | EOMSystem | AbstractCase | None, case: AbstractCase | None = None, *,
                coupling: CouplingName | AbstractCoupling = "full") -> tuple[VectorFieldArgs, State]:
    """`(args, y0)`: the vector field's arguments and the initial state
    (with the load model's and the flight control's own states) of a case,
    as `simulate` integrates them; `flexjax.vector_field(t, y0, args)` is
    then the state's rate. Call forms as `simulate`. For inspecting or
    timing the vector field."""
    system, case, coupling = resolve(model, case, coupling)
    args, y0, _ = prepare(system, case, coupling, case.loads)
    return args, y0


def coupling_history(system: EOMSystem, coupling: AbstractCoupling, states: State):
    """`J (T, 3, 3)` [kg m^2] and `h (T, 3)` [kg m^2/s] along a state
    history, as the coupling form sees them (`AbstractCoupling.angular_terms`:
    `J0` and 0 for "none")."""
    return jax.vmap(lambda eta, eta_dot: coupling.angular_terms(system, eta, eta_dot))(states.eta, states.eta_dot)


@eqx.filter_jit
def _simulate(system, case, coupling, forcing, ts, path):
    sol = solve_case(system, case, coupling, ts, path=path, forcing=forcing)
    # The load model is the case's own: not returned.
    return eqx.tree_at(lambda s: s.forcing, sol, None), *coupling_history(system, coupling, sol.states)


def output_times(case: AbstractCase, t_out, n_out: int) -> Float[Array, " T"]:
    """`t_out` [s], or `n_out` points over `[0, t_end]` (whether they
    resolve the case is checked before tracing, `check_resolution`)."""
    if t_out is not None:
        return jnp.asarray(t_out, dtype=float)
    if int(n_out) < 2:
        raise InputError(f"n_out = {n_out!r}: at least two output times (t = 0 and t_end); one keeps only the "
                         "initial state")
    return jnp.linspace(0.0, jnp.asarray(case.t_end, dtype=float), n_out)


def simulate(
    model: Model | EOMSystem | AbstractCase | None,
    case: AbstractCase | None = None,
    *,
    coupling: CouplingName | AbstractCoupling = "full",
    forcing: AbstractLoads | None = None,
    t_out: Float[Array, " T"] | None = None,
    n_out: int = 201,
    integrator: AbstractIntegrator = Adaptive(),
    name: str = "",
) -> Result:
    """Simulate `case` with the chosen equations of motion.

    **Arguments:**

    - `model`, `case`: the case and what it flies on. A case flown from a
      trim carries its model: `simulate(case)`. A free flight needs the
      `Model` (or the `EOMSystem` built once from it): `simulate(model, case)`.
    - `coupling`: `"full"` (all inertial coupling, default), `"none"` (classic
      mean axes) or `"physical"` (grid sums, for validation).
    - `forcing`: extra external loads, added to the case's own.
    - `t_out`: output times [s]; default `n_out` points over `[0, t_end]`.
    - `integrator`: `flexjax.Adaptive(rtol, atol)` (default: 1e-7, 1e-9)
      or `flexjax.FixedStep(dt)`, each with its diffrax solver (default
      `Tsit5`) and step limit.

    The vector field is compiled once per model, coupling and load-model
    structure: cases that differ only in their numbers reuse it. For the
    loads along the way use `flexjax.run_case` (same arguments).

    **Raises:** `SimulationError` with the time reached and the reason when the
    integration fails (step limit, step-size collapse, NaN); never returns a
    truncated or NaN trajectory.
    """
    system, case, coupling, ts, path = flown(model, case, coupling, t_out, n_out, integrator)
    sol, J, h = _simulate(system, unlabelled(case), coupling, forcing, ts, path)
    check(sol, case, system)
    V_dot, Omega_dot, eta_ddot = sol.accelerations
    return Result(ts, sol.states, V_dot, Omega_dot, eta_ddot, J, h, sol.gravity, coupling.name,
                  name or case.name)


def flown(model, case, coupling, t_out, n_out: int, integrator: AbstractIntegrator):
    """The preamble `simulate` and `flexjax.run_case` share: `(system,
    case, coupling, output times, integration path)`, the inputs checked."""
    system, case, coupling = resolve(model, case, coupling)
    if not isinstance(integrator, AbstractIntegrator):
        raise InputError(f"integrator = {integrator!r}: give flexjax.Adaptive(rtol, atol) or flexjax.FixedStep(dt)")
    check_inputs(system, case, integrator=integrator, t_out=t_out)
    ts = output_times(case, t_out, n_out)
    if t_out is None:
        check_resolution(case, n_out, case.name)
    return system, case, coupling, ts, integrator.path([float(case.t_end)], [np.asarray(ts)], "case")


def resolve(model: Model | EOMSystem | AbstractCase | None, case: AbstractCase | None,
            coupling: CouplingName | AbstractCoupling) -> tuple[EOMSystem, AbstractCase, AbstractCoupling]:
    """`(system, case, coupling)` of the `simulate(model, case)` /
    `simulate(case)` call forms."""
    if case is None:
        if not isinstance(model, AbstractCase):
            raise TypeError("simulate: give a case, e.g. simulate(case) or simulate(model, case)")
        model, case = None, model
    return case_system(model, case), case, get_coupling(coupling)


def divergence(sol: Solution, system: EOMSystem, good: np.ndarray) -> str:
    """Which limit of `diverged` was crossed, in words, judged by the last
    finite output of `good` (the one nearest its limit)."""
    if not good.size:
        return "the state stopped being finite at once"
    last = int(good[-1])
    t = float(np.asarray(sol.ts)[last])
    size = float(system.size_m)
    bound = float(deflection_bound(system, sol.states.eta[last]))
    rate = float(np.linalg.norm(np.asarray(sol.states.Omega)[last]))
    if bound / size >= rate / float(MAX_RATE):
        return (f"the elastic deflection grew past the aircraft's size, {size:.3g} m (bound sum |eta_a| reach_a: "
                f"{bound:.3g} m at t = {t:.6g} s)")
    return f"the angular rate grew past {float(MAX_RATE):.3g} rad/s ({rate:.3g} rad/s at t = {t:.6g} s)"


def check(sol: Solution, case: AbstractCase, system: EOMSystem) -> None:
    """Raise `SimulationError` unless the solve succeeded with finite states."""
    ts = np.asarray(sol.ts)
    finite = np.all(
        np.stack([np.all(np.isfinite(np.asarray(leaf)).reshape(len(ts), -1), axis=1)
                  for leaf in jax.tree_util.tree_leaves(sol.states)]),
        axis=0,
    )
    if sol.result == diffrax.RESULTS.successful and finite.all():
        return
    good = np.flatnonzero(finite)
    reached = float(ts[good[-1]]) if good.size else float(ts[0])
    following = float(ts[good[-1] + 1]) if good.size and good[-1] + 1 < len(ts) else float("nan")
    if sol.result == diffrax.RESULTS.event_occurred:
        raise SimulationError(f"{case.name}: the response diverged between t = {reached:.6g} s and "
                              f"{following:.6g} s: {divergence(sol, system, good)}, or the state stopped being "
                              "finite. Flutter or divergence at this flight point, or a load far beyond what the "
                              "structure carries?")
    reason = (
        diffrax.RESULTS[sol.result] if sol.result != diffrax.RESULTS.successful
        else "the state became NaN or infinite"
    )
    raise SimulationError(
        f"{case.name}: integration failed after t = {reached:.6g} s (the last good "
        f"output; the next was t = {following:.6g} s) after {int(sol.n_steps)} steps: "
        f"{reason}. A NaN in the loads or a diverging state also shows up as a "
        "step-size collapse or the step limit."
    )
