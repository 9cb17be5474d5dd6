"""One path from a load case to its loads: integrate, evaluate the
accelerations, the external nodal loads, the force summation of the coupling
form flown and the monitoring stations (theory §5, §9).

`case_loads` is the traceable core; `run_case` (one case, checked, with a
results object that owns its file layout), `flexjax.sweep` (vmapped chunks)
and `flexjax.LoadsProblem` (differentiated) all call it.
"""

import os

import diffrax
import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, Bool, Float

from .._dynamics._case import AbstractCase, unlabelled
from .._dynamics._eom import AbstractCoupling, CouplingName, EOMSystem
from .._dynamics._integrator import AbstractIntegrator, AbstractPath, Adaptive
from .._dynamics._simulate import Result, SimulationError, Solution, check, coupling_history, flown, solve_case
from .._files import group_name, open_for_writing, replaced_group
from .._forcing import AbstractLoads
from .._model._model import Model
from .._model._stations import COMPONENTS, Stations
from ._load_factor import COMPONENTS as LOAD_FACTORS, load_factor
from ._recovery import external_nodal_loads, force_summation, residuals


class CaseLoads(eqx.Module):
    """What `case_loads` returns: the `solution`, nodal loads `nodal (T, N,
    6)` [N, N m] (or `None`), station loads `stations (T, S, 6)` (or `None`),
    the load factors `load_factor (T, 3)` (n_x, n_y, n_z at the c.g.,
    `flexjax.loads.load_factor`) and `ok`, false if the solver failed or a
    load is not finite."""

    solution: Solution
    nodal: Float[Array, "T N 6"] | None
    stations: Float[Array, "T S 6"] | None
    load_factor: Float[Array, "T 3"]
    ok: Bool[Array, ""]


def case_loads(system: EOMSystem, case: AbstractCase, coupling: AbstractCoupling, ts: Float[Array, " T"], *,
               stations: Stations | None, path: AbstractPath, forcing: AbstractLoads | None = None,
               keep_nodal: bool = True) -> CaseLoads:
    """Loads of one case at the output times `ts` [s], integrated along
    `path` (`AbstractIntegrator.path`), traceable (no Python control flow
    on values). The force summation is the one `coupling` owns (coupled for
    "full" and "physical", conventional for "none")."""
    sol = solve_case(system, case, coupling, ts, path=path, forcing=forcing)
    ext = external_nodal_loads(sol.forcing, system, sol)
    L = force_summation(system, sol.states, sol.accelerations, ext, sol.gravity, coupling)
    S = None if stations is None else stations.history(system.grid_position, L)
    finite = jnp.all(jnp.isfinite(L if S is None else S))
    ok = (sol.result == diffrax.RESULTS.successful) & finite
    n = load_factor(system, sol.states, sol.accelerations, sol.gravity)
    return CaseLoads(sol, L if keep_nodal else None, S, n, ok)


