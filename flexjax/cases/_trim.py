"""Trim: level flight and the steady symmetric pull-up at load factor n_z.

Unknowns: angle of attack `alpha`, elevator deflection (both sides, trailing
edge down positive), total thrust (along body x at the engines) and, for a
flexible trim, the static elastic deformation `eta`. Flight path horizontal
(theta = alpha), wings level, pitch rate `q = g (n_z - cos alpha) / (U cos
alpha)` so that the load factor `n_z = (q U cos alpha + g cos theta) / g`
is exactly the one asked for. The equations are the accelerations of the
equations of motion (the chosen coupling, quasi-steady aerodynamics, gravity,
thrust): `V_dot_x = V_dot_z = Omega_dot_y = 0` and `eta_ddot = 0`, solved by
Newton's method (optimistix) with the exact Jacobian.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from .._dynamics._eom import (
    STANDARD_GRAVITY,
    EOMSystem,
    VectorFieldArgs,
    get_coupling,
    vector_field,
)
from .._forcing import SumOfLoads
from .._kinematics import quaternion_from_euler
from .._state import State
from ..aero._forces import AeroSystem, QuasiSteadyAerodynamics, Thrust


class TrimError(RuntimeError):
    """No trim exists within the limits; the message says which limit."""


class Trim(eqx.Module):
    """A trimmed flight condition.

    `state` (the initial state for a simulation), `alpha` [rad], `controls
    (C,)` [rad] (every control surface; elevators at trim), `thrust_N`
    (total), `engines` (grid rows), `airspeed` [m/s], `altitude_m`,
    `load_factor` achieved, `residual` (max |acceleration residual|), `coupling`.
    Numbers are arrays, so trims of one model stack along a case axis.
    """

    state: State
    alpha: Float[Array, ""]
    controls: Float[Array, " C"]
    thrust_N: Float[Array, ""]
    engines: Float[Array, " E"]
    airspeed: Float[Array, ""]
    altitude_m: Float[Array, ""]
    load_factor: Float[Array, ""]
    residual: Float[Array, ""]
    coupling: str = eqx.field(static=True)

    def thrust_loads(self) -> Thrust:
        return _engine_thrust(self.engines, self.thrust_N)


def _engine_thrust(rows, thrust) -> Thrust:
    """Total `thrust` [N] shared by the engines at grid `rows`, along body x."""
    e = rows.shape[0]
    return Thrust(rows, jnp.tile(jnp.stack([thrust / e, 0.0, 0.0]), (e, 1)))


def _elevator_map(aero_system: AeroSystem, names, elevators) -> np.ndarray:
    missing = [e for e in elevators if e not in names]
    if missing:
        raise ValueError(f"trim: no control surfaces {missing}; the model has {names}")
    return np.array([1.0 if n in elevators else 0.0 for n in names])


def trim(
    model,
    aero_system: AeroSystem,
    *,
    airspeed: float,
    altitude_m: float = 0.0,
    load_factor: float = 1.0,
    coupling: str = "full",
    flexible: bool = True,
    elevators: tuple[str, ...] = ("elevator_right", "elevator_left"),
    engines: tuple[int, ...] = (4001, 4002, 4003, 4004),
    elevator_limit_deg: float = 30.0,
    alpha_limit_deg: float = 15.0,
    max_thrust_N: float | None = None,
    extra_loads=None,
    eom_system: EOMSystem | None = None,
) -> Trim:
    """Trim `model` at `airspeed` [m/s] and `altitude_m` in level flight
    (`load_factor = 1`) or a steady symmetric pull-up (the seed: 1.67).

    **Raises:** `TrimError` if Newton's method does not converge, or the
    solution needs more than the elevator, angle-of-attack or thrust limits
    (`max_thrust_N` default: 40 % of the weight). `extra_loads`: further
    steady load models in the balance, e.g. a drag correction
    (`flexjax.models.transport_aero_correction`).

    Inside `jit` or `grad` use `trim_solution`, the same solve without the
    checks (its derivatives come from the implicit function theorem).
    """
    eom = EOMSystem.from_model(model) if eom_system is None else eom_system
    elevator = _elevator_map(aero_system, model.aero.panels.control_names, elevators)
    tr, result = trim_solution(eom, aero_system, elevator=elevator, engine_rows=model.structure.index_of(list(engines)),
                               airspeed=airspeed, altitude_m=altitude_m, load_factor=load_factor,
                               coupling=coupling, flexible=flexible, extra_loads=extra_loads)
    weight = float(eom.tensors.mass) * STANDARD_GRAVITY
    res, alpha, thrust = float(tr.residual), float(tr.alpha), float(tr.thrust_N)
    de = float(np.asarray(tr.controls)[np.argmax(elevator)])
    where = f"n_z = {load_factor}, U = {float(airspeed)} m/s, altitude {altitude_m} m"
    if result != optx.RESULTS.successful or not np.isfinite(res) or res > 1e-6:
        raise TrimError(f"trim did not converge at {where}: residual {res:.3e} ({optx.RESULTS[result]})")
    max_thrust = 0.4 * weight if max_thrust_N is None else max_thrust_N
    for value, limit, what in (
        (np.degrees(de), elevator_limit_deg, "elevator [deg]"),
        (np.degrees(alpha), alpha_limit_deg, "angle of attack [deg]"),
    ):
        if abs(value) > limit:
            raise TrimError(f"no trim within control limits at {where}: {what} {value:.2f} needed, limit +-{limit}")
    if not -1e-9 * weight <= thrust <= max_thrust:
        raise TrimError(f"no trim within thrust limits at {where}: {thrust:.0f} N needed, range 0..{max_thrust:.0f} N")
    return tr


def trim_solution(
    eom: EOMSystem,
    aero_system: AeroSystem,
    *,
    elevator: Float[Array, " C"],
    engine_rows: Array,
    airspeed: float,
    altitude_m: float = 0.0,
    load_factor: float = 1.0,
    coupling: str = "full",
    flexible: bool = True,
    extra_loads=None,
) -> tuple[Trim, optx.RESULTS]:
    """The trim solve of `trim` as a traceable function: no Python control
    flow on values, no checks; everything that depends on mass and stiffness
    comes from `eom` and `aero_system`, so derivatives with respect to them
    flow (Newton's method is differentiated implicitly by optimistix).
    `elevator (C,)`: 1 for the surfaces that trim, 0 else; `engine_rows`:
    grid rows of the engines.

    **Returns:** `(Trim, result)`, `result` optimistix's success flag.
    """
    elevator, rows = jnp.asarray(elevator, dtype=float), jnp.asarray(engine_rows)
    n = eom.n_modes
    g = STANDARD_GRAVITY
    thrust_ref = 0.1 * eom.tensors.mass * g
    U = float(airspeed)

    def flight(x):
        alpha, de, thrust, eta = x[0], x[1], x[2] * thrust_ref, x[3:] if flexible else jnp.zeros(n)
        q = g * (load_factor - jnp.cos(alpha)) / (U * jnp.cos(alpha))
        V = U * jnp.stack([jnp.cos(alpha), 0.0, jnp.sin(alpha)])
        state = State(jnp.zeros(3), quaternion_from_euler(jnp.stack([0.0, alpha, 0.0])), V,
                      jnp.stack([0.0, q, 0.0]), eta, jnp.zeros(n))
        controls = de * elevator
        thrust_model = _engine_thrust(rows, thrust)
        aero = QuasiSteadyAerodynamics(aero_system, altitude_m, controls=lambda t, y: controls)
        parts = (aero, thrust_model) + (() if extra_loads is None else (extra_loads,))
        return state, controls, thrust, SumOfLoads(parts)

    def residual(x, args):
        state, _, _, loads = flight(x)
        d = vector_field(0.0, state, VectorFieldArgs(eom, get_coupling(coupling), loads, jnp.asarray(g)))
        r = jnp.stack([d.V[0], d.V[2], d.Omega[1] * U])
        return jnp.concatenate([r, d.eta_dot]) if flexible else r

    x0 = jnp.concatenate([jnp.array([0.05, 0.0, 0.5]), jnp.zeros(n if flexible else 0)])
    sol = optx.root_find(residual, optx.Newton(rtol=1e-11, atol=1e-9), x0, max_steps=50, throw=False)
    x = sol.value
    res = jnp.max(jnp.abs(residual(x, None)))
    state, controls, thrust, _ = flight(x)
    alpha = x[0]
    n_achieved = (state.Omega[1] * U * jnp.cos(alpha) + g * jnp.cos(alpha)) / g
    as_array = lambda x: jnp.asarray(x, dtype=float)
    tr = Trim(state, alpha, controls, thrust, rows, as_array(U), as_array(altitude_m), n_achieved, res, coupling)
    return tr, sol.result
