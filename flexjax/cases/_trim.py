"""Trim: level flight and the steady symmetric pull-up at load factor n_z
(theory §6).

Unknowns: angle of attack `alpha`, the trim command (the model's
`ControlSetup.trim` surfaces with their gains, e.g. an all-moving
stabiliser, else its pitch surfaces, e.g. the elevator; trailing edge down
positive; the other surfaces stay at zero), total thrust (along body x at the
`ControlSetup.engine_grids`) and, for a flexible trim, the static elastic
deformation `eta`. Flight path horizontal (theta = alpha), wings level,
pitch rate `q = g (n_z - cos alpha) / (U cos alpha)` so that the load factor
`n_z = (q U cos alpha + g cos theta) / g` is exactly the one asked for. The
equations are the accelerations of the equations of motion (the chosen
coupling, quasi-steady aerodynamics, gravity, thrust, the condition's extra
loads): `V_dot_x = V_dot_z = Omega_dot_y = 0` and `eta_ddot = 0`, solved by
Newton's method (optimistix) with the exact Jacobian.

A rigid trim (`flexible=False`) keeps `eta = 0` and solves the three
rigid-body equations only: the elastic equations are left out, so a case
flown from it starts with the static deformation missing and rings;
`Trim.elastic_residual` (max |eta_ddot| at the trim state) says by how much.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._dynamics._eom import STANDARD_GRAVITY, VectorFieldArgs, get_coupling, vector_field
from .._errors import FlexjaxError
from .._forcing import SumOfLoads
from .._kinematics import quaternion_from_euler
from .._state import State
from ..aero._forces import QuasiSteadyAerodynamics, Thrust
from ._condition import FlightCondition, check_trimmable


class TrimError(FlexjaxError, RuntimeError):
    """No trim exists within the limits; the message says which limit."""


class Trim(eqx.Module):
    """A trimmed flight condition.

    `condition` (the `FlightCondition` solved for: model, Mach, altitude,
    load factor, aerodynamics), `state` (the initial state for a
    simulation), `alpha` [rad], `pitch` the pitch command [rad] (the
    elevator), `stabiliser` the trim-surface command [rad] (its 1 g setting;
    zero where `ControlSetup.trim` names no surfaces), `controls
    (C,)` [rad] (every control surface, in the order of
    `condition.aero.control_names`), `thrust_N` (total), `load_factor`
    achieved, `residual` (max |acceleration residual| of the equations the
    trim balances), `elastic_residual` (max |eta_ddot| of the elastic
    equations at the trim state: ~0 for a flexible trim; for a rigid trim,
    `flexible=False`, the size of the elastic transient a case started from
    it begins with), `coupling`. Numbers are arrays, so trims of one model
    stack along a case axis.
    """

    condition: FlightCondition
    state: State
    alpha: Float[Array, ""]
    pitch: Float[Array, ""]
    controls: Float[Array, " C"]
    thrust_N: Float[Array, ""]
    load_factor: Float[Array, ""]
    residual: Float[Array, ""]
    elastic_residual: Float[Array, ""]
    stabiliser: Float[Array, ""]
    coupling: str = eqx.field(static=True)

    def thrust_loads(self) -> Thrust:
        """The trim thrust at the engine grids."""
        return self.condition.thrust(self.thrust_N)


def trim(
    condition: FlightCondition,
    *,
    coupling: str = "full",
    flexible: bool = True,
    pitch_limit_deg: float = 30.0,
    alpha_limit_deg: float = 15.0,
    max_thrust_N: float | None = None,
) -> Trim:
    """Trim at `condition` in level flight (`load_factor = 1`) or a steady
    symmetric pull-up (theory §6).

    **Arguments:** the `FlightCondition`; `coupling` of the equations of
    motion; `flexible` (solve for the static deformation too; `False`
    balances the rigid-body equations only, see the module docs); the limits
    of the trim command, the angle of attack and the thrust
    (`max_thrust_N` default: 40 % of the weight); every surface's
    deflection must also lie within the model's `ControlSetup.limits_deg`.

    **Raises:** `TrimError` if Newton's method does not converge, or the
    solution needs more than a limit; `ValueError` if the model has no
    panels or no `ControlSetup`.

    Inside `jit` or `grad` use `trim_solution`, the same solve without the
    checks (its derivatives come from the implicit function theorem).
    """
    check_trimmable(condition)
    tr, result = _compiled_trim(condition, coupling, flexible, float(condition.load_factor) == 1.0)
    tr = dataclasses.replace(tr, condition=condition)  # the caller's own condition, not a copy
    weight = float(condition.eom.tensors.mass) * STANDARD_GRAVITY
    res, alpha, thrust = (float(x) for x in (tr.residual, tr.alpha, tr.thrust_N))
    where = (f"n_z = {float(condition.load_factor):g}, U = {float(condition.airspeed):.1f} m/s, "
             f"altitude {float(condition.altitude_m):g} m")
    if result != optx.RESULTS.successful or not np.isfinite(res) or res > 1e-6:
        raise TrimError(f"trim did not converge at {where}: residual {res:.3e} ({optx.RESULTS[result]})")
    max_thrust = 0.4 * weight if max_thrust_N is None else max_thrust_N
    for value, limit, what in (
        (np.degrees(float(tr.pitch)), pitch_limit_deg, "pitch command [deg]"),
        (np.degrees(float(tr.stabiliser)), pitch_limit_deg, "stabiliser command [deg]"),
        (np.degrees(alpha), alpha_limit_deg, "angle of attack [deg]"),
    ):
        if abs(value) > limit:
            raise TrimError(f"no trim within control limits at {where}: {what} {value:.2f} needed, limit +-{limit}")
    names = condition.aero.control_names
    lo, hi = condition.model.control_setup.limits(names, np.inf)
    deflection = np.degrees(np.asarray(tr.controls))
    for k in np.flatnonzero((deflection < lo - 1e-9) | (deflection > hi + 1e-9)):
        raise TrimError(f"no trim within control limits at {where}: {names[k]} {deflection[k]:.2f} deg needed, "
                        f"limits {lo[k]:g}..{hi[k]:g} deg (ControlSetup.limits_deg)")
    if not -1e-9 * weight <= thrust <= max_thrust:
        raise TrimError(f"no trim within thrust limits at {where}: {thrust:.0f} N needed, range 0..{max_thrust:.0f} N")
    return tr


def trim_solution(condition: FlightCondition, *, coupling: str = "full", flexible: bool = True,
                  level: bool = False, known: tuple | None = None) -> tuple[Trim, optx.RESULTS]:
    """The trim solve of `trim` as a traceable function: no Python control
    flow on values, no checks; everything that depends on mass and stiffness
    comes from the condition, so derivatives with respect to the model flow
    (the implicit function theorem, through one Newton step on the live
    inputs at the solution; `_solve`).

    Where the model's `ControlSetup` has trim surfaces (a stabiliser), the
    aircraft is trimmed as it is flown: the stabiliser at its 1 g setting
    at this Mach number and altitude, and the pitch surfaces (elevator)
    balance the rest of a maneuver (CS 25.331(b) balanced maneuvers); at
    n_z = 1 the elevator is zero. `level=True` says that the condition's
    load factor is 1 (known before tracing): the stabiliser solve is then the
    whole trim, and the elevator solve, which would return zero, is skipped.

    `known`: the solution of these same equations and their Jacobian there,
    `trim_unknowns(...)` of the same arguments, computed apart (by a
    compiled call of its own that several programs share): Newton's method
    is then skipped and only its differentiable step is taken (it is the
    derivative; the value stays).

    **Returns:** `(Trim, result)`, `result` optimistix's success flag.
    """
    tr, result, _ = _trim(condition, coupling, flexible, level, known)
    return tr, result


def trim_unknowns(condition: FlightCondition, *, coupling: str = "full", flexible: bool = True,
                  level: bool = False) -> tuple:
    """`(x*, J)` of each Newton solve of `trim_solution` (one, or two with a
    stabiliser off 1 g), for its `known`: the unknowns `x* = (alpha,
    command, thrust / thrust_ref, eta)` and the equations' Jacobian there.
    Traceable; carries no derivative."""
    return _trim(*_held((condition,)), coupling, flexible, level, None)[2]


def _trim(condition, coupling, flexible, level, known):
    """`(Trim, result, unknowns)` of `trim_solution`."""
    n = condition.eom.n_modes
    x0 = jnp.concatenate([jnp.array([0.05, 0.0, 0.5]), jnp.zeros(n if flexible else 0)])
    known = (None, None) if known is None else tuple(known) + (None,) * (2 - len(known))
    if condition.elevator_gains is None:
        tr, result, x = _solve(condition, condition.pitch_gains, None, x0, coupling, flexible, known[0])
        return tr, result, (x,)
    one_g = eqx.tree_at(lambda c: c.load_factor, condition, jnp.ones_like(condition.load_factor))
    on_stabiliser, first, x_first = _solve(one_g, condition.pitch_gains, None, x0, coupling, flexible, known[0])
    if level:
        return eqx.tree_at(lambda t: (t.pitch, t.stabiliser), on_stabiliser,
                           (jnp.zeros_like(on_stabiliser.pitch), on_stabiliser.pitch)), first, (x_first,)
    x1 = jnp.concatenate([jnp.stack([on_stabiliser.alpha, jnp.zeros_like(on_stabiliser.alpha),
                                     on_stabiliser.thrust_N / _thrust_ref(condition)]),
                          on_stabiliser.state.eta if flexible else jnp.zeros(0)])
    tr, result, x_second = _solve(condition, condition.elevator_gains, on_stabiliser.controls, x1, coupling,
                                  flexible, known[1])
    result = optx.RESULTS.where(first == optx.RESULTS.successful, result, first)
    return eqx.tree_at(lambda t: t.stabiliser, tr, on_stabiliser.pitch), result, (x_first, x_second)


_traces: list = []  # one entry per compilation of `_compiled_trim` (tests count them)


@eqx.filter_jit
def _compiled_trim(condition, coupling, flexible, level):
    # Compiled once per model shape (grids, modes, panels, controls) for
    # level flight and once for maneuvers: trims at other speeds, altitudes,
    # load factors or masses reuse them.
    _traces.append((coupling, flexible, level))
    return trim_solution(condition, coupling=coupling, flexible=flexible, level=level)


def _thrust_ref(condition):
    return 0.1 * condition.eom.tensors.mass * STANDARD_GRAVITY


def _solve(condition, gains, fixed, x0, coupling, flexible, known=None):
    """Newton's method for alpha, the command of `gains`, thrust and eta,
    with the other controls at `fixed (C,)` (or zero).

    Newton's method runs on the inputs held constant (`stop_gradient`); the
    derivatives come from one Newton step on the live inputs at its
    solution, `x = x* - J^-1 r(x*)` with the Jacobian `J` held: the value is
    `x*` (r vanishes there), the derivative `-J^-1 dr/dp`, the implicit
    function theorem's. Only one evaluation of the residual is then
    differentiated, not Newton's loop and its Jacobian: in reverse mode the
    trim's share of the program (and of its compile time) shrinks.
    """
    flight, derivative, balanced = _equations(condition, gains, fixed, coupling, flexible)
    _, held_derivative, _ = _equations(*_held((condition, gains, fixed)), coupling, flexible)

    def residual(x, args):
        return balanced(held_derivative(x))

    if known is None:
        sol = optx.root_find(residual, optx.Newton(rtol=1e-11, atol=1e-9), jax.lax.stop_gradient(x0),
                             max_steps=50, throw=False)
        x_held, outcome = sol.value, sol.result
        J = jax.jacfwd(residual)(x_held, None)
    else:
        (x_held, J), outcome = jax.lax.stop_gradient(known), optx.RESULTS.successful
    d = derivative(x_held)
    r = balanced(d)
    x = x_held - jnp.linalg.solve(J, r)
    res, elastic = jnp.max(jnp.abs(r)), d.eta_dot
    state, pitch, controls, thrust, _ = flight(x)
    alpha = x[0]
    U, g = condition.airspeed, STANDARD_GRAVITY
    n_achieved = (state.Omega[1] * U * jnp.cos(alpha) + g * jnp.cos(alpha)) / g
    return (Trim(condition, state, alpha, pitch, controls, thrust, n_achieved, res, jnp.max(jnp.abs(elastic), initial=0.0),
                 jnp.zeros_like(alpha), coupling), outcome, (x_held, J))


def _held(tree):
    """`tree` with its floating-point arrays held constant for autodiff."""
    arrays, rest = eqx.partition(tree, eqx.is_inexact_array)
    return eqx.combine(jax.lax.stop_gradient(arrays), rest)


def _equations(condition, gains, fixed, coupling, flexible):
    """`(flight, derivative, balanced)` of the trim unknowns `x = (alpha,
    command, thrust / thrust_ref, eta)`: the flight state and its load
    models, the state's time derivative, and the equations to zero."""
    eom = condition.eom
    n = eom.n_modes
    g = STANDARD_GRAVITY
    thrust_ref = _thrust_ref(condition)
    U = condition.airspeed
    load_factor = condition.load_factor
    extra = () if condition.extra_loads is None else (condition.extra_loads,)
    base = jnp.zeros_like(gains) if fixed is None else fixed

    def flight(x):
        alpha, pitch, thrust, eta = x[0], x[1], x[2] * thrust_ref, x[3:] if flexible else jnp.zeros(n)
        q = g * (load_factor - jnp.cos(alpha)) / (U * jnp.cos(alpha))
        zero = jnp.zeros_like(alpha)
        V = U * jnp.stack([jnp.cos(alpha), zero, jnp.sin(alpha)])
        state = State(jnp.zeros(3), quaternion_from_euler(jnp.stack([zero, alpha, zero])), V,
                      jnp.stack([zero, q, zero]), eta, jnp.zeros(n))
        controls = base + pitch * gains
        aero = QuasiSteadyAerodynamics(condition.aero, condition.altitude_m, controls=lambda t, y: controls)
        return state, pitch, controls, thrust, SumOfLoads((aero, condition.thrust(thrust)) + extra)

    def derivative(x):
        state, _, _, _, loads = flight(x)
        return vector_field(0.0, state, VectorFieldArgs(eom, get_coupling(coupling), loads, jnp.asarray(g)))

    def balanced(d):
        r = jnp.stack([d.V[0], d.V[2], d.Omega[1] * U])
        return jnp.concatenate([r, d.eta_dot]) if flexible else r

    return flight, derivative, balanced
