"""Batch sweeps: equal to single runs, resumable, sharded, and the envelope."""

import os
import pathlib
import re
import shutil
import socket
import subprocess
import sys

import equinox as eqx
import h5py
import jax
import numpy as np
import pytest

import flexjax

DT = 4e-3


@pytest.fixture(scope="module")
def gusts(coarse_trim):
    return [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, lateral=lat, duration=1.2, label="gust")
            for H in (9.0, 40.0, 107.0) for lat in (False, True)]


def run(cases, path, **kwargs):
    out = flexjax.sweep(cases, path, chunk_size=2, n_out=61, integrator=flexjax.FixedStep(DT),
                        **{"progress": False, **kwargs})
    with h5py.File(path) as f:
        return out, {k: f[f"sweep/{k}"][()] for k in ("station_loads", "time", "status")}


def test_swept_case_equals_its_single_run(gusts, tmp_path):
    out, data = run(gusts, tmp_path / "s.h5")
    assert out["failed"] == [] and (data["status"] == 1).all()
    for i in (0, 3, 5):
        single = flexjax.run_case(gusts[i], n_out=61, integrator=flexjax.FixedStep(DT))
        S = np.asarray(single.station_loads)
        np.testing.assert_allclose(data["station_loads"][i], S, rtol=1e-9, atol=1e-9 * np.abs(S).max())
        np.testing.assert_allclose(data["time"][i], single.t, rtol=1e-14)
    read = flexjax.SweepFile.read(tmp_path / "s.h5")
    assert read.station_names == gusts[0].trim.condition.model.stations.names
    assert read.coupling == "full" and read.loads_method == "fsm" and read.valid.all()


def test_cases_of_two_durations_sweep_by_diffrax_loop_and_equal_their_single_runs(gusts, coarse_trim, tmp_path):
    """Cases that all last as long, with outputs on the step grid, are
    swept as a scan over the outputs (`GridSteps`); cases of another
    duration in the same sweep, or output times off the grid, take
    diffrax's loop, whose loads equal the single runs' too."""
    from flexjax._batch._sweep import batch_path
    from flexjax._dynamics._integrator import _Grid

    def grid(cases, n_out, integrator=flexjax.FixedStep(DT, max_steps=20_000)):
        path = batch_path(cases, integrator, n_out)
        return path.steps if isinstance(path, _Grid) else None

    assert grid(gusts, 31).per_output == 10
    short = flexjax.cases.gust_encounter(coarse_trim, gradient_m=40.0, duration=0.6, label="gust")
    mixed = [gusts[1], short]
    assert grid(mixed, 31) is None
    assert grid(gusts, 29) is None  # 1.2 s / 28 is no whole number of steps
    assert grid(gusts, 31, flexjax.Adaptive()) is None and grid(gusts, 31, flexjax.FixedStep(DT, max_steps=100)) is None
    out, data = run(mixed, tmp_path / "mixed.h5")
    assert out["failed"] == []
    for i, case in enumerate(mixed):
        S = np.asarray(flexjax.run_case(case, n_out=61, integrator=flexjax.FixedStep(DT)).station_loads)
        np.testing.assert_allclose(data["station_loads"][i], S, rtol=1e-9, atol=1e-9 * np.abs(S).max())


class Interrupt(Exception):
    pass


def stop_after_first_chunk(done, total):
    raise Interrupt  # as a user's Ctrl-C or a killed job would, after the first chunk was written


def test_interrupted_sweep_resumes_to_the_same_file(gusts, tmp_path):
    _, whole = run(gusts, tmp_path / "whole.h5")
    with pytest.raises(Interrupt):
        run(gusts, tmp_path / "part.h5", progress=stop_after_first_chunk)
    partial = flexjax.SweepFile.read(tmp_path / "part.h5")
    assert (partial.status[:2] == 1).all() and (partial.status[2:] == 0).all()
    out, resumed = run(gusts, tmp_path / "part.h5")
    assert out["pending"] == 0
    for k in whole:
        np.testing.assert_array_equal(resumed[k], whole[k])


@pytest.mark.slow
def test_sharded_equals_unsharded(gusts, tmp_path):
    assert len(jax.devices()) == 2  # tests run with two CPU devices (conftest)
    _, sharded = run(gusts, tmp_path / "a.h5")
    _, single = run(gusts, tmp_path / "b.h5", devices=jax.devices()[:1])
    np.testing.assert_allclose(sharded["station_loads"], single["station_loads"], rtol=1e-12,
                               atol=1e-12 * np.abs(single["station_loads"]).max())


