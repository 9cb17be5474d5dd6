"""The critical loads of a campaign out to stress: each critical instant of
the envelope (per station and component, its maximum and its minimum) as a
Nastran load set of the nodal loads at that instant, plus a table of the
critical cases (`export_critical_loads`, `flexjax export-loads`).

The nodal loads are the force summation's (`flexjax.run_case`): external
(aerodynamic, thrust, gravity) minus inertial loads at each grid, so each
set is self-equilibrated for the free aircraft: its forces and moments sum
to zero (to the loads identities' round-off, `CaseResult.residual_rigid`).
A stress model run with inertia relief, or any free-free static solution,
takes them as they are.

A sweep stores station loads, not nodal ones, so the critical cases are
flown again from the campaign's recipe that `flexjax campaign` records in
the sweep file (`/campaign`: the aircraft file and its hash, the matrix,
the settings), and their station loads are checked against the sweep's
before anything is written.
"""

import csv
import json
import os
import pathlib

import h5py
import numpy as np

from .._batch._file import SweepFile
from .._dynamics._integrator import FixedStep
from .._errors import InputError, SweepMismatchError
from .._files import atomic_path, open_for_writing, replaced_group
from ..loads._case_loads import run_case
from ..nastran._deck import BASIC_TO_BODY
from ._aircraft import Aircraft
from ._file import load_aircraft
from ._matrix import campaign_cases, case_matrix

COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
# The re-flown case's station loads must be the sweep's to this fraction of their largest value (the two
# integrations differ in round-off only: the sweep's grid scan and the single run's step scan).
AGREEMENT = 1e-6


def record_campaign(path, aircraft: Aircraft, matrix: dict, *, quasi_steady: bool, flight_control, dt: float,
                    n_out: int) -> None:
    """Write the recipe of a campaign sweep into `/campaign` of its file
    (what `export_critical_loads` needs to fly its critical cases again)."""
    recipe = {"aircraft": None if aircraft.source is None else dict(aircraft.source), "matrix": matrix,
              "quasi_steady": bool(quasi_steady), "flight_control": flight_control, "dt": float(dt),
              "n_out": int(n_out)}
    with open_for_writing(path) as f, replaced_group(f, "campaign") as g:
        g.attrs["recipe"] = json.dumps(recipe)


def critical_instants(data: SweepFile, stations=None, env: dict | None = None) -> list[dict]:
    """The envelope's critical instants of `data` (`env`: its envelope where
    the caller has it): per station (`stations`, names, default all) and
    component, the maximum and the minimum, each `{"station", "component",
    "kind", "value", "case", "label", "time", "time_index", "load_factor",
    "correlated" (6,)}`."""
    env = data.envelope() if env is None else env
    rows = data.station_index(list(stations)) if stations is not None else range(len(data.station_names))
    out = []
    for s in rows:
        for c, component in enumerate(COMPONENTS):
            for kind in ("max", "min"):
                e = env[kind]
                case = int(e["case"][s, c])
                time = float(e["time"][s, c])
                out.append({"station": data.station_names[s], "component": component, "kind": kind,
                            "value": float(e["value"][s, c]), "case": case, "label": data.case_names[case],
                            "time": time, "time_index": int(np.argmin(np.abs(data.time[case] - time))),
                            "load_factor": None if "load_factor" not in e else float(e["load_factor"][s, c, 2]),
                            "correlated": np.asarray(e["correlated"][s, c], float)})
    return out


