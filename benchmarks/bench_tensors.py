"""Coupling-tensor build time and J/h evaluation time, modal vs physical form.

Run: python benchmarks/bench_tensors.py [--out benchmarks/results/bench_tensors.json]

Models: the embedded generic transport (59 grids) and a synthetic model of
2000 grids (random mass data and mode shapes, the size of a condensed FE
model), each with n = 10, 30, 100 modes. Evaluation times are per state, from
a jit-compiled `vmap` over 256 random states (so dispatch overhead is
amortised), medians of repeated calls; compile time is reported apart.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from _common import write_result

import flexjax


def timed(fn, *args, repeat=50):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        runs.append(time.perf_counter() - t0)
    return compile_s, float(np.median(runs))


BATCH = 256


def synthetic(n_grids, n_modes):
    rng = np.random.default_rng(1)
    a = rng.normal(size=(n_grids, 3, 3))
    structure = flexjax.Structure(
        jnp.arange(n_grids), jnp.asarray(rng.normal(scale=10.0, size=(n_grids, 3))),
        jnp.asarray(rng.uniform(10, 100, n_grids)), jnp.asarray(rng.normal(scale=0.3, size=(n_grids, 3))),
        jnp.asarray(np.einsum("nij,nkj->nik", a, a) + np.eye(3)),
    )
    modes = flexjax.Modes(
        jnp.asarray(rng.normal(scale=1e-3, size=(n_grids, 6, n_modes))),
        jnp.linspace(1.0, 20.0, n_modes), jnp.full(n_modes, 0.02),
    )
    return flexjax.Model(structure, modes, None, name=f"synthetic{n_grids}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/bench_tensors.json")
    args = parser.parse_args()
    rows = []
    for n_grids, n in [(59, 10), (59, 30), (59, 100), (2000, 10), (2000, 30), (2000, 100)]:
        model = flexjax.models.generic_transport(n_modes=n) if n_grids == 59 else synthetic(n_grids, n)
        build = jax.jit(flexjax.coupling_tensors)
        build_compile, build_s = timed(build, model, repeat=10)
        tensors = build(model)
        rng = np.random.default_rng(0)
        eta, eta_dot = (jnp.asarray(rng.normal(size=(BATCH, n))) for _ in range(2))
        row = {"n_modes": n, "n_grids": model.n_grids, "build_s": build_s, "build_compile_s": build_compile}
        for form, source in (("modal", tensors), ("physical", model)):
            J = jax.jit(jax.vmap(lambda s, e, form=form: flexjax.inertia_tensor(s, e, form=form), (None, 0)))
            h = jax.jit(jax.vmap(lambda s, e, ed, form=form: flexjax.h_term(s, e, ed, form=form), (None, 0, 0)))
            row[f"J_{form}_s"] = timed(J, source, eta)[1] / BATCH
            row[f"h_{form}_s"] = timed(h, source, eta, eta_dot)[1] / BATCH
        rows.append(row)
        print(
            f"N={n_grids:5d} n={n:4d}  build {build_s * 1e3:8.3f} ms (compile {build_compile:5.2f} s)  "
            f"J modal {row['J_modal_s'] * 1e6:8.1f} us  physical {row['J_physical_s'] * 1e6:8.1f} us  "
            f"h modal {row['h_modal_s'] * 1e6:8.1f} us  physical {row['h_physical_s'] * 1e6:8.1f} us"
        )
    write_result(args.out, "bench_tensors", {"results": rows})


if __name__ == "__main__":
    main()
