"""One run of a gust sweep of the coarse transport (run by test_sweep under
`taskset`, so that XLA's thread count differs between runs): `python
core_count_sweep.py PATH [--interrupt] [--unsteady]` stops after the first
chunk with --interrupt, else runs to the end and prints the result;
--unsteady flies the gusts with a nodal RFA (`fit_model_rfa`)."""

import json
import sys

import flexjax


class Interrupt(Exception):
    pass


def stop(done, total):
    raise Interrupt


if __name__ == "__main__":
    path, interrupt, unsteady = sys.argv[1], "--interrupt" in sys.argv[2:], "--unsteady" in sys.argv[2:]
    model = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=8)
    condition = flexjax.FlightCondition(model, 0.6, 3000.0)
    trim = flexjax.trim(condition)
    rfa = flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True, n_poles=4) if unsteady else None
    cases = [flexjax.cases.gust_encounter(trim, gradient_m=H, duration=0.6, label="gust", rfa=rfa)
             for H in (20.0, 50.0, 90.0, 107.0)]
    try:
        out = flexjax.sweep(cases, path, chunk_size=2, n_out=13, integrator=flexjax.FixedStep(5e-3),
                            progress=stop if interrupt else False)
    except Interrupt:
        print(json.dumps({"interrupted": True}))
    else:
        print(json.dumps({"pending": out["pending"], "failed": out["failed"]}))
