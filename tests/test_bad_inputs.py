"""The bad-input catalogue (issue 15): each input a careful user tried that
passed silently, destroyed data or failed late, reproduced, with the clear
error it now gets. One parametrised test per category, so that the catalogue
can only grow. Bad model files are in test_io.py, sweep identity and
concurrent access in test_sweep.py."""

import re

import equinox as eqx
import h5py
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax.cli import main

DT = 5e-3


@pytest.fixture(scope="module")
def gust(coarse_trim):
    return flexjax.cases.gust_encounter(coarse_trim, gradient_m=60.0, duration=1.0)


def free_flight(n, **change):
    values = dict(V0=[150.0, 0, 0], Omega0=[0.0, 0, 0], eta0=jnp.zeros(n), eta_dot0=jnp.zeros(n), t_end=0.5)
    values.update(change)
    return flexjax.cases.FreeFlight(**values)


# Finding 4: out-of-range inputs, each rejected before anything is traced.
OUT_OF_RANGE = {
    "altitude -50 km": (lambda m, tr, g: flexjax.FlightCondition(m, 0.5, -50_000.0), r"altitude_m = -50000.0"),
    "altitude 30 km": (lambda m, tr, g: flexjax.FlightCondition(m, 0.5, 30_000.0), r"-500..20000 m"),
    "Mach 1.2": (lambda m, tr, g: flexjax.FlightCondition(m, 1.2, 0.0), r"mach = 1.2"),
    "negative duration": (lambda m, tr, g: flexjax.simulate(m, free_flight(m.n_modes, t_end=-1.0)),
                          r"t_end = -1 s: must be > 0"),
    "negative gust duration": (lambda m, tr, g: flexjax.run_case(
        flexjax.cases.gust_encounter(tr, gradient_m=30.0, duration=-1.0), integrator=flexjax.FixedStep(DT)),
                               r"t_end = -1 s"),
    "negative alleviation": (lambda m, tr, g: flexjax.cases.gust_encounter(tr, gradient_m=30.0, alleviation=-1.0),
                             r"alleviation = -1.0: .* in \(0, 1\]"),
    "alleviation above one": (lambda m, tr, g: flexjax.cases.gust_encounter(tr, gradient_m=30.0, alleviation=1.5),
                              r"alleviation = 1.5"),
    "gust gradient 5 m": (lambda m, tr, g: flexjax.cases.gust_encounter(tr, gradient_m=5.0), r"9 to 107 m"),
    "negative step": (lambda m, tr, g: flexjax.run_case(g, integrator=flexjax.FixedStep(-1e-3)),
                      r"dt = -0.001 s: a fixed step must be > 0"),
    "zero step": (lambda m, tr, g: flexjax.run_case(g, integrator=flexjax.FixedStep(0.0)), r"dt = 0 s"),
    "NaN step": (lambda m, tr, g: flexjax.simulate(g, integrator=flexjax.FixedStep(float("nan"))), r"dt = nan s"),
    "step longer than the case": (lambda m, tr, g: flexjax.run_case(g, integrator=flexjax.FixedStep(2.0)),
                                  r"longer than the case"),
    "NaN initial modal coordinate": (lambda m, tr, g: flexjax.simulate(
        m, free_flight(m.n_modes, eta0=jnp.zeros(m.n_modes).at[1].set(jnp.nan))), r"FreeFlight.eta0\[1\] = nan"),
    "NaN gust velocity": (lambda m, tr, g: flexjax.run_case(eqx.tree_at(lambda c: c.gust.velocity, g, jnp.nan),
                                                            integrator=flexjax.FixedStep(DT)), r"gust.velocity = nan"),
    "roll rate in deg/s": (lambda m, tr, g: flexjax.simulate(m, free_flight(m.n_modes, Omega0=[30.0, 0, 0])),
                           r"initial angular rate \|Omega\| = 30 rad/s"),
    "initial deflection beyond the aircraft": (lambda m, tr, g: flexjax.simulate(
        m, free_flight(m.n_modes, eta0=jnp.full(m.n_modes, 1e6))), r"more than the aircraft's size"),
    "output times outside the case": (lambda m, tr, g: flexjax.simulate(g, t_out=jnp.array([0.0, 5.0])),
                                      r"t_out must be .* within 0..1 s"),
}


