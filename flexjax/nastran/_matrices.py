"""Nastran matrices: MSC HDF5 matrix output, OP4 and DMIG punch files.

All three come back as `scipy.sparse.csc_array` float64 matrices by name
(`KGG`, `MGG`, `GM`, ...): a production deck's g-set has tens of thousands
of DOFs and some tens of entries per row, and is never made dense here.
HDF5 and OP4 matrices are in Nastran's internal order: grids by ascending
id, six DOFs each (flexjax reads models without scalar points, so that is
the g-set order); DMIG entries name their grid and component and are placed
into that order here. A symmetric matrix stored as one triangle (DMIG
`IFO = 6`, HDF5 form 6) is mirrored.

The HDF5 layout (MSC Nastran `HDF5OUT MTX YES`, matrices sent with
`CRDB_MTX`) is column-compressed in `/NASTRAN/RESULT/MATRIX/GENERAL`:
`IDENTITY` (one row per matrix: `NAME`, `ROW`, `COLUMN`, `FORM`,
`COLUMN_POS`, `DATA_POS`, `NON_ZERO`), `COLUMN/POSITION` (column pointers)
and `DATA/{ROW, VALUE}`: the arrays of a CSC matrix. `write_matrices_h5`
writes the same layout.
"""

import io
from pathlib import Path

import h5py
import numpy as np
import scipy.sparse

from .._errors import ModelError
from .._files import atomic_path, check_overwrite
from ._compat import pynastran
from ._source import deck_text, safe_reader

H5_GROUP = "NASTRAN/RESULT/MATRIX/GENERAL"
DOF_NAMES = ("T1", "T2", "T3", "R1", "R2", "R3")


def _mirror(a):
    """Complete a symmetric matrix stored as one triangle."""
    lower, upper = scipy.sparse.tril(a, -1), scipy.sparse.triu(a, 1)
    if lower.nnz and upper.nnz:
        return a
    return scipy.sparse.csc_array(a + (lower + upper).T)


def h5_sizes(path) -> dict[str, tuple[int, int, int]]:
    """`{name: (rows, columns, nonzeros)}` of an HDF5 matrix file, read from
    its IDENTITY table alone (for a size check before the data)."""
    with h5py.File(path, "r") as f:
        if H5_GROUP not in f:
            return {}
        return {_name(e["NAME"]): (int(e["ROW"]), int(e["COLUMN"]), int(e["NON_ZERO"]))
                for e in f[H5_GROUP]["IDENTITY"][()]}


def _name(raw) -> str:
    return raw.decode().strip() if isinstance(raw, bytes) else str(raw).strip()


def read_h5(path) -> dict[str, scipy.sparse.csc_array]:
    with h5py.File(path, "r") as f:
        if H5_GROUP not in f:
            raise ModelError(f"{path}: no /{H5_GROUP} group; write the matrices with HDF5OUT MTX YES and CRDB_MTX")
        g = f[H5_GROUP]
        ident = g["IDENTITY"][()]
        position = g["COLUMN"]["POSITION"][()]
        rows, values = g["DATA"]["ROW"][()], g["DATA"]["VALUE"][()]
        out = {}
        for entry in ident:
            name = _name(entry["NAME"])
            n_row, n_col = int(entry["ROW"]), int(entry["COLUMN"])
            col0, data0, nnz = int(entry["COLUMN_POS"]), int(entry["DATA_POS"]), int(entry["NON_ZERO"])
            ptr = position[col0:col0 + n_col + 1] - data0
            if ptr.shape != (n_col + 1,) or ptr[0] != 0 or ptr[-1] != nnz or np.any(np.diff(ptr) < 0):
                raise ModelError(f"{path}: matrix {name}: column pointers do not match NON_ZERO = {nnz}")
            r = rows[data0:data0 + nnz]
            if nnz and (r.min() < 0 or r.max() >= n_row):
                raise ModelError(f"{path}: matrix {name}: a row index is outside 0..{n_row - 1}")
            a = scipy.sparse.csc_array((values[data0:data0 + nnz].astype(float), r, ptr), shape=(n_row, n_col))
            a.sum_duplicates()
            form = int(entry["FORM"]) if "FORM" in ident.dtype.names else 0
            out[name] = _mirror(a) if form == 6 and n_row == n_col else a
    return out


def write_h5(path, matrices: dict) -> None:
    """Write matrices (dense arrays or `scipy.sparse`) in MSC Nastran's HDF5
    matrix layout (see module docs)."""
    entries, pointers, data_rows, data_values = [], [], [], []
    col_pos = data_pos = 0
    for name, a in matrices.items():
        a = scipy.sparse.csc_array(a, dtype=float)
        a.sum_duplicates()
        a.eliminate_zeros()
        a.sort_indices()
        pointers.append(data_pos + a.indptr.astype(np.int64))
        data_rows.append(a.indices.astype(np.int64))
        data_values.append(a.data)
        entries.append((name.encode(), a.shape[0], a.shape[1], 2, col_pos, data_pos, a.nnz))
        col_pos += a.shape[1] + 1
        data_pos += a.nnz
    ident = np.array(entries, dtype=[("NAME", "S8"), ("ROW", "i8"), ("COLUMN", "i8"), ("FORM", "i8"),
                                     ("COLUMN_POS", "i8"), ("DATA_POS", "i8"), ("NON_ZERO", "i8")])
    position = np.zeros(col_pos, dtype=[("POSITION", "i8")])
    position["POSITION"] = np.concatenate(pointers)
    data = np.zeros(data_pos, dtype=[("ROW", "i8"), ("VALUE", "f8")])
    data["ROW"], data["VALUE"] = np.concatenate(data_rows), np.concatenate(data_values)
    check_overwrite(path, {H5_GROUP.strip("/").split("/")[0]}, overwrite=False, writer="write_h5")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        g = f.create_group(H5_GROUP)
        g["IDENTITY"] = ident
        g["COLUMN"] = position
        g["DATA"] = data


