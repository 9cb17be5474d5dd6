"""Reading sweep files back (the layout `flexjax.sweep` writes)."""

import dataclasses
import json
import os

import h5py
import numpy as np

from .._errors import FileConflictError
from .._files import check_space, damaged, decoded, held_elsewhere, open_for_writing, replaced_group
from .._model._io import load_model
from ._envelope import envelope

RECORD_MARK = "flexjax made from: "
"""What begins the record of a sweep in a text file made from it
(`SweepFile.record_line`, `flexjax.campaign.made_from`)."""


@dataclasses.dataclass(frozen=True)
class SweepFile:
    """The contents of a sweep file (`SweepFile.read(path)`).

    `station_loads (C, T, S, 6)` [N, N m] (NaN for failed or pending
    cases), `time (C, T)` [s], `status (C,)` (1 done, 0 pending, -1 failed),
    `station_names (S,)`, `case_names (C,)`, `parameters` `{name: (C,)}`,
    `coupling`, `loads_method`, `station_points (S, 3)` [m] where the file
    also holds the model's stations (else `None`), and `load_factor (C, T,
    3)` (n_x, n_y, n_z at the c.g.; `None` in files written before it was
    stored), `signature`: the sweep's identity (its inputs, `flexjax.sweep`).
    """

    path: str
    station_loads: np.ndarray
    time: np.ndarray
    status: np.ndarray
    station_names: tuple[str, ...]
    case_names: tuple[str, ...]
    parameters: dict
    coupling: str
    loads_method: str
    station_points: np.ndarray | None
    load_factor: np.ndarray | None = None
    signature: str = ""

    @classmethod
    def read(cls, path: str | os.PathLike) -> "SweepFile":
        """Read `/sweep` of `path`; `ValueError` if the file holds none."""
        try:
            f = h5py.File(path, "r")
        except OSError as error:
            if held_elsewhere(error):
                raise FileConflictError(f"{path} is being written (a running sweep holds it); watch its progress "
                                        "with flexjax.sweep_progress(path) and read it when the sweep ends"
                                        ) from None
            if damaged(error):
                raise FileConflictError(f"{path} is damaged ({' '.join(str(error).split())[:120]}): it is not a "
                                        "readable HDF5 file (truncated by a full disk or an interrupted copy?); "
                                        "rerun the sweep into a new file") from None
            raise
        with f:
            if "sweep" not in f:
                raise ValueError(f"{path}: no /sweep group (not a flexjax sweep file)")
            g = f["sweep"]
            names = decoded(g["station_names"][()])
            n = int(g.attrs["n_cases"])
            case_names = decoded(g["case_names"][()]) if "case_names" in g else tuple(f"case_{i}" for i in range(n))
            points = None
            # The stations of the first model swept (older files: the model at the file's root).
            for group in ("sweep/models/0/stations", "stations"):
                if group in f and decoded(f[f"{group}/names"][()]) == names:
                    points = f[f"{group}/point"][()]
                    break
            return cls(str(path), g["station_loads"][()], g["time"][()], g["status"][()], names, case_names,
                       {k: v[()] for k, v in g["parameters"].items()}, str(g.attrs["coupling"]),
                       str(g.attrs["loads_method"]), points,
                       g["load_factor"][()] if "load_factor" in g else None, str(g.attrs.get("signature", "")))

    def model(self, index: int = 0):
        """The `index`-th model the sweep flew (`/sweep/models/<index>`; the
        parameter or `model_index` of a case says which)."""
        return load_model(self.path, f"sweep/models/{index}")

    @property
    def valid(self) -> np.ndarray:
        """`(C,)` true for finished cases."""
        return self.status == 1

    def station_index(self, names) -> list[int]:
        """Rows of the stations `names`; `KeyError` naming an unknown one."""
        unknown = [n for n in names if n not in self.station_names]
        if unknown:
            raise KeyError(f"{self.path}: no station {unknown[0]!r}; the sweep has {self.station_names}")
        return [self.station_names.index(n) for n in names]

    def envelope(self) -> dict:
        """`flexjax.envelope` of the finished cases."""
        if not self.valid.any():
            raise ValueError(f"{self.path}: no finished cases to envelope")
        return envelope(self.station_loads, self.time, self.station_names, self.valid, self.load_factor)

    @property
    def counts(self) -> dict:
        """`{"cases", "done", "failed", "pending"}` of the sweep."""
        return {"cases": int(self.status.size), "done": int((self.status == 1).sum()),
                "failed": int((self.status == -1).sum()), "pending": int((self.status == 0).sum())}

    @property
    def partial(self) -> bool:
        """Whether some cases are not finished (pending or failed): an
        envelope is then of the finished cases only."""
        return not bool(self.valid.all())

    @property
    def provenance(self) -> dict:
        """What a file made from this sweep records of it: `{"sweep"` (the
        file's name), `"signature"`, the `counts` and `"partial"}`; see
        `flexjax.campaign.made_from`."""
        return {"sweep": os.path.basename(self.path), "signature": self.signature, **self.counts,
                "partial": self.partial}

    def record_line(self, comment: str) -> str:
        """`provenance` as one line of a text file made from the sweep,
        after the format's `comment` marker (`$` in a deck, `#` in a table,
        `<!--` in Markdown, closed there)."""
        end = " -->" if comment == "<!--" else ""
        return f"{comment} {RECORD_MARK}{json.dumps(self.provenance, sort_keys=True)}{end}\n"

    def write_envelope(self) -> dict:
        """Compute the envelope and write it to `/envelope` of the file
        (`{max,min}/{value, case, time, correlated, load_factor}`,
        `station_names`; attributes: the sweep's `signature`, its `counts`
        and `partial`). A sweep that writes more results into the file
        removes a stored envelope, so a stored one always is of the results
        beside it."""
        env = self.envelope()
        check_space(self.path, sum(np.asarray(v).nbytes for e in env.values() if isinstance(e, dict)
                                   for v in e.values()), "the envelope")
        with open_for_writing(self.path) as f, replaced_group(f, "envelope") as g:
            g.attrs.update(signature=self.signature, partial=self.partial,
                           **{f"n_{k}": v for k, v in self.counts.items()})
            g.create_dataset("station_names", data=list(self.station_names), dtype=h5py.string_dtype())
            for kind in ("max", "min"):
                for key, value in env[kind].items():
                    g[f"{kind}/{key}"] = value
        return env
