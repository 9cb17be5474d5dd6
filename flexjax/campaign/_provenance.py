"""What a derived file was made from: the sweep's identity and case counts
that every file made from a sweep records (the envelope in `/envelope`'s
attributes; the exported load sets, their table and the report in a
leading comment line, `SweepFile.record_line`), and the check that it is
still of the sweep as it is now (`made_from`).

A file made from a sweep that was then resumed, rerun or replaced is
stale: its envelope is of other (or fewer) cases. The signature covers the
sweep's inputs (cases, models, settings; `flexjax.sweep`), the counts its
progress, so both a finished resume and a rerun with other cases make the
record differ.
"""

import json
import os
import pathlib

import h5py

from .._batch._file import RECORD_MARK as MARK, SweepFile
from .._errors import InputError, SweepMismatchError

COUNTS = ("cases", "done", "failed", "pending")
_HEAD_LINES = 20  # the record is written in the first lines; a file's body is never read


def made_from(path: str | os.PathLike, sweep: str | os.PathLike | SweepFile | None = None) -> dict:
    """The record of the sweep that `path` was made from: `{"sweep",
    "signature", "cases", "done", "failed", "pending", "partial"}`, for an
    exported deck or table (`export_critical_loads`), a report
    (`flexjax report`) or a sweep file's stored envelope.

    With `sweep` (its file or a `SweepFile`; a sweep file's envelope is
    checked against the file itself by default): `SweepMismatchError`
    naming what differs when `path` is not of the sweep as it is now
    (other cases, or a partial sweep since resumed), so a stale envelope or
    load set is never taken for the current one."""
    path = pathlib.Path(path)
    in_sweep = h5py.is_hdf5(path)  # a sweep file's own envelope
    record = _envelope_record(path) if in_sweep else _text_record(path)
    if sweep is None and in_sweep:
        sweep = path
    if sweep is None:
        return record
    now = sweep if isinstance(sweep, SweepFile) else SweepFile.read(sweep)
    current = now.provenance
    if record["signature"] != current["signature"]:
        raise SweepMismatchError(f"{path} was made from another sweep than {now.path} now holds (other cases, models "
                                 "or settings): make it again from the sweep")
    if any(int(record[k]) != current[k] for k in COUNTS):
        was = ", ".join(f"{k} {record[k]}" for k in COUNTS)
        now_text = ", ".join(f"{k} {current[k]}" for k in COUNTS)
        raise SweepMismatchError(f"{path} is stale: it was made from {record['done']} of {record['cases']} finished "
                                 f"cases ({was}); the sweep {now.path} now has {now_text}: make it again from the "
                                 "sweep")
    return record


def _envelope_record(path: pathlib.Path) -> dict:
    """The record in `/envelope`'s attributes of a sweep file."""
    with h5py.File(path, "r") as f:
        if "envelope" not in f or "signature" not in f["envelope"].attrs:
            raise InputError(f"{path}: no stored envelope with its record (write one with flexjax envelope)")
        attrs = f["envelope"].attrs
        return {"sweep": path.name, "signature": str(attrs["signature"]),
                **{k: int(attrs[f"n_{k}"]) for k in COUNTS}, "partial": bool(attrs["partial"])}


def _text_record(path: pathlib.Path) -> dict:
    """The record line among a text file's first lines."""
    with open(path, encoding="utf-8", errors="replace") as f:
        for _, line in zip(range(_HEAD_LINES), f):
            if MARK in line:
                text = line.split(MARK, 1)[1].strip().removesuffix("-->").strip()
                try:
                    record = json.loads(text)
                except json.JSONDecodeError:
                    break
                if isinstance(record, dict) and {"signature", *COUNTS} <= set(record):
                    return record
                break
    raise InputError(f"{path}: no record of the sweep it was made from (a line '{MARK}...' among its first "
                     f"{_HEAD_LINES}; files written by flexjax 0.2 or by hand have none): make it again")