def read_op4(path) -> dict[str, scipy.sparse.csc_array]:
    _read = pynastran("op4.op4").read_op4

    out = {}
    for name, m in _read(str(path)).items():
        a = m.data
        if np.iscomplexobj(a.data if scipy.sparse.issparse(a) else a):
            raise ModelError(f"{path}: matrix {name} is complex; flexjax reads real matrices")
        out[name.strip()] = scipy.sparse.csc_array(a, dtype=float)
    return out


def read_dmig(path, grid_ids: np.ndarray) -> dict[str, scipy.sparse.csc_array]:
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
        if d.is_complex:
            raise ModelError(f"{path}: DMIG {name} is complex; flexjax reads real matrices")
        i = np.array([index(name, gc, "row") for gc in d.GCi], dtype=np.int64)
        j = np.array([index(name, gc, "column") for gc in d.GCj], dtype=np.int64)
        a = scipy.sparse.csc_array((np.asarray(d.Real, float), (i, j)), shape=(n, n))  # duplicates summed
        out[name] = _mirror(a) if int(d.matrix_form) == 6 else a
    return out


def write_dmig(path, matrices: dict, grid_ids) -> None:
    """Symmetric g-set matrices (dense or `scipy.sparse`) as DMIG cards
    (IFO 6, large field, double precision: 15 significant digits)."""
    print_card_16 = pynastran("bdf.field_writer_16").print_card_16

    lines = []
    grid_ids = np.asarray(grid_ids)
    for name, a in matrices.items():
        lines.append(print_card_16(["DMIG", name, 0, 6, 2, 0, None, None, None]))
        lower = scipy.sparse.csc_array(scipy.sparse.tril(scipy.sparse.csc_array(a, dtype=float)))
        lower.eliminate_zeros()
        lower.sort_indices()
        for col in range(lower.shape[1]):
            start, end = lower.indptr[col], lower.indptr[col + 1]
            if start == end:
                continue
            fields = ["DMIG", name, int(grid_ids[col // 6]), col % 6 + 1, None]
            for r, v in zip(lower.indices[start:end], lower.data[start:end]):
                fields += [int(grid_ids[r // 6]), int(r) % 6 + 1, float(v), None]
            lines.append(print_card_16(fields))
    Path(path).write_text("".join(lines))


def read_matrices(paths, grid_ids: np.ndarray) -> dict[str, scipy.sparse.csc_array]:
    """Matrices from one file or several (`.h5`, `.op4`, anything else read
    as DMIG punch cards), merged by name, as `scipy.sparse.csc_array`."""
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


# Bytes per stored value of the text formats: a DMIG large-field entry (grid, component, value) is
# 48 characters, an OP4 text value at least 16.
_TEXT_BYTES = {".op4": 16}
_DMIG_BYTES = 48


def stored_entries(paths) -> int:
    """About how many values the matrix files hold, before any is read:
    exact for HDF5 (its IDENTITY table), from the file size for text."""
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    total = 0
    for p in map(Path, paths):
        if not p.is_file():
            continue  # read_matrices names it
        suffix = p.suffix.lower()
        if suffix in (".h5", ".hdf5"):
            total += sum(nnz for _, _, nnz in h5_sizes(p).values())
        else:
            total += p.stat().st_size // _TEXT_BYTES.get(suffix, _DMIG_BYTES)
    return total


def check_square(name: str, a, grid_ids: np.ndarray, symmetric: bool = True) -> scipy.sparse.csc_array:
    """A g-set matrix (sparse): size `6 G` and (if `symmetric`) symmetric,
    or an error that names the matrix, the entry and its DOFs."""
    n = 6 * len(grid_ids)
    a = scipy.sparse.csc_array(a, dtype=float)
    if a.shape != (n, n):
        raise ModelError(f"matrix {name} has shape {a.shape}, expected ({n}, {n}): 6 DOFs for each of the "
                         f"{len(grid_ids)} grids of the deck, in grid-id order (scalar points are not supported)")
    coo = a.tocoo()
    bad = ~np.isfinite(coo.data)
    if bad.any():
        k = int(np.argmax(bad))
        raise ModelError(f"matrix {name}[{coo.row[k]}, {coo.col[k]}] = {coo.data[k]}: values must be finite")
    if symmetric:
        scale = float(np.abs(coo.data).max(initial=0.0))
        diff = (a - a.T).tocoo()
        bad = np.abs(diff.data) > 1e-9 * max(scale, 1e-300)
        if bad.any():
            r, c = diff.row[bad], diff.col[bad]
            k = int(np.lexsort((c, r))[0])  # the first in row-major order
            i, j = int(r[k]), int(c[k])
            g = np.asarray(grid_ids)
            raise ModelError(
                f"matrix {name} is not symmetric: entry (grid {g[i // 6]} {DOF_NAMES[i % 6]}, grid {g[j // 6]} "
                f"{DOF_NAMES[j % 6]}) = {a[i, j]:.6e}, its transpose {a[j, i]:.6e}")
    return a
