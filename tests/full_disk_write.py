"""A sweep's envelope written under a file size limit just above the
sweep file's size (as a full disk would stop it), then the writes that
follow in the same process (run by test_bad_inputs in a process of its own,
so that HDF5's state after the failed write stays out of the test
workers): `python full_disk_write.py FOLDER` prints what each step gave, as
JSON."""

import json
import os
import resource
import signal
import sys

import flexjax

if __name__ == "__main__":
    os.chdir(sys.argv[1])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, as on a full disk
    model = flexjax.models.transport_aircraft(n_modes=4, aero_mesh="coarse").model("mtow", "mid")
    trim = flexjax.trim(flexjax.FlightCondition(model, 0.5, 0.0))
    cases = [flexjax.cases.gust_encounter(trim, gradient_m=H, duration=0.3, label=f"H{H:g}") for H in (20.0, 40.0)]
    flexjax.sweep(cases, "s.h5", n_out=7, integrator=flexjax.FixedStep(5e-3), progress=False)
    data = flexjax.SweepFile.read("s.h5")
    out = {}
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (os.path.getsize("s.h5") + 2000, hard))
    try:
        data.write_envelope()
        out["full"] = "written"
    except flexjax.FileConflictError as error:
        out["full"] = str(error)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    flexjax.save_model(model, "model.h5")
    out["model"] = flexjax.load_model("model.h5").n_modes
    out["results"] = bool(flexjax.SweepFile.read("s.h5").valid.all())
    try:
        data.write_envelope()
        out["again"] = "written"
    except flexjax.FileConflictError as error:
        out["again"] = str(error)
    print(json.dumps(out), flush=True)
    # HDF5 keeps the datasets the failed write made (unnamed, unreachable) and may crash closing them at
    # interpreter exit: a state of its C library that flexjax cannot reach (docs/reliability.md). What this
    # script checks is the process's life before that.
    os._exit(0)
