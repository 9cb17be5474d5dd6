"""Shared helpers of the benchmark scripts: timing inside a compiled loop and
the JSON record (machine, JAX version and devices beside the figures)."""

import argparse
import json
import os
import pathlib
import platform
import time

import jax
import numpy as np

import flexjax

# One JAX device per core (as the command line does): sweeps shard their cases over all of them; single
# cases run on one device as before.
flexjax.use_cpu_cores()


def per_evaluation(vf_args, y0, loop: int = 2000, repeat: int = 5) -> tuple[float, float]:
    """Seconds per vector-field evaluation in a compiled loop of `loop`
    evaluations on changing states (call overhead excluded, as inside the
    integrator), and the loop's compile time."""

    def body(i, y):
        dy = flexjax.vector_field(1e-3 * i, y, vf_args)
        return jax.tree_util.tree_map(lambda a, b: a + 1e-9 * b, y, dy)

    run = jax.jit(lambda y: jax.lax.fori_loop(0, loop, body, y))
    t0 = time.perf_counter()
    jax.block_until_ready(run(y0))
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(run(y0))
        runs.append((time.perf_counter() - t0) / loop)
    return float(np.median(runs)), compile_s


def evaluation_cost(vf_args, y0) -> dict[str, float]:
    """XLA's cost analysis of one compiled vector-field evaluation: `flops`
    and `bytes` accessed. Deterministic, unlike a timing on a shared
    machine, so that a change of formulation can be compared exactly."""
    compiled = jax.jit(lambda y, a: flexjax.vector_field(0.1, y, a)).lower(y0, vf_args).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    return {"flops": float(cost.get("flops", float("nan"))), "bytes": float(cost.get("bytes accessed", float("nan")))}


def mesh_arguments(doc: str, name: str):
    """The command line of a benchmark on the transport: `--out` (default
    `benchmarks/results/<name>.json`) and `--coarse`; `(args, mesh)`."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--out", default=f"benchmarks/results/{name}.json")
    parser.add_argument("--coarse", action="store_true", help="the coarse panel mesh")
    args = parser.parse_args()
    return args, "coarse" if args.coarse else "default"


def _cpu_model() -> str:
    """The CPU's model name (Linux), else the platform's processor string."""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def write_result(path, benchmark: str, payload: dict) -> None:
    """Write the record `path` (JSON, tracked in `benchmarks/results/`):
    the figures with the machine, its load, the versions and the date, so
    that `docs/performance.md` (`python docs/generate.py`) can say what ran
    where."""
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.machine(), "processor": _cpu_model(), "cores": os.cpu_count(),
            "load_1min": round(os.getloadavg()[0], 2), "python": platform.python_version(), "jax": jax.__version__,
            "numpy": np.__version__, "flexjax": flexjax.__version__, "devices": [str(d) for d in jax.devices()],
            "date": time.strftime("%Y-%m-%d")}
    out.write_text(json.dumps({"benchmark": benchmark, "meta": meta, **payload}, indent=2))
    print(f"written {out}")