@pytest.mark.parametrize("case", list(OUT_OF_RANGE))
def test_out_of_range_inputs_are_refused_by_name(case, coarse, coarse_trim, gust):
    call, message = OUT_OF_RANGE[case]
    with pytest.raises(flexjax.InputError, match=message):
        call(coarse, coarse_trim, gust)


def test_a_diverging_response_fails_with_the_time_and_the_quantity(gust):
    """The gust met by a structure of negative stiffness (a sign lost in a
    model's import): the modes grow as exp(omega t) and the wing deflects
    by more than the aircraft's size within a second. The solve stops there
    (not at the step limit) and says so. (A 50x gust no longer serves: with
    the relative wind tilting the lift, a gust of several times the
    airspeed turns the lift forward instead of deflecting the wing.)"""
    nominal = flexjax.run_case(gust, integrator=flexjax.FixedStep(DT), n_out=51)
    system = gust.trim.condition.eom
    bound = float(jnp.max(flexjax._dynamics._simulate.deflection_bound(system, nominal.result.eta)))
    assert bound < 0.2 * float(system.size_m)  # the guard is far from a real gust's response
    unstable = eqx.tree_at(lambda c: c.trim.condition.eom.tensors.K_EE, gust, -system.tensors.K_EE)
    with pytest.raises(flexjax.SimulationError, match=r"diverged between t = [\d.]+ s and [\d.]+ s: the elastic "
                                                      r"deflection grew past the aircraft's size"):
        flexjax.run_case(unstable, integrator=flexjax.FixedStep(DT), n_out=51)


# Finding 3: writes that destroyed data.
def results_file(model, path):
    flexjax.save_model(model, path)
    with h5py.File(path, "a") as f:
        f["cases/roll/time"] = np.linspace(0.0, 1.0, 11)


def test_save_model_refuses_to_replace_a_results_file(coarse, tmp_path):
    path = tmp_path / "results.h5"
    results_file(coarse, path)
    with pytest.raises(flexjax.FileConflictError, match=r"holds /cases besides what save_model writes"):
        flexjax.save_model(coarse, path)
    with h5py.File(path) as f:
        assert "cases/roll/time" in f
    flexjax.save_model(coarse, path, overwrite=True)  # asked for
    with h5py.File(path) as f:
        assert "cases" not in f
    flexjax.save_model(coarse, path)  # a model file over a model file is fine