def export_critical_loads(sweep_path: str | os.PathLike, out: str | os.PathLike, *, stations=None,
                          aircraft: Aircraft | None = None, say=print) -> dict:
    """Write the nodal loads of each critical instant of a campaign's sweep
    (`critical_instants`) as Nastran FORCE and MOMENT cards to `out` (a
    `.bdf`), one load set per distinct instant, in the model's grid ids and
    the basic system (x aft, y starboard, z up, as `flexjax.write_nastran`
    writes the model), with a comment naming the case, the time and the
    stations and components it is critical for; and `out` with `.csv`: the
    table of the critical instants (label, time, n_z, value and the
    correlated loads). Both begin with the record of the sweep they are of
    (its signature and case counts, `made_from`); the table's is a line
    of its own before the header (`pandas.read_csv(path, comment="#")`).
    `aircraft`: the campaign's (default: the aircraft file the sweep
    records). **Returns:** `{"bdf", "csv", "sets", "partial"}`."""
    data = SweepFile.read(sweep_path)
    with h5py.File(sweep_path, "r") as f:
        if "campaign" not in f:
            raise InputError(f"{sweep_path}: no /campaign recipe; export-loads takes the sweep of `flexjax campaign` "
                             "or `gust-sweep` (a sweep of your own cases: fly them with flexjax.run_case and write "
                             "CaseResult.nodal_loads)")
        recipe = json.loads(f["campaign"].attrs["recipe"])
    aircraft = _aircraft_of(recipe, sweep_path) if aircraft is None else aircraft
    partial = data.partial
    if partial:
        say(f"{sweep_path}: {int(data.valid.sum())} of {len(data.valid)} cases finished: the envelope, and so these "
            "critical loads, are of the finished cases only (PARTIAL)")
    instants = critical_instants(data, stations)
    wanted = {r["label"] for r in instants}
    matrix = case_matrix(aircraft, say=lambda *a: None, **recipe["matrix"]).select(where=lambda c: c.label in wanted)
    cases, _, _ = campaign_cases(aircraft, matrix, quasi_steady=recipe["quasi_steady"],
                                 flight_control=recipe["flight_control"], say=lambda *a: None)
    by_label = {c.label: c for c in cases}
    missing = wanted - set(by_label)
    if missing:
        raise SweepMismatchError(f"{sweep_path}: the recipe does not make the critical case {sorted(missing)[0]!r}: "
                                 "the aircraft or the flexjax that made the sweep differ")
    results = {}
    for label in sorted(wanted, key=lambda name: data.case_names.index(name)):
        i = data.case_names.index(label)
        run = run_case(by_label[label], integrator=FixedStep(recipe["dt"]), n_out=recipe["n_out"])
        _check(run, data, i, label, sweep_path)
        results[label] = run
        say(f"flown again: {label}")
    sets = _sets(instants)
    bdf = pathlib.Path(out)
    table = bdf.with_suffix(".csv")
    with atomic_path(bdf) as partial_bdf:
        with open(partial_bdf, "w") as f:
            f.write(f"$ flexjax critical loads of {pathlib.Path(sweep_path).name}"
                    f"{' (PARTIAL: finished cases only)' if partial else ''}\n"
                    "$ force-summation nodal loads [N, N m] in basic (x aft, y starboard, z up); each set is\n"
                    "$ self-equilibrated for the free aircraft (inertia relief)\n" + data.record_line("$"))
            for sid, ((label, k), rows) in enumerate(sets.items(), start=1001):
                run = results[label]
                grid_ids = np.asarray(by_label[label].trim.condition.model.structure.grid_id)
                f.write(_load_set(sid, label, float(run.t[k]), rows, np.asarray(run.nodal_loads[k]), grid_ids))
    with atomic_path(table) as partial_csv:
        with open(partial_csv, "w", newline="") as f:
            f.write(data.record_line("#"))
            writer = csv.writer(f)
            writer.writerow(["load_set", "station", "component", "kind", "value", "label", "case", "time_s", "n_z",
                             *(f"correlated_{c}" for c in COMPONENTS)])
            for sid, ((label, k), rows) in enumerate(sets.items(), start=1001):
                for r in rows:
                    writer.writerow([sid, r["station"], r["component"], r["kind"], repr(r["value"]), label, r["case"],
                                     repr(r["time"]), "" if r["load_factor"] is None else repr(r["load_factor"]),
                                     *(repr(float(v)) for v in r["correlated"])])
    say(f"{len(sets)} load sets of {len(wanted)} critical cases -> {bdf}; table -> {table}")
    return {"bdf": str(bdf), "csv": str(table), "sets": len(sets), "partial": partial}


def _aircraft_of(recipe: dict, sweep_path) -> Aircraft:
    source = recipe["aircraft"]
    if source is None:
        raise InputError(f"{sweep_path}: the campaign's aircraft was built in Python, not read from a file; pass it: "
                         "export_critical_loads(..., aircraft=...)")
    aircraft = load_aircraft(source["file"], n_modes=source["n_modes"], aero_mesh=source["aero_mesh"])
    if aircraft.source["sha256"] != source["sha256"]:
        raise SweepMismatchError(f"{sweep_path}: the aircraft file {source['file']} changed since the sweep; its "
                                 "critical cases cannot be flown again as they were (rerun the campaign)")
    return aircraft


def _check(run, data: SweepFile, i: int, label: str, sweep_path) -> None:
    """The re-flown case's station loads against the sweep's."""
    flown, stored = np.asarray(run.station_loads), data.station_loads[i]
    if flown.shape != stored.shape or not np.allclose(np.asarray(run.t), data.time[i], rtol=0, atol=1e-9):
        raise SweepMismatchError(f"{sweep_path}: case {label!r} flown again has other output times than the sweep's")
    scale = np.abs(stored).max()
    if np.abs(flown - stored).max() > AGREEMENT * scale:
        raise SweepMismatchError(f"{sweep_path}: case {label!r} flown again differs from the sweep by "
                                 f"{np.abs(flown - stored).max() / scale:.2e} of its largest load: the aircraft or "
                                 "the flexjax that made the sweep differ")


def _sets(instants: list[dict]) -> dict:
    """The instants grouped by (case label, time index): one load set each."""
    sets: dict = {}
    for r in instants:
        sets.setdefault((r["label"], r["time_index"]), []).append(r)
    return sets


def _load_set(sid: int, label: str, time: float, rows: list[dict], nodal: np.ndarray, grid_ids) -> str:
    """FORCE and MOMENT cards (free field, full precision) of one set."""
    lines = [f"$ load set {sid}: case {label}, t = {time:.6g} s; critical for"]
    lines += [f"$   {r['station']} {r['component']} {r['kind']} = {r['value']:.6e}" for r in rows]
    basic = (nodal.reshape(-1, 2, 3) @ BASIC_TO_BODY.T).reshape(-1, 6)  # forces and moments alike
    floor = 1e-14 * max(float(np.abs(basic).max()), 1e-300)
    for g, load in zip(grid_ids, basic):
        for card, part in (("FORCE", load[:3]), ("MOMENT", load[3:])):
            size = float(np.linalg.norm(part))
            if size > floor:
                x, y, z = (float(d) for d in part / size)  # Python floats: repr is the shortest exact number
                lines.append(f"{card},{sid},{int(g)},0,{size!r},{x!r},{y!r},{z!r}")
    return "\n".join(lines) + "\n"
