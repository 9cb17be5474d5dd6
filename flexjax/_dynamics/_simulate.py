"""Time integration with diffrax, and the simulation result."""

import os

import diffrax
import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._eom import (
    AbstractCoupling, CouplingName, EOMSystem, VectorFieldArgs, _as_system, get_coupling,
    vector_field,
)
from .._forcing import AbstractLoads, SumOfLoads
from .._kinematics import euler_from_quaternion
from .._model._model import Model
from .._state import State
from ._case import AbstractCase


class SimulationError(RuntimeError):
    """The time integration failed; the message says when and why."""


class Result(eqx.Module):
    """Time histories of one simulation, at the output times `t` [s].

    States: `position` [m] (earth axes), `quaternion`, `euler` (phi, theta,
    psi) [rad], `V` [m/s], `Omega` [rad/s], `eta`, `eta_dot`; accelerations
    from the equations of motion at the same instants: `V_dot` [m/s^2],
    `Omega_dot` [rad/s^2], `eta_ddot`; coupling quantities: `J` inertia tensor
    about the origin [kg m^2] `(T, 3, 3)` and `h` [kg m^2/s] `(T, 3)`.
    """

    t: Float[Array, " T"]
    position: Float[Array, "T 3"]
    quaternion: Float[Array, "T 4"]
    euler: Float[Array, "T 3"]
    V: Float[Array, "T 3"]
    Omega: Float[Array, "T 3"]
    eta: Float[Array, "T n"]
    eta_dot: Float[Array, "T n"]
    V_dot: Float[Array, "T 3"]
    Omega_dot: Float[Array, "T 3"]
    eta_ddot: Float[Array, "T n"]
    J: Float[Array, "T 3 3"]
    h: Float[Array, "T 3"]
    states: State
    gravity: Float[Array, ""]
    coupling: str = eqx.field(static=True)
    case_name: str = eqx.field(static=True)
    model_name: str = eqx.field(static=True)

    def save(self, path: str | os.PathLike, name: str | None = None, mode: str = "a", *,
             controls=None, control_names=(), station_loads=None, station_names=(),
             nodal_loads=None, loads_method: str | None = None) -> None:
        """Write to HDF5 group `/cases/<name>` (default: the case name).

        Layout: `time (T,)` [s]; `states/{position, quaternion, euler, V,
        Omega, eta, eta_dot, V_dot, Omega_dot, eta_ddot, aero}`;
        `coupling/{J (T,3,3), h (T,3)}`; optional `controls/deflection (T, C)`
        [rad] with `controls/names`; `stations/loads (T, S, 6)` [N, N m]
        (Fx Fy Fz Mx My Mz) with `stations/names`; `nodal_loads (T, N, 6)`.
        Attributes: `coupling`, `model`, `gravity_m_s2`, `loads_method`,
        `units`. An existing group of that name is replaced; the rest of the
        file is kept (write the model first with `save_model` to make the file
        self-contained: `load_model` reads it back)."""
        name = name or self.case_name
        with h5py.File(path, mode) as f:
            if f"cases/{name}" in f:
                del f[f"cases/{name}"]
            g = f.require_group("cases").create_group(name)
            g.attrs.update(coupling=self.coupling, model=self.model_name, gravity_m_s2=float(self.gravity),
                           units="SI, body axes x fwd y stbd z down")
            g["time"] = np.asarray(self.t)
            s = g.create_group("states")
            for k in ("position", "quaternion", "euler", "V", "Omega", "eta", "eta_dot",
                      "V_dot", "Omega_dot", "eta_ddot"):
                s[k] = np.asarray(getattr(self, k))
            s["aero"] = np.asarray(self.states.aero)
            c = g.create_group("coupling")
            c["J"], c["h"] = np.asarray(self.J), np.asarray(self.h)
            if loads_method is not None:
                g.attrs["loads_method"] = loads_method
            strings = h5py.string_dtype()
            if controls is not None:
                ctl = g.create_group("controls")
                ctl["deflection"] = np.asarray(controls)
                ctl.create_dataset("names", data=list(control_names), dtype=strings)
            if station_loads is not None:
                st = g.create_group("stations")
                st["loads"] = np.asarray(station_loads)
                st.create_dataset("names", data=list(station_names), dtype=strings)
                st.create_dataset("components", data=["Fx", "Fy", "Fz", "Mx", "My", "Mz"], dtype=strings)
            if nodal_loads is not None:
                g["nodal_loads"] = np.asarray(nodal_loads)


def _outputs(args: VectorFieldArgs, ts, ys: State):
    """Accelerations, J and h at the output times (vmapped, inside the jit)."""

    def one(t, y):
        dy = vector_field(t, y, args)
        tensors = args.system.tensors
        if args.coupling.name == "none":
            J, h = tensors.J0, jnp.zeros(3)
        else:
            J, h = tensors.inertia_tensor(y.eta), tensors.h_term(y.eta, y.eta_dot)
        return dy.V, dy.Omega, dy.eta_dot, J, h

    return jax.vmap(one)(ts, ys)


