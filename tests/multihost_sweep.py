"""One process of a two-process `flexjax.sweep` on localhost (run by test_sweep).

Usage: python multihost_sweep.py PORT PROCESS_ID PATH
Each process has one CPU device; the case axis spans both. The sweep is
interrupted after one chunk and resumed, as a batch job would be. Only
process 0 writes PATH.
"""

import sys

import jax

SWEEP = dict(chunk_size=2, n_out=11, progress=False)
DT = 5e-3  # the fixed step [s]: flexjax.FixedStep(DT), made once flexjax is imported


def free_flights(n_modes=6):
    """Four free flights of the coarse transport with different initial rates."""
    import flexjax

    model = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=n_modes)
    eta = [0.0] * n_modes
    cases = [flexjax.cases.FreeFlight([200.0, 0.0, 0.0], [0.0, 0.02 * k, 0.05 - 0.01 * k], eta,
                                      [0.05 * (k + 1)] + eta[1:], 0.5)
             for k in range(4)]
    return model, cases


class Interrupt(Exception):
    pass


def stop(done, total):
    raise Interrupt


if __name__ == "__main__":
    port, pid, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    # Before flexjax is imported: it creates arrays, which starts the backend.
    jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=2, process_id=pid,
                               local_device_ids=[0])
    import flexjax

    assert jax.process_count() == 2 and len(jax.devices()) == 2 and len(jax.local_devices()) == 1
    model, cases = free_flights()
    try:  # interrupted after the first chunk, as a killed batch job would be
        flexjax.sweep(cases, path, system=model, integrator=flexjax.FixedStep(DT), **{**SWEEP, "progress": stop})
    except Interrupt:
        pass
    out = flexjax.sweep(cases, path, system=model, integrator=flexjax.FixedStep(DT), **SWEEP)
    assert out["pending"] == 0 and out["failed"] == [], out
    print(f"process {pid}: done")
