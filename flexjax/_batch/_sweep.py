"""Batch sweeps of load cases: one compiled function per model, `vmap` over a
chunk of cases, the case axis sharded over all JAX devices, results streamed
to HDF5 chunk by chunk (an interrupted sweep keeps every finished chunk and
resumes where it stopped).

Several hosts: start every process with `jax.distributed.initialize(...)` and
call `sweep` with the same arguments on each. The case axis is then sharded
over the devices of all processes (each process builds only its own shards,
with `jax.make_array_from_callback`), the chunk results are gathered with
`process_allgather`, and only process 0 touches the HDF5 file; the others
learn its resume state by broadcast. `path` need only exist on process 0.

Cases in one sweep must have the same structure (same kind of case and load
model; same static fields): they differ only in their numbers, e.g. gust
gradient, direction, velocity, trim state. Their leaves are stacked along a
new leading case axis.

File layout (`/sweep`): `station_loads (C, T, S, 6)` [N, N m], `time (C, T)`
[s], `status (C,)` (0 pending, 1 done, -1 failed), `parameters/<name> (C,)`
user values describing each case, `station_names`; attributes `coupling`,
`loads_method`, `n_cases`, `signature` (checked on resume).
"""

import dataclasses
import hashlib
import os
import time
from collections.abc import Sequence

import diffrax
import equinox as eqx
import h5py
import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._dynamics._eom import EOMSystem, get_coupling, vector_field
from .._dynamics._simulate import prepare, stepping
from ..loads._recovery import force_summation
from .._model._stations import Stations


def stack_cases(cases: Sequence):
    """Stack cases of one structure along a leading case axis.

    Leaves shared by every case (the same array object, e.g. the aerodynamic
    matrices) stay unbatched. **Returns:** `(leaves, treedef, axes)`, with
    `axes[i]` 0 for a stacked leaf and `None` for a shared one.
    """
    def relabel(c, label):
        if isinstance(c, tuple):
            return tuple(relabel(x, label) for x in c)
        return dataclasses.replace(c, label=label) if getattr(c, "label", label) != label else c

    first = cases[0][-1] if isinstance(cases[0], tuple) else cases[0]
    label = getattr(first, "label", None)
    if label is not None:
        cases = [relabel(c, label) for c in cases]
    flat = [jax.tree_util.tree_flatten(c) for c in cases]
    leaves0, tree0 = flat[0]
    for i, (_, tree) in enumerate(flat[1:], 1):
        if tree != tree0:
            raise ValueError(f"sweep: case {i} has a different structure from case 0 (kind, load model or static fields)")
    leaves, axes = [], []
    for j, x0 in enumerate(leaves0):
        column = [leaves[j] for leaves, _ in flat]
        if all(x is x0 for x in column):
            leaves.append(x0)
            axes.append(None)
        else:
            leaves.append(jnp.stack([jnp.asarray(x) for x in column]))
            axes.append(0)
    return leaves, tree0, tuple(axes)


def case_station_loads(system: EOMSystem, stations: Stations, case, coupling, *, n_out: int, solver,
                       controller, dt0, max_steps: int, method: str = "fsm",
                       adjoint: diffrax.AbstractAdjoint | None = None):
    """One case's station loads, traceable (no Python control flow on values).

    **Returns:** `(t (T,), station_loads (T, S, 6), ok)`, `ok` false if the
    solver failed or a load is not finite. `adjoint`: diffrax's; the default
    checkpointed reverse mode (None), `diffrax.ForwardMode()` for `jax.jvp`.
    """
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    loads = case.loads
    args, y0, t1 = prepare(system, case, coupling, loads)
    ts = jnp.linspace(0.0, t1, n_out)
    sol = diffrax.diffeqsolve(diffrax.ODETerm(vector_field), solver, 0.0, t1, dt0, y0, args=args,
                              saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
                              max_steps=max_steps, throw=False, adjoint=adjoint)
    ys = sol.ys
    dys = jax.vmap(lambda t, y: vector_field(t, y, args))(ts, ys)
    acc = (dys.V, dys.Omega, dys.eta_dot)
    ext = jax.vmap(lambda t, y, *a: loads.nodal(t, y, system, a))(ts, ys, *acc)
    L = force_summation(system, ys, acc, ext, args.gravity, coupled=method == "fsm")
    S = stations.history(system.grid_position, L)
    ok = (sol.result == diffrax.RESULTS.successful) & jnp.all(jnp.isfinite(S))
    return ts, S, ok