def test_info_save_onto_its_own_results_file_keeps_them(coarse, tmp_path, capsys):
    """`flexjax info RESULTS.h5 --save RESULTS.h5` deleted the results (2.5 MB
    became 174 kB, exit code 0)."""
    path = tmp_path / "results.h5"
    results_file(coarse, path)
    size = path.stat().st_size
    assert main(["info", str(path), "--save", str(path)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds /cases" in err[0] and "Traceback" not in err[0]
    assert path.stat().st_size == size
    with h5py.File(path) as f:
        assert "cases/roll/time" in f


def test_an_interrupted_save_leaves_the_previous_file(coarse, tmp_path, monkeypatch):
    path = tmp_path / "model.h5"
    flexjax.save_model(coarse, path)
    before = path.read_bytes()
    import flexjax._model._io as io

    def fail_halfway(f, model, **kwargs):
        f.create_group("structure")
        raise KeyboardInterrupt

    monkeypatch.setattr(io, "write_model", fail_halfway)
    with pytest.raises(KeyboardInterrupt):
        flexjax.save_model(coarse, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["model.h5"]  # no partial file left


def test_an_interrupted_group_write_keeps_the_previous_group(tmp_path):
    from flexjax._files import replaced_group

    path = tmp_path / "r.h5"
    with h5py.File(path, "w") as f, replaced_group(f, "envelope") as g:
        g["value"] = np.arange(3.0)
    with pytest.raises(KeyboardInterrupt), h5py.File(path, "a") as f, replaced_group(f, "envelope") as g:
        g["value"] = np.zeros(3)
        raise KeyboardInterrupt
    with h5py.File(path) as f:
        assert list(f) == ["envelope"]
        np.testing.assert_array_equal(f["envelope/value"][()], np.arange(3.0))


# Finding 6: the command line printed tracebacks and checked arguments late.
BAD_ARGUMENTS = {
    "gradient 5 m": (["gust-sweep", "--gradients", "5"], r"--gradients: 5 m is outside 9..107 m"),
    "gradient not a number": (["gust-sweep", "--gradients", "9,x"], r"--gradients '9,x': give numbers"),
    "altitude -50 km": (["campaign", "--altitudes", "0,-50000"], r"--altitudes: -50000 m is outside"),
    "unknown mass case": (["gust-sweep", "--mass-cases", "mtow,heavy"], r"--mass-cases 'mtow,heavy': choose from"),
    "unknown c.g.": (["gust-sweep", "--cgs", "middle"], r"--cgs 'middle'"),
    "only V_A, no maneuvers": (["gust-sweep", "--speeds", "VA"], r"V_A has maneuvers only"),
    "unknown speed": (["campaign", "--speeds", "VX"], r"--speeds .VX.: choose from VA, VB, VC, VD \(comma separated\)"),
    "supersonic": (["gust-sweep", "--mach", "1.3"], r"--mach 1.3"),
    "no chunk": (["gust-sweep", "--chunk", "0"], r"--chunk 0: must be at least 1"),
    "sizing gradient": (["size-wing", "--gradients", "200"], r"--gradients: 200 m is outside"),
    "no aircraft file": (["campaign", "--aircraft", "nowhere.toml"], r"nowhere.toml: no such aircraft file"),
    "flutter mass case": (["flutter", "--mass-case", "heavy"], r"--mass-case 'heavy': choose from"),
    "turbulence c.g.": (["turbulence", "--mass-case", "oew", "--cg", "aft"], r"--cg 'aft': choose from"),
}


@pytest.mark.parametrize("case", list(BAD_ARGUMENTS))
def test_bad_arguments_fail_in_one_line_before_any_model_is_built(case, tmp_path, capsys, monkeypatch):
    def no_model(*args, **kwargs):
        raise AssertionError("a model was built before the arguments were checked")

    monkeypatch.setattr(flexjax.models, "generic_transport", no_model)
    monkeypatch.setattr(flexjax.models, "transport_mass_case", no_model)
    monkeypatch.setattr(flexjax.campaign.Aircraft, "model", no_model)
    argv, message = BAD_ARGUMENTS[case]
    assert main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"flexjax {argv[0]}: error: ")
    assert re.search(message, err[0]), err[0]


def test_debug_shows_the_traceback(tmp_path):
    with pytest.raises(flexjax.InputError, match="--gradients"):
        main(["gust-sweep", "--gradients", "5", "--out", str(tmp_path), "--debug"])


def test_a_missing_model_file_is_one_line(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nothing.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"flexjax info: error: {tmp_path / 'nothing.h5'}: no such file"]


@pytest.mark.parametrize("name", ["/sweep", "../structure", "a/b", ".", "gust\0x"])
def test_a_case_name_is_data_never_an_hdf5_path(coarse_trim, tmp_path, name):
    """`run_case(...).save(path)` used the case's label as an HDF5 path: a
    label "/sweep" replaced a whole sweep in the file, "/structure" a model's
    structure. A name that is not one group's name is refused, given or as
    the case's label, and the file keeps what it had."""
    import h5py

    path = tmp_path / "results.h5"
    with h5py.File(path, "w") as f:
        f.create_group("sweep").attrs["kept"] = 1
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.05, label=name)
    run = flexjax.run_case(case, n_out=3)
    with pytest.raises(flexjax.InputError, match="the case's label .* one HDF5 group name, not a path"):
        run.save(path)
    with pytest.raises(flexjax.InputError, match="CaseResult.save: name .* not a path"):
        run.save(path, name=name)
    with h5py.File(path, "r") as f:
        assert f["sweep"].attrs["kept"] == 1 and "cases" not in f


@pytest.mark.parametrize("kwargs, message", [({"tau_s": -0.1}, "tau_s"), ({"tau_s": 0.0}, "tau_s"),
                                             ({"K_phi": -1.0}, "K_phi"), ({"K_p": float("nan")}, "K_p")])
def test_a_wings_level_hold_that_would_be_unstable_is_refused(coarse_trim, kwargs, message):
    """`hold_wings_level(case, tau_s=-0.1)` integrated an unstable servo."""
    yaw = flexjax.cases.yaw_maneuver(coarse_trim, rudder_deg=5.0, gust=flexjax.cases.still_air(coarse_trim))
    with pytest.raises(flexjax.InputError, match=message):
        flexjax.control.hold_wings_level(yaw, **kwargs)


def test_a_truncated_sweep_file_is_named_damaged_not_busy(tmp_path):
    """h5py's message for a truncated file says "sblock", which holds
    "lock": it was reported as being written by a running sweep."""
    import h5py

    path = tmp_path / "sweep.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("sweep/station_loads", data=np.zeros((64, 64)))
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(flexjax.FileConflictError, match="is damaged") as error:
        flexjax.SweepFile.read(path)
    assert "being written" not in str(error.value)


def test_write_nastran_onto_a_model_file_leaves_it_as_it_was(coarse, tmp_path):
    """`save_model(m, "x.h5"); write_nastran(m, "x.h5")` overwrote the model
    file with deck text before refusing. Now it refuses first, and the
    model file reads back."""
    path = tmp_path / "x.h5"
    flexjax.save_model(coarse, path)
    before = path.read_bytes()
    with pytest.raises(flexjax.FileConflictError):
        flexjax.write_nastran(coarse, path)
    assert path.read_bytes() == before
    assert flexjax.load_model(path).n_modes == coarse.n_modes


def test_one_output_time_is_refused(coarse_trim, tmp_path):
    """`sweep(..., n_out=1)` kept only t = 0, so its envelope was the 1 g loads."""
    gust = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.5)
    with pytest.raises(flexjax.InputError, match="n_out = 1: at least two output times"):
        flexjax.sweep([gust], tmp_path / "one.h5", n_out=1, progress=False)
    assert not (tmp_path / "one.h5").exists()
    with pytest.raises(flexjax.InputError, match="n_out = 1"):
        flexjax.run_case(gust, n_out=1)