@eqx.filter_jit
def _integrate(args, y0, t1, ts, solver, controller, dt0, max_steps):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, 0.0, t1, dt0, y0, args=args,
        saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
        max_steps=max_steps, throw=False,
    )
    return sol.ys, sol.result, sol.stats["num_steps"], _outputs(args, ts, sol.ys)


def prepare(system: EOMSystem, case: AbstractCase, coupling: AbstractCoupling, loads: AbstractLoads):
    """Vector-field arguments, initial state (with the load model's own
    states) and end time of a case."""
    args = VectorFieldArgs(system, coupling, loads, jnp.asarray(case.gravity, dtype=float))
    y0 = case.initial_state(system)
    aero0 = loads.initial_state(system)
    if aero0 is not None:
        y0 = eqx.tree_at(lambda y: y.aero, y0, aero0)
    return args, y0, jnp.asarray(case.t_end, dtype=float)


def stepping(dt, rtol, atol):
    """Step-size controller and initial step: adaptive (PID) or fixed `dt`."""
    if dt is None:
        return diffrax.PIDController(rtol=rtol, atol=atol), None
    return diffrax.ConstantStepSize(), jnp.asarray(dt, dtype=float)


def simulate(
    model: Model | EOMSystem,
    case: AbstractCase,
    *,
    coupling: CouplingName | AbstractCoupling = "full",
    loads: AbstractLoads | None = None,
    t_out: Float[Array, " T"] | None = None,
    n_out: int = 201,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    dt: float | None = None,
    solver: diffrax.AbstractSolver | None = None,
    max_steps: int = 100_000,
    name: str = "",
) -> Result:
    """Simulate `case` on `model` with the chosen equations of motion.

    **Arguments:**

    - `model`: a `Model` or an `EOMSystem` built once from it.
    - `case`: an `AbstractCase`, e.g. `flexjax.cases.FreeFlight`.
    - `coupling`: `"full"` (all inertial coupling, default), `"none"` (classic
      mean axes) or `"physical"` (grid sums, for validation).
    - `loads`: extra external loads, added to the case's own.
    - `t_out`: output times [s]; default `n_out` points over `[0, t_end]`.
    - `rtol`, `atol`: tolerances of the adaptive step (PID controller).
    - `dt`: a fixed step [s] instead of adaptive stepping (for batches).
    - `solver`: a diffrax solver; default `Tsit5`.
    - `max_steps`: step limit.

    The vector field is compiled once per model, coupling and load-model
    structure: cases that differ only in their numbers reuse it.

    **Raises:** `SimulationError` with the time reached and the reason when the
    integration fails (step limit, step-size collapse, NaN); never returns a
    truncated or NaN trajectory.
    """
    system = _as_system(model)
    coupling = get_coupling(coupling)
    case_loads = case.loads if loads is None else SumOfLoads((case.loads, loads))
    args, y0, t1 = prepare(system, case, coupling, case_loads)
    ts = jnp.linspace(0.0, t1, n_out) if t_out is None else jnp.asarray(t_out, dtype=float)
    solver = diffrax.Tsit5() if solver is None else solver
    controller, dt0 = stepping(dt, rtol, atol)
    ys, result, n_steps, (V_dot, Omega_dot, eta_ddot, J, h) = _integrate(
        args, y0, t1, ts, solver, controller, dt0, max_steps
    )
    _check(result, ts, ys, n_steps, case)
    return Result(
        t=ts, position=ys.position, quaternion=ys.quaternion,
        euler=euler_from_quaternion(ys.quaternion), V=ys.V, Omega=ys.Omega,
        eta=ys.eta, eta_dot=ys.eta_dot, V_dot=V_dot, Omega_dot=Omega_dot,
        eta_ddot=eta_ddot, J=J, h=h, states=ys, gravity=args.gravity, coupling=coupling.name,
        case_name=name or case.name,
        model_name=model.name if isinstance(model, Model) else "",
    )


def _check(result, ts, ys: State, n_steps, case) -> None:
    finite = np.all(
        np.stack([np.all(np.isfinite(np.asarray(leaf)).reshape(len(ts), -1), axis=1)
                  for leaf in jax.tree_util.tree_leaves(ys)]),
        axis=0,
    )
    if result == diffrax.RESULTS.successful and finite.all():
        return
    good = np.flatnonzero(finite)
    reached = float(ts[good[-1]]) if good.size else float(ts[0])
    following = float(ts[good[-1] + 1]) if good.size and good[-1] + 1 < len(ts) else float("nan")
    reason = (
        diffrax.RESULTS[result] if result != diffrax.RESULTS.successful
        else "the state became NaN or infinite"
    )
    raise SimulationError(
        f"{case.name}: integration failed after t = {reached:.6g} s (the last good "
        f"output; the next was t = {following:.6g} s) after {int(n_steps)} steps: "
        f"{reason}. A NaN in the loads or a diverging state also shows up as a "
        "step-size collapse or the step limit."
    )
