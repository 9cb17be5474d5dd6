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
[s], `load_factor (C, T, 3)` (n_x, n_y, n_z at the c.g.), `status (C,)` (0
pending, 1 done, -1 failed), `parameters/<name> (C,)` user values describing
each case, `station_names`, `case_names`, `models/<i>` the models swept (one
per mass case, in the model file's layout, without cached DLM matrices;
`flexjax.load_model(path, "sweep/models/0")`) and `model_index (C,)` each
case's; attributes `coupling`, `loads_method`, `n_cases`, `signature` and
`identity` (the parts of the signature, as JSON: checked on resume).
`flexjax.SweepFile` reads it back; `<path>.progress.json` says how far a
running sweep has come.
"""

import contextlib
import hashlib
import json
import os
import pathlib
import time
from collections.abc import Callable, Sequence

import equinox as eqx
import h5py
import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm.auto import tqdm

from .._dynamics._case import case_system, lean, unlabelled
from .._dynamics._eom import AbstractCoupling, CouplingName, EOMSystem, get_coupling
from .._dynamics._inputs import check_inputs
from .._dynamics._integrator import AbstractIntegrator, Adaptive
from .._dynamics._resolution import check_all
from .._dynamics._simulate import output_times
from .._errors import InputError, SweepMismatchError
from .._files import atomic_path, check_space, identity_lock, open_for_writing, replaced_group, resolved, writer_lock
from .._model._io import write_model
from .._model._model import Model
from .._model._stations import Stations
from .._version import __version__
from ..loads._case_loads import case_loads
from ._engine import Spec, Stacked, digest, map_items


@eqx.filter_jit
def _run_chunk(leaves, spec: Spec, size, coupling, n_out, path):
    def one(item):
        system, stations, case = item
        out = case_loads(system, case, coupling, output_times(case, None, n_out), stations=stations, path=path,
                         keep_nodal=False)
        return out.solution.ts, out.stations, out.load_factor, out.ok

    return map_items(one, spec, leaves, size)


VALUE_TOLERANCE = 1e-9
"""Relative tolerance of the floating-point values in a sweep's identity
(`_fingerprint`): far above the last bits that XLA's thread count, the
number of devices or LAPACK's blocking change in derived arrays (mode
shapes, trims, fits: 1e-16 to 1e-12), far below any change of an input."""


def _digest(columns, index, treedef=None) -> dict:
    """The identity of stacked leaf columns: `exact`, a hash of the tree,
    each leaf's dtype and shape, each case's rows and every value that is
    not floating point; `values`, a fingerprint `[dot, scale]` of each
    floating-point column, compared to `VALUE_TOLERANCE` (`_same`)."""
    h = hashlib.blake2b(digest_size=16)
    if treedef is not None:
        h.update(str(treedef).encode())
    values = []
    for column, rows in zip(columns, index):
        if rows is not None:
            h.update(np.asarray(rows, np.int64).tobytes())
        a = np.asarray(column) if isinstance(column, jax.Array | np.ndarray | float | complex) else None
        if a is not None and np.issubdtype(a.dtype, np.inexact):
            h.update(f"{a.dtype}{a.shape}".encode())
            values.append(_fingerprint(a))
        else:
            h.update(digest(column))
    return {"exact": h.hexdigest(), "values": values}


def _fingerprint(a: np.ndarray) -> list[float]:
    """`[sum w_i x_i, sum |w_i x_i|]` of the values `x` (real and imaginary
    parts) with fixed weights `w_i = sin(i + 1)`: equal to round-off for
    equal values, and changed by a change of any value or of their order."""
    x = np.ascontiguousarray(a).reshape(-1)
    x = x.view(np.float64) if np.iscomplexobj(x) else x.astype(np.float64)
    w = np.sin(np.arange(1.0, x.size + 1.0))
    return [float(np.dot(w, x)), float(np.dot(np.abs(w), np.abs(x)))]


def _same(stored, now) -> bool:
    """Whether two identity parts agree: exactly where they are exact, to
    `VALUE_TOLERANCE` of their scale for floating-point values. A column
    whose values are round-off (scale below `VALUE_TOLERANCE` times the
    part's largest, e.g. terms that vanish by symmetry) need only stay
    round-off."""
    if not isinstance(now, dict):
        return stored == now
    if not isinstance(stored, dict) or stored.get("exact") != now["exact"] or \
            len(stored.get("values", ())) != len(now["values"]):
        return False
    pairs = list(zip(stored["values"], now["values"]))
    noise = VALUE_TOLERANCE * max((max(a[1], b[1]) for a, b in pairs), default=0.0)
    return all(abs(a[0] - b[0]) <= VALUE_TOLERANCE * max(a[1], b[1]) or max(a[1], b[1]) <= noise
               for a, b in pairs)


def _signature(identity: dict) -> str:
    """A hash of the identity's exact parts (what must match bit for bit)."""
    exact = {k: (v["exact"] if isinstance(v, dict) else v) for k, v in identity.items()}
    return hashlib.blake2b(json.dumps(exact, sort_keys=True).encode(), digest_size=16).hexdigest()


def _identity(stacked: Stacked, first, models, *, n_out, chunk, coupling, integrator) -> dict:
    """Everything that determines a sweep's results, part by part (so that a
    mismatch can be named): the systems, stations and cases (their stacked
    leaves and structure), the models, the output count, the chunking (the
    batch size of the compiled call), the coupling and loads method, the
    integrator, and the package version (the integration path follows
    from them)."""
    parts, start = {}, 0
    for name, tree in zip(("systems", "stations", "cases"), first):  # the first case's (system, stations, case)
        leaves, structure = jax.tree_util.tree_flatten(tree)
        end = start + len(leaves)
        parts[name] = _digest(stacked.columns[start:end], stacked.index[start:end], structure)
        start = end
    leaves = [leaf for m in models for leaf in jax.tree_util.tree_leaves(m)]
    parts["models"] = _digest(leaves, [None] * len(leaves), [jax.tree_util.tree_structure(m) for m in models])
    parts["output times"] = str(n_out)
    parts["chunking"] = str(chunk)
    parts["coupling"] = f"{coupling.name}/{coupling.loads_method}"
    parts["solver"] = integrator.describe()
    parts["flexjax version"] = __version__
    return parts


def _per_case(value, n: int, what: str) -> list:
    if value is None or not isinstance(value, (list, tuple)):
        return [value] * n
    if len(value) != n:
        raise ValueError(f"sweep: {len(value)} {what} for {n} cases; give one, or one per case")
    return list(value)


def sweep(
    cases: Sequence,
    path: str | os.PathLike,
    *,
    system: Model | EOMSystem | Sequence[EOMSystem] | None = None,
    stations: Stations | Sequence[Stations] | None = None,
    coupling: CouplingName | AbstractCoupling = "full",
    parameters: dict | None = None,
    chunk_size: int = 16,
    n_out: int = 101,
    integrator: AbstractIntegrator = Adaptive(rtol=1e-6, atol=1e-8, max_steps=20_000),
    progress: bool | Callable[[int, int], None] = True,
    devices=None,
    restart: bool = False,
) -> dict:
    """Run `cases` and stream their station loads to `path`.

    **Arguments:**

    - `cases`: a sequence of cases of one structure (e.g. `gust_encounter(...)`
      from the trims of several mass cases and conditions). A case flown from
      a trim flies on its own condition's model.
    - `path`: HDF5 file (group `/sweep`, see module docs; read it back with
      `flexjax.SweepFile`). If it holds an unfinished sweep of the same
      identity (a hash of everything that determines the results: systems,
      stations, stacked case leaves, models, output count, chunking,
      coupling, integrator, flexjax version), finished chunks
      are kept and the sweep resumes; a finished one is returned as it is.
      A sweep of another identity is refused (`SweepMismatchError`, naming
      what differs) unless `restart`. The file stays open for the whole run
      (another writer, or a reader holding it open, gets a clear error);
      progress is in `<path>.progress.json` (`flexjax.sweep_progress`).
    - `system`: for cases without a model of their own (free flights): the
      `Model` or `EOMSystem`, or one per case.
    - `stations`: monitoring stations, or one per case (default: each case's
      model's; one name list for all).
    - `coupling`: "full", "physical" (loads by the coupled force summation)
      or "none" (conventional).
    - `parameters`: `{name: (C,) values}` stored with the results.
    - `chunk_size`: cases per compiled call (bounds memory); rounded up to a
      multiple of the number of JAX devices, over which the case axis is
      sharded.
    - `integrator`: `flexjax.Adaptive(rtol, atol)` (default 1e-6, 1e-8,
      at most 20 000 steps) or `flexjax.FixedStep(dt)`. At a fixed step,
      cases that all last as long, with output times on the step grid,
      are integrated as a scan over the outputs (about half diffrax's
      compile time); others by diffrax's loop.
    - `progress`: a progress bar (tqdm), or a function `fn(done, total)`
      called after every chunk (to log, or to stop: an exception it raises
      ends the sweep with every finished chunk kept in the file).
    - `devices`: JAX devices to shard over (default: all).
    - `restart`: discard a sweep of another identity in `path` and start afresh.

    **Returns:** `{"path", "n_cases", "failed": [case indices], "pending",
    "seconds"}`. Failed cases (step limit, NaN) are marked -1 in `status` and
    left NaN.
    """
    n = len(cases)
    if n == 0:
        raise ValueError("sweep: no cases")
    if int(n_out) < 2:
        raise InputError(f"sweep: n_out = {n_out!r}: at least two output times (t = 0 and t_end); one keeps only "
                         "the trim, so its envelope would be the 1 g loads")
    check_all(cases, n_out, "sweep")
    for key, values in (parameters or {}).items():
        if np.ndim(values) != 1 or len(values) != n:
            raise InputError(f"sweep: parameters[{key!r}] has {np.shape(values)} values for {n} cases: give one "
                             "value per case")
    devices = list(jax.devices() if devices is None else devices)
    chunk = int(np.ceil(max(1, min(chunk_size, n)) / len(devices)) * len(devices))
    coupling = get_coupling(coupling)
    given_models = _per_case(system, n, "systems")
    given = [None if s is None else (s if isinstance(s, EOMSystem) else EOMSystem.from_model(s))
             for s in given_models]
    systems = [case_system(s, c) for s, c in zip(given, cases)]
    seen: set = set()  # arrays the cases share are checked once
    for s, c in zip(systems, cases):
        check_inputs(s, c, integrator=integrator, seen=seen)
    station_list = [s.stations if st is None else st for s, st in zip(systems, _per_case(stations, n, "stations"))]
    if any(st is None for st in station_list):
        raise ValueError("sweep: a case's model has no monitoring stations; pass stations=")
    if len({st.names for st in station_list}) != 1:
        raise ValueError("sweep: every case needs the same station names (stations=, or models with the same stations)")
    stations = station_list[0]
    trims: dict = {}  # each trim made lean once (a cache: the cases share their trims)
    triples = [(sy, st, unlabelled(lean(c, trims))) for sy, st, c in zip(systems, station_list, cases)]
    stacked = Stacked.of(triples, "case")
    models, model_index = _models(cases, given_models)
    integration = batch_path(cases, integrator, n_out)
    identity = _identity(stacked, triples[0], models, n_out=n_out, chunk=chunk, coupling=coupling,
                         integrator=integrator)
    sig = _signature(identity)
    mesh = Mesh(np.array(devices), ("case",))
    by_case, replicated = NamedSharding(mesh, PartitionSpec("case")), NamedSharding(mesh, PartitionSpec())
    writer = jax.process_index() == 0
    # Shared leaves (a condition's matrices, one system for all cases) go to every device once; a chunk
    # sends its cases' own leaves, gathered on the host, sharded over the devices.
    shared = [_global(x, replicated) if i is None else None for x, i in zip(stacked.columns, stacked.index)]

    with contextlib.ExitStack() as stack:
        f, status, differs = None, np.zeros(n, np.int8), ""
        if writer:
            stack.enter_context(writer_lock(path))
            existed = resolved(path).exists()
            need = 8.0 * n * int(n_out) * (6 * stations.n_stations + 4)  # allocated in full when made
            if existed:  # its other names (hard links) too, held until the file is closed
                stack.enter_context(identity_lock(path))
            else:  # a sweep whose file cannot fit does not start (nor leaves an empty file)
                check_space(path, need, f"a sweep of {n} cases")
            f = stack.enter_context(open_for_writing(path))  # open for the whole run: one writer
            if not existed:  # the new file exists now
                stack.enter_context(identity_lock(path))
            g = f.get("sweep")
            if g is not None and restart:
                del f["sweep"]
                g = None
            if g is None:
                if existed:
                    check_space(path, need, f"a sweep of {n} cases")
                g = _create(f, identity, sig, coupling, n, chunk, n_out, stations, cases, parameters, models,
                            model_index)
            else:
                differs = _differences(g, identity)
                if not differs:  # resumed: the names and parameters as given now
                    _describe(g, cases, parameters)
            if not differs:
                status = g["status"][()]
        if jax.process_count() > 1:
            flag, status = multihost_utils.broadcast_one_to_all((np.int8(bool(differs)), status))
            differs, status = (differs or "its cases") if flag else "", np.array(status, np.int8)
        if differs:
            raise SweepMismatchError(
                f"{path}: /sweep holds a different sweep ({differs} differ); resuming would mix its results "
                "with these. Use another file, or start afresh with restart=True (flexjax gust-sweep / "
                "campaign: --restart)")
        return _run(f, path, stacked, shared, status, chunk, n, coupling, n_out, integration, by_case,
                    progress, writer)


def batch_path(cases, integrator: AbstractIntegrator, n_out: int):
    """How a sweep of `cases` with `n_out` outputs each integrates
    (`AbstractIntegrator.path` of the job "batch")."""
    durations = [float(c.t_end) for c in cases]
    return integrator.path(durations, [np.linspace(0.0, t, n_out) for t in sorted(set(durations))], "batch")


def _models(cases, given) -> tuple[list, np.ndarray]:
    """The distinct models the cases fly on (a trim's model, else the one
    given), without their cached DLM matrices, and each case's index into
    them (-1 for a case flown on an `EOMSystem` alone)."""
    models, index, where = [], [], {}
    for case, model in zip(cases, given):
        trim = getattr(case, "trim", None)
        model = trim.condition.model if trim is not None and trim.condition.model is not None else model
        if not isinstance(model, Model):
            index.append(-1)
            continue
        # One model by its arrays, not by the object: `eqx.tree_at` on a case (a padded schedule, a
        # controller) rebuilds every node of it, the model's too, and keeps the arrays. By object the
        # slice campaign stored its 6 models 504 times (340 MB, 4 s to write).
        leaves, tree = jax.tree_util.tree_flatten(model)
        key = (tree, tuple(id(leaf) for leaf in leaves))
        if key not in where:
            where[key] = len(models)
            models.append(model if model.aero is None else eqx.tree_at(lambda m: m.aero.aic, model, ()))
        index.append(where[key])
    return models, np.array(index, np.int64)


def _differences(g: h5py.Group, identity: dict) -> str:
    """The parts of the identity in which the file's sweep differs, in words."""
    stored = json.loads(g.attrs["identity"]) if "identity" in g.attrs else None
    if stored is None:
        return "its signature, from an earlier flexjax,"
    return ", ".join(k for k in identity if not _same(stored.get(k), identity[k]))


def _create(f: h5py.File, identity, sig, coupling, n, chunk, n_out, stations, cases, parameters, models,
            model_index) -> h5py.Group:
    """The `/sweep` group of a new sweep: datasets allocated in full at
    once, so that a chunk's write changes data only, never the file's
    structure (a sweep killed between chunks leaves a file as of its last
    flush). Built complete under a temporary name and then linked in
    (`replaced_group`): a failure while it is made (a full disk, a bad
    value) leaves no half-made `/sweep` that a rerun would resume."""
    with replaced_group(f, "sweep") as g:
        _fill(g, identity, sig, coupling, n, chunk, n_out, stations, cases, parameters, models, model_index)
    f.flush()
    return f["sweep"]


def _fill(g: h5py.Group, identity, sig, coupling, n, chunk, n_out, stations, cases, parameters, models,
          model_index) -> None:
    g.attrs.update(signature=sig, identity=json.dumps(identity, sort_keys=True), coupling=coupling.name,
                   loads_method=coupling.loads_method, n_cases=n, chunk_size=chunk)
    early = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    early.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    rows = min(chunk, n)
    for name, shape, fill, dtype in (("station_loads", (n, n_out, stations.n_stations, 6), np.nan, "f8"),
                                     ("time", (n, n_out), np.nan, "f8"), ("load_factor", (n, n_out, 3), np.nan, "f8"),
                                     ("status", (n,), 0, "i1")):
        g.create_dataset(name, shape, dtype=dtype, fillvalue=fill, chunks=(rows,) + shape[1:], dcpl=early.copy())
    g.create_dataset("station_names", data=list(stations.names), dtype=h5py.string_dtype())
    _describe(g, cases, parameters or {})
    g["model_index"] = model_index
    for i, model in enumerate(models):
        write_model(g.create_group(f"models/{i}"), model)


def _describe(g: h5py.Group, cases, parameters) -> None:
    """Write the case names and parameters (`None`: keep the stored ones).
    They describe the cases and are not part of a sweep's identity, so a
    resumed sweep's corrected labels or parameters replace the stored ones
    instead of being dropped."""
    for name in ("case_names",) + (() if parameters is None else ("parameters",)):
        if name in g:
            del g[name]
    g.create_dataset("case_names", data=[c.name for c in cases], dtype=h5py.string_dtype())
    if parameters is not None:
        p = g.create_group("parameters")
        for key, values in parameters.items():
            p[key] = np.asarray(values)


def _run(f, path, stacked, shared, status, chunk, n, coupling, n_out, integration, by_case, progress,
         writer) -> dict:
    """Fly the pending chunks, writing each into the open file `f` (process 0)."""
    starts = [s for s in range(0, n, chunk) if (status[s:s + chunk] == 0).any()]
    done = n - sum(min(chunk, n - s) for s in starts)
    bar = None
    if progress is True and writer:
        bar = tqdm(total=n, initial=done, unit="case", desc="sweep")
    t0 = time.perf_counter()
    report = _Progress(path, n, writer)
    report.write(status, 0.0, "running")
    if writer and starts and "envelope" in f:  # an envelope of fewer results no longer holds
        del f["envelope"]
    state = "stopped"
    try:
        for start in starts:
            idx = np.minimum(np.arange(start, start + chunk), n - 1)  # pad the last chunk
            own = stacked.gather(idx)
            leaves = [s if a is None else _global(x, by_case) for s, x, a in zip(shared, own, stacked.spec.axes)]
            ts, S, nz, ok = _run_chunk(leaves, stacked.spec, chunk, coupling, n_out, integration)
            ts, S, nz, ok = _to_host((ts, S, nz, ok))
            m = min(chunk, n - start)
            ts, S, nz, ok = ts[:m], S[:m], nz[:m], ok[:m]
            status[start:start + m] = np.where(ok, 1, -1)
            if writer:
                g = f["sweep"]
                g["station_loads"][start:start + m] = np.where(ok[:, None, None, None], S, np.nan)
                g["time"][start:start + m] = ts
                g["load_factor"][start:start + m] = np.where(ok[:, None, None], nz, np.nan)
                g["status"][start:start + m] = status[start:start + m]
                f.flush()  # each chunk on disk before the next: an interrupted sweep keeps it
            report.write(status, time.perf_counter() - t0, "running")
            done += m
            if bar is not None:
                bar.update(m)
            elif callable(progress):
                progress(done, n)
        state = "finished"
    finally:
        if bar is not None:
            bar.close()
        report.write(status, time.perf_counter() - t0, state)
    return {"path": str(path), "n_cases": n, "failed": np.flatnonzero(status == -1).tolist(),
            "pending": int((status == 0).sum()), "seconds": time.perf_counter() - t0}


class _Progress:
    """The progress file beside a sweep file (`<path>.progress.json`),
    replaced whole after each chunk, so that another process can watch a
    running sweep (`sweep_progress`) while the sweep holds the HDF5 file."""

    def __init__(self, path, n: int, writer: bool):
        self.path, self.n, self.writer = progress_path(path), n, writer

    def write(self, status: np.ndarray, seconds: float, state: str) -> None:
        if not self.writer:
            return
        data = {"state": state, "n_cases": self.n, "done": int((status == 1).sum()),
                "failed": int((status == -1).sum()), "pending": int((status == 0).sum()),
                "seconds": round(seconds, 3), "process": os.getpid(), "updated": time.time()}
        with atomic_path(self.path) as tmp:
            tmp.write_text(json.dumps(data))


def progress_path(path) -> pathlib.Path:
    """`<file>.progress.json` beside the file `path` names (a link resolved)."""
    path = resolved(path)
    return path.with_name(path.name + ".progress.json")


def sweep_progress(path: str | os.PathLike) -> dict:
    """How far the sweep writing `path` has come: `{"state": "running" |
    "finished" | "stopped", "n_cases", "done", "failed", "pending",
    "seconds", "process", "updated"}` from its progress file, which a
    running sweep replaces after every chunk. Safe to call while the sweep
    runs (the HDF5 file itself is open for writing then)."""
    file = progress_path(path)
    if not file.exists():
        raise FileNotFoundError(f"{file}: no progress file; {path} has not been swept by this flexjax")
    return json.loads(file.read_text())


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