@pytest.mark.parametrize("make", ["9 m gust", "roll"])
def test_output_times_that_miss_the_case_s_events_are_refused(coarse_trim, tmp_path, make):
    """`n_out` outputs spaced wider than a quarter of a 9 m gust (2 H / V =
    106 ms here) or of a control ramp (0.5 s in the roll) lost most of its
    peak (12 % at four outputs in a gust, 42 % at two): refused by sweep and
    run_case, naming the count that resolves it; that count runs. The
    campaign's count puts 16 outputs in the shortest event."""
    case = {"9 m gust": lambda: flexjax.cases.gust_encounter(coarse_trim, gradient_m=9.0, duration=0.6),
            "roll": lambda: flexjax.cases.roll_maneuver(coarse_trim, duration=2.0)}[make]()
    event = min(case.event_durations_s())
    assert event == pytest.approx(2 * 9.0 / float(coarse_trim.condition.airspeed) if make == "9 m gust" else 0.5)
    coarse_n = int(np.floor(float(case.t_end) / (event / 2))) + 1  # two outputs per event
    with pytest.raises(flexjax.InputError, match=r"do not resolve .*shortest event lasts") as refused:
        flexjax.sweep([case], tmp_path / "s.h5", n_out=coarse_n, integrator=flexjax.FixedStep(DT), progress=False)
    assert not (tmp_path / "s.h5").exists()
    need = int(re.search(r"Give n_out >= (\d+)", str(refused.value)).group(1))
    assert (need - 1) * event / float(case.t_end) >= 4 > (need - 2) * event / float(case.t_end)  # four in it
    with pytest.raises(flexjax.InputError, match=rf"Give n_out >= {need}"):
        flexjax.run_case(case, n_out=need - 1, integrator=flexjax.FixedStep(DT))
    run = flexjax.run_case(case, n_out=need, integrator=flexjax.FixedStep(DT))
    assert run.t.shape == (need,)
    n = flexjax.campaign.output_count([case], DT, at_least=2)
    assert float(case.t_end) / (n - 1) <= max(event / 16, DT) * (1 + 1e-12)
    assert flexjax.campaign.output_count([case], DT, at_least=10_000) == 10_000
    calm = flexjax.cases.FreeFlight(V0=[150.0, 0, 0], Omega0=[0.0, 0, 0], eta0=jnp.zeros(coarse_trim.condition.model.n_modes),
                                    eta_dot0=jnp.zeros(coarse_trim.condition.model.n_modes), t_end=0.5)
    assert calm.event_durations_s() == ()  # no events of its own: two outputs are the user's choice


