"""Nastran matrices: MSC HDF5 matrix output, OP4 and DMIG punch files.

All three come back as dense float64 arrays by name (`KGG`, `MGG`, `GM`,
...). HDF5 and OP4 matrices are in Nastran's internal order: grids by
ascending id, six DOFs each (flexjax reads models without scalar points, so
that is the g-set order); DMIG entries name their grid and component and are
placed into that order here. A symmetric matrix stored as one triangle
(DMIG `IFO = 6`, HDF5 form 6) is mirrored.

The HDF5 layout (MSC Nastran `HDF5OUT MTX YES`, matrices sent with
`CRDB_MTX`) is column-compressed in `/NASTRAN/RESULT/MATRIX/GENERAL`:
`IDENTITY` (one row per matrix: `NAME`, `ROW`, `COLUMN`, `FORM`,
`COLUMN_POS`, `DATA_POS`, `NON_ZERO`), `COLUMN/POSITION` (column pointers)
and `DATA/{ROW, VALUE}`. `write_matrices_h5` writes the same layout.
"""

import io
from pathlib import Path

import h5py
import numpy as np

from .._errors import ModelError
from .._files import atomic_path, check_overwrite
from ._compat import pynastran
from ._source import deck_text, safe_reader

H5_GROUP = "NASTRAN/RESULT/MATRIX/GENERAL"
DOF_NAMES = ("T1", "T2", "T3", "R1", "R2", "R3")


def _mirror(a: np.ndarray) -> np.ndarray:
    """Complete a symmetric matrix stored as one triangle."""
    lower, upper = np.tril(a, -1), np.triu(a, 1)
    if np.any(lower) and np.any(upper):
        return a
    return a + (lower + upper).T