@eqx.filter_jit
def _run_chunk(leaves, treedef, axes, size, coupling, n_out, solver, controller, dt0, max_steps, method):
    def one(*case_leaves):
        system, stations, case = jax.tree_util.tree_unflatten(treedef, case_leaves)
        return case_station_loads(system, stations, case, coupling, n_out=n_out, solver=solver,
                                  controller=controller, dt0=dt0, max_steps=max_steps, method=method)

    return jax.vmap(one, in_axes=axes, axis_size=size)(*leaves)


def _signature(n_cases, chunk, n_out, stations, coupling, method) -> str:
    text = f"{n_cases}|{chunk}|{n_out}|{stations.names}|{coupling}|{method}"
    return hashlib.sha1(text.encode()).hexdigest()


def sweep(
    system: EOMSystem | Sequence[EOMSystem],
    cases: Sequence,
    stations: Stations | Sequence[Stations],
    path: str | os.PathLike,
    *,
    coupling: str = "full",
    parameters: dict | None = None,
    chunk_size: int = 16,
    n_out: int = 101,
    dt: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 20_000,
    progress: bool = True,
    devices=None,
    stop_after_chunks: int | None = None,
) -> dict:
    """Run `cases` on one model and stream station loads to `path`.

    **Arguments:**

    - `system`: the model's `EOMSystem`, or one per case (mass cases: models
      of the same size, each with its own modes, swept together); `cases`: a
      sequence of cases of one structure (e.g. `gust_encounter(...)`, each
      with the trim and aerodynamics of its own mass case); `stations`, or
      one per case (each mass case's model has its origin at its own c.g.).
    - `path`: HDF5 file (group `/sweep`, see module docs). If it holds an
      unfinished sweep with the same signature, finished chunks are kept and
      the sweep resumes; a finished one is returned as it is.
    - `coupling`: "full" (loads by the coupled FSM) or "none" (conventional).
    - `parameters`: `{name: (C,) values}` stored with the results.
    - `chunk_size`: cases per compiled call (bounds memory); rounded up to a
      multiple of the number of JAX devices, over which the case axis is
      sharded.
    - `dt`: fixed step [s] instead of adaptive (rtol, atol).
    - `devices`: JAX devices to shard over (default: all).
    - `stop_after_chunks`: stop early (for tests of interruption).

    **Returns:** `{"path", "n_cases", "failed": [case indices], "seconds"}`.
    Failed cases (step limit, NaN) are marked -1 in `status` and left NaN.
    """
    n = len(cases)
    devices = list(jax.devices() if devices is None else devices)
    chunk = int(np.ceil(max(1, min(chunk_size, n)) / len(devices)) * len(devices))
    method = "fsm" if coupling == "full" else "conventional"
    systems = [system] * n if isinstance(system, EOMSystem) else list(system)
    if len(systems) != n:
        raise ValueError(f"sweep: {len(systems)} systems for {n} cases")
    station_list = [stations] * n if isinstance(stations, Stations) else list(stations)
    if len(station_list) != n or len({st.names for st in station_list}) != 1:
        raise ValueError("sweep: give one Stations, or one per case with the same station names")
    stations = station_list[0]
    leaves, treedef, axes = stack_cases([(sy, st, c) for sy, st, c in zip(systems, station_list, cases)])
    n_stations = stations.n_stations
    sig = _signature(n, chunk, n_out, stations, coupling, method)
    solver = diffrax.Tsit5()
    controller, dt0 = stepping(dt, rtol, atol)
    mesh = Mesh(np.array(devices), ("case",))
    by_case, replicated = NamedSharding(mesh, PartitionSpec("case")), NamedSharding(mesh, PartitionSpec())
    coupling_module = get_coupling(coupling)
    writer = jax.process_index() == 0
    # Shared leaves (aerodynamic matrices, one system for all cases) go to every device once.
    leaves = [_global(x, replicated) if a is None else np.asarray(x) for x, a in zip(leaves, axes)]

    status = np.zeros(n, np.int8)
    other = False
    if writer:
        with h5py.File(path, "a") as f:
            g = f.get("sweep")
            other = g is not None and g.attrs.get("signature") != sig
            if g is None:
                g = f.create_group("sweep")
                g.attrs.update(signature=sig, coupling=coupling, loads_method=method, n_cases=n, chunk_size=chunk)
                g.create_dataset("station_loads", (n, n_out, n_stations, 6), dtype="f8", fillvalue=np.nan,
                                 chunks=(min(chunk, n), n_out, n_stations, 6))
                g.create_dataset("time", (n, n_out), dtype="f8", fillvalue=np.nan)
                g.create_dataset("status", (n,), dtype="i1", fillvalue=0)
                g.create_dataset("station_names", data=list(stations.names), dtype=h5py.string_dtype())
                p = g.create_group("parameters")
                for key, values in (parameters or {}).items():
                    p[key] = np.asarray(values)
            if not other:
                status = g["status"][()]
    if jax.process_count() > 1:
        other, status = multihost_utils.broadcast_one_to_all((np.int8(other), status))
        other, status = bool(other), np.array(status, np.int8)
    if other:
        raise ValueError(f"{path}: /sweep holds a different sweep (cases, chunking, stations or coupling); "
                         "use another file or delete the group")

    starts = [s for s in range(0, n, chunk) if (status[s:s + chunk] == 0).any()]
    bar = None
    if progress and writer:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, initial=n - sum(min(chunk, n - s) for s in starts), unit="case", desc="sweep")
    t0 = time.perf_counter()
    for k, start in enumerate(starts):
        if stop_after_chunks is not None and k >= stop_after_chunks:
            break
        idx = np.minimum(np.arange(start, start + chunk), n - 1)  # pad the last chunk
        part = [x if a is None else _global(x[idx], by_case) for x, a in zip(leaves, axes)]
        ts, S, ok = _run_chunk(part, treedef, axes, chunk, coupling_module, n_out, solver,
                               controller, dt0, max_steps, method)
        ts, S, ok = _to_host((ts, S, ok))
        m = min(chunk, n - start)
        ts, S, ok = ts[:m], S[:m], ok[:m]
        status[start:start + m] = np.where(ok, 1, -1)
        if writer:
            with h5py.File(path, "a") as f:  # one write per chunk, closed at once: safe on interruption
                g = f["sweep"]
                g["station_loads"][start:start + m] = np.where(ok[:, None, None, None], S, np.nan)
                g["time"][start:start + m] = ts
                g["status"][start:start + m] = status[start:start + m]
        if bar is not None:
            bar.update(m)
    if bar is not None:
        bar.close()
    return {"path": str(path), "n_cases": n, "failed": np.flatnonzero(status == -1).tolist(),
            "pending": int((status == 0).sum()), "seconds": time.perf_counter() - t0}