def test_a_stored_envelope_is_of_the_results_beside_it(coarse_trim, tmp_path, capsys):
    """The envelope written on a sweep stopped at 2 of 4 cases stayed that
    envelope after the sweep finished. Now the stored envelope records the
    sweep's signature and counts and says it is partial (so does the
    command's printout), and resuming the sweep removes it; a report
    records them too, and `made_from` says when a derived file is stale."""
    import h5py

    from flexjax.cli import main

    class Stop(Exception):
        pass

    def stop(done, total):
        raise Stop

    cases = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=0.3, label=f"H{H:g}")
             for H in (20.0, 40.0, 60.0, 80.0)]
    path = tmp_path / "sweep.h5"
    with pytest.raises(Stop):
        flexjax.sweep(cases, path, chunk_size=2, n_out=7, integrator=flexjax.FixedStep(5e-3), progress=stop)
    data = flexjax.SweepFile.read(path)
    assert data.partial and data.counts == {"cases": 4, "done": 2, "failed": 0, "pending": 2}
    assert main(["envelope", str(path), "--out", str(tmp_path)]) == 0
    assert "PARTIAL envelope: 2 of 4 cases finished" in capsys.readouterr().out
    with h5py.File(path, "r") as f:
        assert f["envelope"].attrs["partial"] and f["envelope"].attrs["n_done"] == 2
        assert f["envelope"].attrs["signature"] == f["sweep"].attrs["signature"]
    # A report of the partial sweep says so, and records what it is of.
    assert main(["report", "--sweep", str(path), "--out", str(tmp_path / "report")]) == 0
    report = tmp_path / "report" / "report.md"
    assert "**PARTIAL**: 2 of 4 cases finished" in report.read_text()
    assert flexjax.campaign.made_from(report, path)["done"] == 2
    assert flexjax.campaign.made_from(path)["partial"]
    flexjax.sweep(cases, path, chunk_size=2, n_out=7, integrator=flexjax.FixedStep(5e-3),
                  progress=False)  # resumed: finishes the rest
    with h5py.File(path, "r") as f:
        assert "envelope" not in f
    with pytest.raises(flexjax.SweepMismatchError, match=r"stale: it was made from 2 of 4 finished cases"):
        flexjax.campaign.made_from(report, path)
    flexjax.SweepFile.read(path).write_envelope()
    with h5py.File(path, "r") as f:
        assert not f["envelope"].attrs["partial"] and f["envelope"].attrs["n_done"] == 4
    assert flexjax.campaign.made_from(path)["done"] == 4
    # Another sweep in the same file: the record's signature no longer matches.
    flexjax.sweep(cases[:2], path, chunk_size=2, n_out=7, integrator=flexjax.FixedStep(5e-3), progress=False,
                  restart=True)
    with pytest.raises(flexjax.SweepMismatchError, match="another sweep"):
        flexjax.campaign.made_from(report, path)
    report.write_text("# a report by hand\n")
    with pytest.raises(flexjax.InputError, match="no record of the sweep it was made from"):
        flexjax.campaign.made_from(report)