def test_resume_refuses_a_different_sweep(gusts, tmp_path):
    with pytest.raises(Interrupt):
        run(gusts, tmp_path / "s.h5", progress=stop_after_first_chunk)
    with pytest.raises(ValueError, match="different sweep"):
        flexjax.sweep(gusts, tmp_path / "s.h5", chunk_size=2, n_out=49, integrator=flexjax.FixedStep(DT),
                      progress=False)


# Issue 15, finding 1: a sweep file of other cases or settings was resumed
# or returned as it was. Each change is refused, naming what differs.
CHANGES = {
    "other gradients": (lambda g, tr: [flexjax.cases.gust_encounter(tr, gradient_m=H, lateral=lat, duration=1.2,
                                                                    label="gust")
                                       for H in (15.0, 50.0, 90.0) for lat in (False, True)], {}, "cases"),
    "other step": (lambda g, tr: g, {"integrator": flexjax.FixedStep(DT / 2)}, "solver"),
    "other output count": (lambda g, tr: g, {"n_out": 49}, "output times"),
    "other coupling": (lambda g, tr: g, {"coupling": "none"}, "coupling"),
}


@pytest.mark.parametrize("change", list(CHANGES))
def test_resume_refuses_other_cases_naming_what_differs(change, gusts, coarse_trim, tmp_path):
    with pytest.raises(Interrupt):
        run(gusts, tmp_path / "s.h5", progress=stop_after_first_chunk)
    build, settings, differs = CHANGES[change]
    with pytest.raises(flexjax.SweepMismatchError, match=rf"different sweep \({differs} differ\).*restart=True"):
        flexjax.sweep(build(gusts, coarse_trim), tmp_path / "s.h5", progress=False,
                      **{"chunk_size": 2, "n_out": 61, "integrator": flexjax.FixedStep(DT), **settings})
    partial = flexjax.SweepFile.read(tmp_path / "s.h5")  # left as it was
    assert (partial.status[:2] == 1).all() and (partial.status[2:] == 0).all()