class CaseResult(eqx.Module):
    """One case flown and its loads (`run_case`).

    - `result`: the motion (`flexjax.Result`).
    - `nodal_loads (T, N, 6)` [N, N m]: force summation at the grids.
    - `station_loads (T, S, 6)` [N, N m] (Fx Fy Fz Mx My Mz) at `station_names`,
      or `None` without stations.
    - `controls (T, C)` [rad] with `control_names`, for cases with controls.
    - `load_factor (T, 3)`: n_x, n_y, n_z at the c.g. (n_z = 1 in level
      flight; `flexjax.loads.load_factor`).
    - `commands`: for a case flown by a flight control, its laws' commands
      and the pilot's inputs `{name: (T,)}` (`flight_control.commands`),
      else `None`; the actuators' states are `result.states.control`.
    - `loads_method`: "fsm" (coupled) or "conventional".
    - `residual_elastic`, `residual_rigid (T,)`: relative residuals of the
      loads identities (`flexjax.loads.residuals`), about 1e-15 for "fsm".
    """

    result: Result
    nodal_loads: Float[Array, "T N 6"]
    station_loads: Float[Array, "T S 6"] | None
    controls: Float[Array, "T C"] | None
    residual_elastic: Float[Array, " T"]
    residual_rigid: Float[Array, " T"]
    load_factor: Float[Array, "T 3"]
    station_names: tuple[str, ...] = eqx.field(static=True)
    control_names: tuple[str, ...] = eqx.field(static=True)
    loads_method: str = eqx.field(static=True)
    commands: dict[str, Float[Array, " T"]] | None = None

    @property
    def t(self) -> Float[Array, " T"]:
        return self.result.t

    def station(self, name: str) -> Float[Array, "T 6"]:
        """Loads `(T, 6)` of the station `name`."""
        if name not in self.station_names:
            raise KeyError(f"no station {name!r}; this result has {self.station_names}")
        return self.station_loads[:, self.station_names.index(name)]

    def save(self, path: str | os.PathLike, name: str | None = None) -> str:
        """Write to HDF5 group `/cases/<name>` of `path` (default name: the
        case's), replacing a group of that name only once the new one is
        complete, and keeping the rest of the file (write the model first with `save_model` to make the file
        self-contained). The name is one group's name, never a path: a name
        with '/' (a label like "/sweep") is refused. Layout:

            /cases/<name>/time (T,) [s]
              states/{position, quaternion, euler, V, Omega, eta, eta_dot,
                      V_dot, Omega_dot, eta_ddot, aero}
              coupling/{J (T,3,3), h (T,3)}
              nodal_loads (T, N, 6), residuals/{elastic, rigid} (T,)
              load_factor (T, 3) n_x, n_y, n_z at the c.g. (attribute components)
              stations/{loads (T, S, 6), names, components}   (with stations)
              controls/{deflection (T, C) [rad], names}        (with controls)
              flight_control/{<command> (T,), state (T, K)}    (flown by a flight control)
            attributes: coupling, loads_method, gravity_m_s2, units

        **Returns:** the group's path in the file.
        """
        r = self.result
        name = group_name(name or r.case_name, "CaseResult.save: name" if name else "CaseResult.save: the case's label")
        strings = h5py.string_dtype()
        with open_for_writing(path) as f, replaced_group(f.require_group("cases"), name) as g:
            g.attrs.update(coupling=r.coupling, loads_method=self.loads_method, gravity_m_s2=float(r.gravity),
                           units="SI, body axes x fwd y stbd z down")
            g["time"] = np.asarray(r.t)
            s = g.create_group("states")
            for k in ("position", "quaternion", "euler", "V", "Omega", "eta", "eta_dot", "V_dot", "Omega_dot",
                      "eta_ddot"):
                s[k] = np.asarray(getattr(r, k))
            s["aero"] = np.asarray(r.states.aero)
            c = g.create_group("coupling")
            c["J"], c["h"] = np.asarray(r.J), np.asarray(r.h)
            g["nodal_loads"] = np.asarray(self.nodal_loads)
            g["load_factor"] = np.asarray(self.load_factor)
            g["load_factor"].attrs["components"] = ",".join(LOAD_FACTORS)
            res = g.create_group("residuals")
            res["elastic"], res["rigid"] = np.asarray(self.residual_elastic), np.asarray(self.residual_rigid)
            if self.station_loads is not None:
                st = g.create_group("stations")
                st["loads"] = np.asarray(self.station_loads)
                st.create_dataset("names", data=list(self.station_names), dtype=strings)
                st.create_dataset("components", data=list(COMPONENTS), dtype=strings)
            if self.controls is not None:
                ctl = g.create_group("controls")
                ctl["deflection"] = np.asarray(self.controls)
                ctl.create_dataset("names", data=list(self.control_names), dtype=strings)
            if self.commands is not None:
                fc = g.create_group("flight_control")
                for key, value in self.commands.items():
                    fc[key] = np.asarray(value)
                fc["state"] = np.asarray(jax.vmap(lambda x: ravel_pytree(x)[0])(r.states.control))
        return f"/cases/{name}"


@eqx.filter_jit
def _run(system, case, coupling, forcing, stations, ts, path):
    out = case_loads(system, case, coupling, ts, stations=stations, path=path, forcing=forcing)
    J, h = coupling_history(system, coupling, out.solution.states)
    controls, commands = case.control_history(ts, out.solution.states, system)
    return eqx.tree_at(lambda o: o.solution.forcing, out, None), J, h, controls, commands


def run_case(
    model: Model | EOMSystem | AbstractCase | None,
    case: AbstractCase | None = None,
    *,
    coupling: CouplingName | AbstractCoupling = "full",
    forcing: AbstractLoads | None = None,
    stations: Stations | None = None,
    t_out: Float[Array, " T"] | None = None,
    n_out: int = 201,
    integrator: AbstractIntegrator = Adaptive(),
    name: str = "",
) -> CaseResult:
    """Fly `case` and recover its loads: nodal loads by the force summation
    of the coupling form flown, station loads, control deflections and the
    residuals of the loads identities.

    Arguments as `flexjax.simulate` (`run_case(case)` for a case flown from
    a trim, `run_case(model, case)` for a free flight), plus `stations`
    (default: the model's). External loads must have a nodal form.

    **Raises:** `SimulationError` when the integration fails.
    """
    system, case, coupling, ts, path = flown(model, case, coupling, t_out, n_out, integrator)
    stations = system.stations if stations is None else stations
    out, J, h, controls, commands = _run(system, unlabelled(case), coupling, forcing, stations, ts, path)
    sol = out.solution
    check(sol, case, system)
    if not bool(out.ok):
        raise SimulationError(f"{case.name}: the loads are not finite (a load model returned NaN or inf); check "
                              "its inputs (e.g. a gust or a control schedule outside its table)")
    result = Result(ts, sol.states, *sol.accelerations, J, h, sol.gravity, coupling.name, name or case.name)
    res = residuals(system, result, out.nodal)
    control_names = case.control_names
    return CaseResult(result, out.nodal, out.stations, controls, res["elastic"], res["rigid"], out.load_factor,
                      () if stations is None else stations.names, control_names, coupling.loads_method, commands)