def test_a_sweep_s_labels_and_parameters_are_as_given_now(coarse_trim, tmp_path):
    """Rerunning a finished sweep with corrected parameters or labels kept
    the old ones silently, and 3 parameter values for 2 cases were stored."""
    cases = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=0.3, label=f"H{H:g}")
             for H in (20.0, 40.0)]
    path = tmp_path / "sweep.h5"
    with pytest.raises(flexjax.InputError, match=r"parameters\['H'\] has \(3,\) values for 2 cases"):
        flexjax.sweep(cases, path, parameters={"H": [20.0, 40.0, 60.0]}, n_out=7, integrator=flexjax.FixedStep(5e-3),
                      progress=False)
    flexjax.sweep(cases, path, parameters={"H": [2.0, 4.0]}, n_out=7, integrator=flexjax.FixedStep(5e-3),
                  progress=False)
    relabelled = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=0.3, label=f"gust_H{H:g}")
                  for H in (20.0, 40.0)]
    flexjax.sweep(relabelled, path, parameters={"H": [20.0, 40.0]}, n_out=7, integrator=flexjax.FixedStep(5e-3),
                  progress=False)
    data = flexjax.SweepFile.read(path)
    assert data.case_names == ("gust_H20", "gust_H40") and data.valid.all()
    np.testing.assert_array_equal(data.parameters["H"], [20.0, 40.0])


def test_a_model_saved_through_a_link_writes_its_target_and_the_link_stays(coarse, tmp_path):
    """`--out link.h5` turned the link into a plain file while its target kept the old model."""
    target, link = tmp_path / "model.h5", tmp_path / "link.h5"
    link.symlink_to(target)
    flexjax.save_model(coarse, link)
    assert link.is_symlink() and target.is_file()
    assert flexjax.load_model(target).structure.n_grids == coarse.structure.n_grids
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.h5", "model.h5"]  # no partial file left


def test_a_read_only_file_is_refused_not_replaced(coarse, tmp_path):
    """A read-only file in a writable folder was replaced (and changed owner)."""
    path, deck = tmp_path / "model.h5", tmp_path / "deck.bdf"
    flexjax.save_model(coarse, path)
    flexjax.write_nastran(coarse, deck)
    for file, write in ((path, lambda: flexjax.save_model(coarse, path)),
                        (deck, lambda: flexjax.write_nastran(coarse, deck))):
        file.chmod(0o444)
        before, matrices = file.read_bytes(), (tmp_path / "deck.h5").stat().st_mtime_ns
        with pytest.raises(flexjax.FileConflictError, match="read-only"):
            write()
        assert file.read_bytes() == before and file.stat().st_mode & 0o777 == 0o444
        assert (tmp_path / "deck.h5").stat().st_mtime_ns == matrices  # nor the deck's matrix file written


def test_a_saved_file_keeps_the_permissions_of_the_file_it_replaces(coarse, tmp_path):
    path = tmp_path / "model.h5"
    flexjax.save_model(coarse, path)
    path.chmod(0o640)
    flexjax.save_model(coarse, path)
    assert path.stat().st_mode & 0o777 == 0o640