def _global(x, sharding: NamedSharding):
    """`x` as a global array with `sharding`; each process fills only its own devices."""
    if not isinstance(x, (jax.Array, np.ndarray)):
        return x
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])


def _to_host(tree):
    """Numpy copies of (possibly multi-process) sharded results, on every process."""
    if jax.process_count() > 1:
        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.tree.map(np.asarray, tree)


def envelope(station_loads: np.ndarray, time: np.ndarray, station_names, valid=None) -> dict:
    """Envelope of station loads `(C, T, S, 6)` over all cases and times.

    **Returns:** per station and component, for "max" and "min": `value (S, 6)`,
    `case (S, 6)`, `time (S, 6)` [s] and the `correlated (S, 6, 6)` loads of all
    six components at that instant (the critical one on the diagonal).
    """
    S = np.asarray(station_loads, float)
    if valid is not None:
        S = np.where(np.asarray(valid, bool)[:, None, None, None], S, np.nan)
    C, T, n_s, _ = S.shape
    flat = np.moveaxis(S, (0, 1), (2, 3)).reshape(n_s, 6, C * T)  # (S, 6, C*T)
    out = {"station_names": tuple(station_names)}
    for kind, pick in (("max", np.nanargmax), ("min", np.nanargmin)):
        arg = pick(flat, axis=2)  # (S, 6)
        case, t_idx = np.unravel_index(arg, (C, T))
        s_idx = np.arange(n_s)[:, None]
        out[kind] = {
            "value": flat[s_idx, np.arange(6)[None, :], arg],
            "case": case,
            "time": np.asarray(time)[case, t_idx],
            "correlated": S[case, t_idx, s_idx, :],
        }
    return out