def test_restart_replaces_a_finished_sweep_and_the_file_holds_its_model(gusts, coarse_trim, tmp_path):
    path = tmp_path / "s.h5"
    run(gusts[:2], path)
    other = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=1.2, label="gust") for H in (20.0, 70.0)]
    with pytest.raises(flexjax.SweepMismatchError, match="cases differ"):
        run(other, path)
    out, data = run(other, path, restart=True)
    assert out["pending"] == 0 and (data["status"] == 1).all()
    ref = np.asarray(flexjax.run_case(other[1], n_out=61, integrator=flexjax.FixedStep(DT)).station_loads)
    np.testing.assert_allclose(data["station_loads"][1], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    # The model swept is in the file, and loads as the one flown.
    stored = flexjax.SweepFile.read(path).model(0)
    model = coarse_trim.condition.model
    np.testing.assert_array_equal(np.asarray(stored.modes.shapes), np.asarray(model.modes.shapes))
    np.testing.assert_array_equal(np.asarray(stored.structure.mass), np.asarray(model.structure.mass))
    with h5py.File(path) as f:
        np.testing.assert_array_equal(f["sweep/model_index"][()], [0, 0])
    assert flexjax.sweep_progress(path)["state"] == "finished"


def test_cases_rebuilt_by_tree_at_share_their_stored_model(gusts, tmp_path):
    """`eqx.tree_at` on a case (the campaign pads schedules and sets a
    controller) rebuilds every node, its model's too: the sweep stored one
    model per case (the slice campaign's 6 models 504 times, 340 MB)."""
    rebuilt = [eqx.tree_at(lambda c: c.schedule.times, c, c.schedule.times + 0.0) for c in gusts[:2]]
    assert rebuilt[0].trim.condition.model is not gusts[0].trim.condition.model
    run(rebuilt + gusts[2:4], tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5") as f:
        assert list(f["sweep/models"]) == ["0"]
        np.testing.assert_array_equal(f["sweep/model_index"][()], [0, 0, 0, 0])


def test_progress_file_follows_an_interrupted_sweep(gusts, tmp_path):
    path = tmp_path / "s.h5"
    seen = []
    with pytest.raises(Interrupt):
        run(gusts, path, progress=lambda done, total: (seen.append(flexjax.sweep_progress(path)),
                                                       stop_after_first_chunk(done, total)))
    assert seen[0]["state"] == "running" and seen[0]["done"] == 2 and seen[0]["pending"] == 4
    assert flexjax.sweep_progress(path)["state"] == "stopped"


HOLD = """
import sys, time, h5py
sys.path.insert(0, {src!r})
if {lock}:
    from flexjax._files import writer_lock
    holder = writer_lock({path!r}); holder.__enter__()
else:
    f = h5py.File({path!r}, "r")
print("holding", flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize("holder", ["a reader", "another sweep"])
def test_a_held_file_is_refused_at_once_with_a_clear_error(holder, gusts, tmp_path):
    """Issue 15, finding 5: a notebook holding sweep.h5 open, or a second
    writer, failed with a raw BlockingIOError at the next chunk."""
    path = tmp_path / "s.h5"
    with pytest.raises(Interrupt):
        run(gusts, path, progress=stop_after_first_chunk)
    src = str(pathlib.Path(flexjax.__file__).parents[1])
    code = HOLD.format(src=src, lock=holder == "another sweep", path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "holding"
        message = "being written by process" if holder == "another sweep" else "open in another process"
        with pytest.raises(flexjax.FileConflictError, match=message):
            run(gusts, path)
    finally:
        proc.kill()
        proc.wait()
    out, _ = run(gusts, path)  # and resumes once the other process let go
    assert out["pending"] == 0


@pytest.mark.slow
@pytest.mark.long  # the physical coupling equals the full one in test_eom/test_coupling; the sweep path in the other sweep tests
def test_physical_coupling_sweeps_with_the_coupled_force_summation(coarse, gusts, tmp_path):
    """`coupling="physical"` solves the same equations as "full" by grid sums
    and owns the same (coupled) loads: identical station loads, and nodal
    loads that satisfy the identities."""
    out = flexjax.sweep(gusts[:2], tmp_path / "p.h5", coupling="physical", chunk_size=2, n_out=61,
                        integrator=flexjax.FixedStep(DT),
                        progress=False)
    assert out["failed"] == []
    physical = flexjax.SweepFile.read(tmp_path / "p.h5")
    assert physical.loads_method == "fsm"
    _, full = run(gusts[:2], tmp_path / "f.h5")
    np.testing.assert_allclose(physical.station_loads, full["station_loads"], rtol=1e-9,
                               atol=1e-9 * np.abs(full["station_loads"]).max())
    single = flexjax.run_case(gusts[0], coupling="physical", n_out=61, integrator=flexjax.FixedStep(DT))
    assert float(single.residual_elastic.max()) < 1e-8 and float(single.residual_rigid.max()) < 1e-8


def test_envelope_finds_a_planted_extreme():
    rng = np.random.default_rng(0)
    S = rng.normal(size=(7, 11, 4, 6))
    time = np.tile(np.linspace(0, 1, 11), (7, 1))
    S[4, 6, 2, 3] = 50.0  # station 2, Mx, case 4, t = 0.6
    S[1, 2, 0, 1] = -40.0  # station 0, Fy minimum, case 1, t = 0.2
    env = flexjax.envelope(S, time, ["a", "b", "c", "d"])
    assert env["max"]["value"][2, 3] == 50.0 and env["max"]["case"][2, 3] == 4
    assert env["max"]["time"][2, 3] == pytest.approx(0.6)
    np.testing.assert_array_equal(env["max"]["correlated"][2, 3], S[4, 6, 2])
    assert env["min"]["value"][0, 1] == -40.0 and env["min"]["case"][0, 1] == 1
    np.testing.assert_array_equal(env["min"]["correlated"][0, 1], S[1, 2, 0])
    # A failed case (invalid) is left out.
    env = flexjax.envelope(S, time, ["a", "b", "c", "d"], valid=np.arange(7) != 4)
    assert env["max"]["value"][2, 3] < 50.0


@pytest.mark.slow
def test_mass_cases_sweep_together(coarse, coarse_trim, tmp_path):
    """Two mass cases (full and light fuel) of one size, each with its own
    modes, trim and aerodynamics, in one sweep; each equals its own run."""
    light = flexjax.models.generic_transport(aero_mesh="coarse", n_modes=8, fuel_mass_kg=20_000.0)
    condition = flexjax.FlightCondition(light, 0.5, 0.0,
                                        extra_loads=flexjax.models.transport_aero_correction(light, 0.5))
    cases = [flexjax.cases.gust_encounter(tr, gradient_m=40.0, duration=1.2, label="gust")
             for tr in (coarse_trim, flexjax.trim(condition))]
    out = flexjax.sweep(cases, tmp_path / "m.h5", chunk_size=2, n_out=61, integrator=flexjax.FixedStep(DT),
                        progress=False)
    assert out["failed"] == []
    S = flexjax.SweepFile.read(tmp_path / "m.h5").station_loads
    for i, case in enumerate(cases):
        ref = np.asarray(flexjax.run_case(case, n_out=61, integrator=flexjax.FixedStep(DT)).station_loads)
        np.testing.assert_allclose(S[i], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
    root = coarse.stations.index("wing_right_00")
    assert not np.allclose(S[0, :, root], S[1, :, root])  # the mass cases differ


def test_single_case_sweep(gusts, tmp_path):
    out = flexjax.sweep(gusts[:1], tmp_path / "one.h5", n_out=61, integrator=flexjax.FixedStep(DT), progress=False)
    assert out["failed"] == [] and out["pending"] == 0


@pytest.mark.slow
@pytest.mark.long  # two processes over the sharding that test_sharded_equals_unsharded checks in one
def test_two_processes_equal_one(tmp_path):
    """`jax.distributed` on localhost: two processes of one CPU device each,
    interrupted and resumed, write the same file as one process with two
    devices; only process 0 writes."""
    from multihost_sweep import DT as PROCESS_DT, SWEEP, free_flights

    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    # One device each, and otherwise this process's flags: the same compiled arithmetic as here.
    flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", os.environ.get("XLA_FLAGS", ""))
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count=1 {flags}")
    script = pathlib.Path(__file__).with_name("multihost_sweep.py")
    procs = [subprocess.Popen([sys.executable, str(script), str(port), str(i), str(tmp_path / f"p{i}.h5")],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for i in range(2)]
    logs = [p.communicate(timeout=600)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], "\n".join(logs)
    assert not (tmp_path / "p1.h5").exists()

    model, cases = free_flights()
    flexjax.sweep(cases, tmp_path / "one.h5", system=model, integrator=flexjax.FixedStep(PROCESS_DT), **SWEEP)
    with h5py.File(tmp_path / "p0.h5") as two, h5py.File(tmp_path / "one.h5") as one:
        assert (two["sweep/status"][()] == 1).all()
        ref = one["sweep/station_loads"][()]
        np.testing.assert_allclose(two["sweep/station_loads"][()], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_array_equal(two["sweep/time"][()], one["sweep/time"][()])


_CORES = """
import warnings, jax, flexjax
if {early}:
    assert flexjax.use_cpu_cores(3) == 3 and len(jax.devices("cpu")) == 3
else:
    jax.numpy.ones(1).block_until_ready()  # JAX has started: its devices are fixed
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert flexjax.use_cpu_cores(3) == 1 and len(jax.devices("cpu")) == 1
    assert "right after `import flexjax`" in str(w[0].message)
"""


def test_use_cpu_cores():
    """`use_cpu_cores` gives JAX one CPU device per core before JAX starts,
    keeps a count the user set in XLA_FLAGS, and after the start says why
    it cannot change it."""
    assert flexjax.use_cpu_cores(5) == len(jax.devices("cpu"))  # this process's XLA flag is kept
    flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", os.environ.get("XLA_FLAGS", ""))
    env = dict(os.environ, XLA_FLAGS=flags)
    for early in (True, False):
        run_ = subprocess.run([sys.executable, "-c", _CORES.format(early=early)], env=env, capture_output=True,
                              text=True, timeout=300)
        assert run_.returncode == 0, run_.stderr


def test_a_sweep_compiles_once_per_chunk_size_whatever_its_cases(gusts, coarse_trim, tmp_path, monkeypatch):
    """The compiled chunk's inputs depend on the chunk size and on which
    leaves the cases share, not on how many distinct values they hold: a
    sweep of other gusts, or of more, reuses the compilation."""
    import flexjax._dynamics._simulate as simulate_module

    counted = eqx.debug.assert_max_traces(flexjax.vector_field, max_traces=None)
    monkeypatch.setattr(simulate_module, "vector_field", counted)
    run(gusts[1:3], tmp_path / "two.h5")  # gradients and directions differ, as in the six below
    traces = eqx.debug.get_num_traces(counted)
    more = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, lateral=lat, duration=1.2, label="gust")
            for H in (12.0, 25.0, 70.0) for lat in (False, True)]
    run(more, tmp_path / "six.h5")
    assert eqx.debug.get_num_traces(counted) == traces


def test_a_resume_takes_round_off_in_derived_arrays_and_refuses_a_real_change(gusts, coarse_trim, tmp_path):
    """The identity compares the floating-point values it holds (trims, mode
    shapes, fits: results of computations whose last bits change with XLA's
    thread count or the number of devices) to `VALUE_TOLERANCE`, not bit for
    bit: a campaign started on one core count resumes on another. A trim
    moved by round-off resumes the sweep, keeping its finished chunk; one
    moved beyond it is another sweep."""
    path = tmp_path / "s.h5"
    with pytest.raises(Interrupt):
        run(gusts, path, progress=stop_after_first_chunk)
    first = flexjax.SweepFile.read(path).station_loads[:2]

    def flown_from(scale):
        tr = eqx.tree_at(lambda t: t.state.V, coarse_trim, coarse_trim.state.V * scale)
        return [flexjax.cases.gust_encounter(tr, gradient_m=H, lateral=lat, duration=1.2, label="gust")
                for H in (9.0, 40.0, 107.0) for lat in (False, True)]

    with pytest.raises(flexjax.SweepMismatchError, match=r"\(cases differ\)"):
        run(flown_from(1 + 1e-6), path)
    out, data = run(flown_from(1 + 3e-14), path)
    assert out["pending"] == 0 and out["failed"] == []
    np.testing.assert_array_equal(data["station_loads"][:2], first)  # kept, not flown again


@pytest.mark.slow
@pytest.mark.skipif(not shutil.which("taskset") or len(os.sched_getaffinity(0)) < 2,
                    reason="needs taskset and two cores")
# The unsteady sweep has the quasi-steady one's derived arrays (trims, modes) and the fit besides: CI runs
# that one (each takes about 40 s of subprocesses).
@pytest.mark.parametrize("aerodynamics", [pytest.param("quasi-steady", marks=pytest.mark.long), "unsteady"])
def test_a_sweep_started_on_one_core_resumes_on_two(tmp_path, aerodynamics):
    """The reported case: the same sweep, started under `taskset -c 0` and
    resumed on every core (trims and mode shapes then differ in their last
    bits), resumes instead of being refused as another sweep. Unsteady: the
    nodal RFA's minimum-state fit turns that round-off into coefficients
    tens of percent apart; the resumed run reads the first run's fit from
    the aerodynamic cache (a fresh one here), whose key rounds the fit's
    derived inputs (`flexjax/aero/_cache.py`, `fit_key`)."""
    script = pathlib.Path(__file__).with_name("core_count_sweep.py")
    path = tmp_path / "s.h5"
    flags = ["--unsteady"] if aerodynamics == "unsteady" else []
    env = {**os.environ, "FLEXJAX_AERO_CACHE": str(tmp_path / "aero")}
    one = subprocess.run(["taskset", "-c", "0", sys.executable, str(script), str(path), "--interrupt", *flags],
                         capture_output=True, text=True, timeout=300, env=env)
    assert one.returncode == 0 and '"interrupted": true' in one.stdout, one.stderr[-2000:]
    both = subprocess.run([sys.executable, str(script), str(path), *flags], capture_output=True, text=True,
                          timeout=300, env=env)
    assert both.returncode == 0, both.stderr[-2000:]
    assert '"pending": 0, "failed": []' in both.stdout, both.stdout


class Lowered(Exception):
    pass


def test_a_sweep_chunk_calls_no_lapack_kernel(coarse_trim, coarse_condition, tmp_path, monkeypatch):
    """jaxlib 0.10's batched LAPACK kernels wait for their parts on the XLA
    CPU thread pool that their callers occupy: a sweep with one device per
    core, each device in a batched solve, hangs with the CPU idle
    (`flexjax/_linalg.py`). The compiled chunk of a sweep of unsteady
    maneuvers holds no LAPACK call."""
    from flexjax._batch import _sweep

    texts, original = [], _sweep._run_chunk

    def lower_only(*args):
        texts.append(original.lower(*args).as_text())
        raise Lowered

    monkeypatch.setattr(_sweep, "_run_chunk", lower_only)
    rfa = flexjax.aero.fit_model_rfa(coarse_condition.model, coarse_condition.aero, nodal=True)
    calm = flexjax.cases.still_air(coarse_trim)
    cases = [flexjax.cases.roll_maneuver(coarse_trim, aileron_deg=a, gust=calm, rfa=rfa, label="roll") for a in (-15.0, 15.0)]
    with pytest.raises(Lowered):
        flexjax.sweep(cases, tmp_path / "s.h5", chunk_size=2, n_out=61, progress=False)
    assert len(texts) == 1 and "stablehlo.while" in texts[0]  # the lowered chunk, with diffrax's loop
    assert "lapack" not in texts[0].lower(), sorted(set(re.findall(r"lapack_\w+", texts[0])))