def test_two_sweeps_on_one_file_through_a_link_exclude_each_other(tmp_path):
    """With HDF5's file locking off, two sweeps on one file through a link
    both reported success and left a file that no longer opened: the lock was
    keyed on the name."""
    from flexjax._files import writer_lock

    (tmp_path / "s.h5").write_bytes(b"")
    (tmp_path / "link.h5").symlink_to(tmp_path / "s.h5")
    with writer_lock(tmp_path / "s.h5"):
        with pytest.raises(flexjax.FileConflictError, match="is being written"):
            with writer_lock(tmp_path / "link.h5"):
                pass


def test_two_sweeps_on_one_file_through_a_hard_link_exclude_each_other(coarse_trim, tmp_path):
    """Two names of one file (a hard link) had two name locks; the sweep's
    second lock is keyed on the file's device and inode. A second sweep
    started through the other name while the first runs is refused before
    it opens the file, and the first finishes whole."""
    import os

    cases = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=0.3, label=f"H{H:g}")
             for H in (20.0, 40.0, 60.0, 80.0)]
    path, other = tmp_path / "s.h5", tmp_path / "hard.h5"
    refused = []

    def second_sweep(done, total):
        if not other.exists():  # after the first chunk
            os.link(path, other)
            with pytest.raises(flexjax.FileConflictError, match="is being written by process"):
                flexjax.sweep(cases, other, chunk_size=1, n_out=7, integrator=flexjax.FixedStep(DT), progress=False)
            refused.append(True)

    flexjax.sweep(cases, path, chunk_size=1, n_out=7, integrator=flexjax.FixedStep(DT), progress=second_sweep)
    assert refused and flexjax.SweepFile.read(other).valid.all()  # one file, finished by the first sweep


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGXFSZ"), reason="POSIX file size limits")
def test_a_write_stopped_by_a_full_disk_is_named_and_the_next_write_works(tmp_path):
    """After an envelope write failed on a full disk (here: the file size
    limit), h5py's error was raw, the next write into the file failed with
    HDF5's "len not positive after adjustment for EOA", and the process's
    next save_model could crash. Now the failure names the full disk, the
    next write in the process works, the sweep's results still read, and a
    write into the file it left damaged is refused as damaged (or, where
    the failed write left it whole, made)."""
    import json
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).with_name("full_disk_write.py")
    run = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert "the disk is full" in out["full"] and "may now be damaged" in out["full"], out
    assert out["model"] == 4 and out["results"], out
    assert out["again"] == "written" or "is damaged" in out["again"], out


def test_a_write_that_cannot_fit_on_the_disk_does_not_start(coarse_trim, tmp_path, monkeypatch):
    """A real full disk stops HDF5 inside the file (above). A sweep's file
    is allocated in full when it is made, and an envelope's size is known:
    where the disk has less free space than they need, they are refused
    before anything is written, and the file stays as it was."""
    import collections

    from flexjax import _files

    cases = [flexjax.cases.gust_encounter(coarse_trim, gradient_m=H, duration=0.3, label=f"H{H:g}")
             for H in (20.0, 40.0)]
    path = tmp_path / "s.h5"
    flexjax.sweep(cases, path, chunk_size=2, n_out=7, integrator=flexjax.FixedStep(DT), progress=False)
    before = path.read_bytes()
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(_files.shutil, "disk_usage", lambda folder: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(flexjax.FileConflictError, match=r"the envelope needs about .* MB, and its disk has 0.001 MB"):
        flexjax.SweepFile.read(path).write_envelope()
    assert path.read_bytes() == before
    with pytest.raises(flexjax.FileConflictError, match=r"a sweep of 2 cases needs about"):
        flexjax.sweep(cases, tmp_path / "new.h5", n_out=7, integrator=flexjax.FixedStep(DT), progress=False)
    assert not (tmp_path / "new.h5").exists()


def test_a_link_planted_as_the_lock_or_progress_file_is_never_followed(coarse_trim, tmp_path):
    """The sweep's lock and progress files followed symlinks: a planted
    link truncated another file."""
    from flexjax._files import writer_lock

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (tmp_path / ".s.h5.lock").symlink_to(victim)
    with pytest.raises(flexjax.FileConflictError, match="symbolic link"):
        with writer_lock(tmp_path / "s.h5"):
            pass
    (tmp_path / ".s.h5.lock").unlink()
    (tmp_path / "s.h5.progress.json.partial").symlink_to(victim)  # the old fixed temporary name
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.3, label="gust")
    flexjax.sweep([case], tmp_path / "s.h5", n_out=7, integrator=flexjax.FixedStep(DT), progress=False)
    assert victim.read_text() == "keep me"
    assert flexjax.sweep_progress(tmp_path / "s.h5")["done"] == 1