def read_h5(path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        if H5_GROUP not in f:
            raise ModelError(f"{path}: no /{H5_GROUP} group; write the matrices with HDF5OUT MTX YES and CRDB_MTX")
        g = f[H5_GROUP]
        ident = g["IDENTITY"][()]
        position = g["COLUMN"]["POSITION"][()]
        rows, values = g["DATA"]["ROW"][()], g["DATA"]["VALUE"][()]
        out = {}
        for entry in ident:
            name = entry["NAME"].decode().strip() if isinstance(entry["NAME"], bytes) else str(entry["NAME"]).strip()
            n_row, n_col = int(entry["ROW"]), int(entry["COLUMN"])
            col0, data0, nnz = int(entry["COLUMN_POS"]), int(entry["DATA_POS"]), int(entry["NON_ZERO"])
            ptr = position[col0:col0 + n_col + 1] - data0
            if ptr.shape != (n_col + 1,) or ptr[-1] != nnz:
                raise ModelError(f"{path}: matrix {name}: column pointers do not match NON_ZERO = {nnz}")
            a = np.zeros((n_row, n_col))
            cols = np.repeat(np.arange(n_col), np.diff(ptr))
            a[rows[data0:data0 + nnz], cols] = values[data0:data0 + nnz]
            form = int(entry["FORM"]) if "FORM" in ident.dtype.names else 0
            out[name] = _mirror(a) if form == 6 and n_row == n_col else a
    return out


def write_h5(path, matrices: dict[str, np.ndarray]) -> None:
    """Write dense matrices in MSC Nastran's HDF5 matrix layout (see module docs)."""
    names, entries, pointers, data_rows, data_values = [], [], [], [], []
    col_pos = data_pos = 0
    for name, a in matrices.items():
        a = np.asarray(a, float)
        r, c = np.nonzero(a.T)  # column-major: r is the column, c the row
        counts = np.bincount(r, minlength=a.shape[1])
        pointers.append(data_pos + np.concatenate([[0], np.cumsum(counts)]))
        data_rows.append(c)
        data_values.append(a.T[r, c])
        entries.append((name.encode(), a.shape[0], a.shape[1], 2, col_pos, data_pos, len(c)))
        col_pos += a.shape[1] + 1
        data_pos += len(c)
        names.append(name)
    ident = np.array(entries, dtype=[("NAME", "S8"), ("ROW", "i8"), ("COLUMN", "i8"), ("FORM", "i8"),
                                     ("COLUMN_POS", "i8"), ("DATA_POS", "i8"), ("NON_ZERO", "i8")])
    check_overwrite(path, {H5_GROUP.strip("/").split("/")[0]}, overwrite=False, writer="write_h5")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        g = f.create_group(H5_GROUP)
        g["IDENTITY"] = ident
        g["COLUMN"] = np.array([(p,) for p in np.concatenate(pointers)], dtype=[("POSITION", "i8")])
        g["DATA"] = np.array(list(zip(np.concatenate(data_rows), np.concatenate(data_values))),
                             dtype=[("ROW", "i8"), ("VALUE", "f8")])


def read_op4(path) -> dict[str, np.ndarray]:
    _read = pynastran("op4.op4").read_op4

    out = {}
    for name, m in _read(str(path)).items():
        a = m.data.toarray() if hasattr(m.data, "toarray") else np.asarray(m.data)
        if np.iscomplexobj(a):
            raise ModelError(f"{path}: matrix {name} is complex; flexjax reads real matrices")
        out[name.strip()] = np.asarray(a, float)
    return out


def read_dmig(path, grid_ids: np.ndarray) -> dict[str, np.ndarray]:
    """DMIG cards of a punch file, placed in the g-set of `grid_ids`."""
    deck = safe_reader()
    deck.read_bdf(io.StringIO(deck_text([path])), punch=True, validate=False, xref=False)
    lookup = {int(g): i for i, g in enumerate(grid_ids)}
    n = 6 * len(grid_ids)

    def index(name, gc, which):
        g, c = int(gc[0]), int(gc[1]) if gc[1] is not None else 0
        if g not in lookup:
            raise ModelError(f"{path}: DMIG {name} {which} names grid {g}, which is not a GRID of the deck")
        if not 1 <= c <= 6:
            raise ModelError(f"{path}: DMIG {name} {which} grid {g} component {c}: only grid DOFs 1..6 are read")
        return 6 * lookup[g] + c - 1

    out = {}
    for name, d in deck.dmig.items():
        a = np.zeros((n, n))
        i = np.array([index(name, gc, "row") for gc in d.GCi])
        j = np.array([index(name, gc, "column") for gc in d.GCj])
        np.add.at(a, (i, j), np.asarray(d.Real, float))
        if d.is_complex:
            raise ModelError(f"{path}: DMIG {name} is complex; flexjax reads real matrices")
        out[name] = _mirror(a) if int(d.matrix_form) == 6 else a
    return out


def write_dmig(path, matrices: dict[str, np.ndarray], grid_ids) -> None:
    """Symmetric g-set matrices as DMIG cards (IFO 6, large field, double
    precision: 15 significant digits)."""
    print_card_16 = pynastran("bdf.field_writer_16").print_card_16

    lines = []
    grid_ids = np.asarray(grid_ids)
    for name, a in matrices.items():
        lines.append(print_card_16(["DMIG", name, 0, 6, 2, 0, None, None, None]))
        a = np.asarray(a, float)
        for col in range(a.shape[1]):
            rows = np.flatnonzero(a[col:, col]) + col  # the lower triangle
            if rows.size == 0:
                continue
            fields = ["DMIG", name, int(grid_ids[col // 6]), col % 6 + 1, None]
            for r in rows:
                fields += [int(grid_ids[r // 6]), r % 6 + 1, float(a[r, col]), None]
            lines.append(print_card_16(fields))
    Path(path).write_text("".join(lines))


def read_matrices(paths, grid_ids: np.ndarray) -> dict[str, np.ndarray]:
    """Matrices from one file or several (`.h5`, `.op4`, anything else read
    as DMIG punch cards), merged by name."""
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    out: dict[str, np.ndarray] = {}
    for p in map(Path, paths):
        if not p.is_file():
            raise FileNotFoundError(f"matrix file {p} does not exist")
        suffix = p.suffix.lower()
        if suffix in (".h5", ".hdf5"):
            out.update(read_h5(p))
        elif suffix == ".op4":
            out.update(read_op4(p))
        else:
            out.update(read_dmig(p, grid_ids))
    return out


def check_square(name: str, a: np.ndarray, grid_ids: np.ndarray, symmetric: bool = True) -> np.ndarray:
    """A g-set matrix: size `6 G` and (if `symmetric`) symmetric, or an
    error that names the matrix, the entry and its DOFs."""
    n = 6 * len(grid_ids)
    if a.shape != (n, n):
        raise ModelError(f"matrix {name} has shape {a.shape}, expected ({n}, {n}): 6 DOFs for each of the "
                         f"{len(grid_ids)} grids of the deck, in grid-id order (scalar points are not supported)")
    if not np.all(np.isfinite(a)):
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise ModelError(f"matrix {name}[{i}, {j}] = {a[i, j]}: values must be finite")
    if symmetric:
        scale = np.abs(a).max(initial=0.0)
        bad = np.abs(a - a.T) > 1e-9 * max(scale, 1e-300)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            g = np.asarray(grid_ids)
            raise ModelError(
                f"matrix {name} is not symmetric: entry (grid {g[i // 6]} {DOF_NAMES[i % 6]}, grid {g[j // 6]} "
                f"{DOF_NAMES[j % 6]}) = {a[i, j]:.6e}, its transpose {a[j, i]:.6e}")
    return a