@pytest.mark.parametrize("outside", ["external link", "external storage"])
def test_a_file_that_reaches_outside_itself_is_not_written_into(coarse_trim, tmp_path, outside):
    """A resumed sweep wrote into whatever HDF5 external storage the file
    named (the file grew 14 kB, a file elsewhere 95 MB)."""
    path, elsewhere = tmp_path / "results.h5", tmp_path / "elsewhere.bin"
    with h5py.File(path, "w") as f:
        if outside == "external link":
            f["cases"] = h5py.ExternalLink(str(elsewhere), "/")
        else:
            f.create_group("notes").create_dataset("x", shape=(8,), dtype="f8", external=[(str(elsewhere), 0, 64)])
    before = elsewhere.read_bytes() if elsewhere.exists() else None
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.3, label="gust")
    result = flexjax.run_case(case, n_out=7, integrator=flexjax.FixedStep(DT))
    with pytest.raises(flexjax.FileConflictError, match="reaches outside itself"):
        result.save(path)
    with pytest.raises(flexjax.FileConflictError, match="reaches outside itself"):
        flexjax.sweep([case], path, n_out=7, integrator=flexjax.FixedStep(DT), progress=False)
    assert (elsewhere.read_bytes() if elsewhere.exists() else None) == before


def test_a_file_this_process_wrote_is_not_walked_again_unless_it_changed(coarse_trim, tmp_path, monkeypatch):
    """A campaign's envelope and export walked the sweep file's tens of
    thousands of datasets again after the sweep had (2 s each). Unchanged
    since this process wrote it: no walk; changed by anyone else (here an
    external link added): walked, and refused."""
    from flexjax import _files

    walks = []
    walk = _files.outside_links
    monkeypatch.setattr(_files, "outside_links", lambda f: walks.append(f.filename) or walk(f))
    path = tmp_path / "results.h5"
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.3, label="gust")
    result = flexjax.run_case(case, n_out=7, integrator=flexjax.FixedStep(DT))
    result.save(path)
    result.save(path, name="again")
    assert len(walks) == 1
    with h5py.File(path, "a") as f:
        f["elsewhere"] = h5py.ExternalLink(str(tmp_path / "other.h5"), "/")
    with pytest.raises(flexjax.FileConflictError, match="reaches outside itself"):
        result.save(path, name="third")
    assert len(walks) == 2


def test_a_sweep_whose_file_creation_failed_is_made_afresh_by_the_next_run(coarse_trim, tmp_path, monkeypatch):
    """After a failure while the sweep file was made (a full disk, a bad
    value), the rerun took the half-made group for the sweep, computed, and
    then `SweepFile.read` or `.model(0)` failed."""
    from flexjax._batch import _sweep

    path = tmp_path / "s.h5"
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=30.0, duration=0.3, label="gust")
    run = lambda: flexjax.sweep([case], path, n_out=7, integrator=flexjax.FixedStep(DT), progress=False)

    def full_disk(group, model):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_sweep, "write_model", full_disk)
    with pytest.raises(OSError, match="No space"):
        run()
    with h5py.File(path) as f:
        assert list(f) == []  # nothing half-made left
    monkeypatch.undo()
    assert run()["failed"] == []
    read = flexjax.SweepFile.read(path)
    assert read.valid.all() and read.model(0).structure.n_grids == coarse_trim.condition.model.structure.n_grids
