"""From Nastran's g-set to flexjax's grids: rigid elements, mass, axes.

1. Every g-set matrix is turned from the grids' displacement systems (CD)
   to basic: `K_b = G K G'`, `G = blockdiag(R_cd, R_cd)` per grid.
2. The dependent DOFs of rigid elements (the m-set) are removed with
   `u_g = T u_n`, `T = [I; GM]` in g-set order: `K_nn = T'KT`,
   `M_nn = T'MT`. `GM` comes from the matrix file or, for `RBE2`, from the
   cards: a dependent grid `d` of independent grid `n` moves rigidly,
   `u_d = u_n + theta_n x (r_d - r_n)`, `theta_d = theta_n`. flexjax's
   grids have six DOFs, so a rigid element must take all six DOFs of its
   dependent grids (`CM = 123456`; RBE3 `REFC = 123456`).
3. Basic to body axes, `C = diag(-1, 1, -1)` on translations and rotations.
4. A block-diagonal `M_nn` (lumped masses; an RBE2 carries its dependent
   masses to its independent grid as offset masses) is exactly a mass
   element per grid: `m = M_tt / I`, `s` from `M_rt = m sk(s)`,
   `J = M_rr - m sk(s)' sk(s)` (the inverse of `flexjax.mass_matrix`).
"""

import numpy as np
import scipy.sparse

from .._errors import ModelError
from ._deck import BASIC_TO_BODY, coordinate_axes


def skew(v) -> np.ndarray:
    """`sk(v)` with `sk(v) w = v x w` (numpy, preprocessing)."""
    x, y, z = np.asarray(v, float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def block_rotation(axes: np.ndarray) -> scipy.sparse.csc_array:
    """`blockdiag(R_i, R_i)` over grids `(6G, 6G)` from `R (G, 3, 3)`, sparse."""
    g = axes.shape[0]
    blocks = np.repeat(np.asarray(axes, float), 2, axis=0)  # (2G, 3, 3): translations, rotations of each grid
    return scipy.sparse.bsr_array((blocks, np.arange(2 * g), np.arange(2 * g + 1)), shape=(6 * g, 6 * g)).tocsc()


def dependent_grids(deck, grid_ids) -> dict[int, tuple[str, int, int | None]]:
    """`{dependent grid: (card, element id, independent grid or None)}` of
    the rigid elements (RBE2: its independent grid; RBE3: None)."""
    known = set(int(g) for g in grid_ids)
    out: dict[int, tuple[str, int, int | None]] = {}

    def add(d, card, eid, n):
        if d not in known:
            raise ModelError(f"{card} {eid}: dependent grid {d} is not a GRID of the deck")
        if d in out:
            raise ModelError(f"{card} {eid}: grid {d} is already dependent on {out[d][0]} {out[d][1]}")
        out[d] = (card, eid, n)

    for eid, e in sorted(deck.rigid_elements.items()):
        if e.type == "RBE2":
            if e.gn not in known:
                raise ModelError(f"RBE2 {eid} field GN: grid {e.gn} is not a GRID of the deck")
            if "".join(sorted(str(e.cm))) != "123456":
                raise ModelError(f"RBE2 {eid} field CM = {e.cm}: flexjax removes whole grids; give CM = 123456 "
                                 "(or reduce the deck with Nastran and read its matrices on the independent grids)")
            for d in e.Gmi:
                add(int(d), "RBE2", eid, int(e.gn))
        elif e.type == "RBE3":
            if "".join(sorted(str(e.refc))) != "123456":
                raise ModelError(f"RBE3 {eid} field REFC = {e.refc}: flexjax removes whole grids; give REFC = 123456")
            if e.Gmi:
                raise ModelError(f"RBE3 {eid}: UM grids (fields GMi) are not supported")
            add(int(e.refgrid), "RBE3", eid, None)
        else:
            raise ModelError(f"{e.type} {eid}: rigid element type not supported (RBE2, RBE3 are)")
    return out


def independent_of(dependents, g: int) -> int:
    """The independent grid an RBE2 chain ends in."""
    seen = []
    while g in dependents:
        card, eid, n = dependents[g]
        if n is None:
            raise ModelError(f"grid {g} depends on {card} {eid}, which is not rigid: it has no single independent grid")
        if g in seen:
            raise ModelError(f"RBE2 chain through grids {seen} is circular")
        seen.append(g)
        g = n
    return g


def reduction(deck, grid_ids, position_basic, dependents, GM=None, GM_axes=None):
    """`T (6G, 6N)` in basic (sparse), `u_g = T u_n`, and the rows of the
    independent grids. `GM (6M, 6N)` from the matrix file is used where given
    (in the grids' CD systems, `GM_axes = (R_m, R_n)`), else the RBE2 cards."""
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    is_dep = np.array([int(g) in dependents for g in grid_ids], dtype=bool)
    indep, dep = np.flatnonzero(~is_dep), np.flatnonzero(is_dep)
    col = {int(i): k for k, i in enumerate(indep)}
    G, N = len(grid_ids), len(indep)
    # The independent grids' identity blocks: u_g[6 i + c] = u_n[6 k + c].
    eye_rows = (6 * indep[:, None] + np.arange(6)).ravel()
    eye_cols = np.arange(6 * N)
    identity = scipy.sparse.csc_array((np.ones(6 * N), (eye_rows, eye_cols)), shape=(6 * G, 6 * N))
    if GM is not None:
        if GM.shape != (6 * len(dep), 6 * N):
            raise ModelError(f"matrix GM has shape {GM.shape}, expected ({6 * len(dep)}, {6 * N}): "
                             f"{len(dep)} dependent grids of the rigid elements x {N} independent grids, 6 DOFs each")
        R_m, R_n = GM_axes
        GM_b = (block_rotation(R_m) @ scipy.sparse.csc_array(GM) @ block_rotation(R_n).T).tocoo()
        dep_dof = (6 * dep[:, None] + np.arange(6)).ravel()
        placed = scipy.sparse.csc_array((GM_b.data, (dep_dof[GM_b.row], GM_b.col)), shape=(6 * G, 6 * N))
        return scipy.sparse.csc_array(identity + placed), indep
    blocks, block_rows, block_cols = [], [], []
    for i in dep:
        g = int(grid_ids[i])
        if dependents[g][2] is None:
            card, eid, _ = dependents[g]
            raise ModelError(f"{card} {eid}: without the matrix GM, flexjax builds only RBE2 constraints; "
                             "give matrices= with GM from the Nastran run")
        n = row[independent_of(dependents, g)]
        block = np.eye(6)
        block[:3, 3:] = -skew(position_basic[i] - position_basic[n])
        blocks.append(block)
        block_rows.append(6 * i)
        block_cols.append(6 * col[n])
    if not blocks:
        return identity, indep
    r, c = np.broadcast_arrays(np.array(block_rows)[:, None, None] + np.arange(6)[:, None],
                               np.array(block_cols)[:, None, None] + np.arange(6)[None, :])  # (B, 6, 6) each
    rigid = scipy.sparse.csc_array((np.array(blocks).ravel(), (r.ravel(), c.ravel())), shape=(6 * G, 6 * N))
    return scipy.sparse.csc_array(identity + rigid), indep


def carriers(grid_ids, dependents, model_rows) -> np.ndarray:
    """Per grid of the deck, the index into `model_rows` of the model grid
    that carries its loads and motion: itself where it is a model grid, else
    the independent grid its RBE2 chain ends in; -1 for an RBE3 reference
    grid that is not a model grid (it carries nothing of its own)."""
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    at = {int(r): k for k, r in enumerate(model_rows)}
    out = np.full(len(grid_ids), -1, dtype=np.int64)
    for i, g in enumerate(grid_ids):
        if i in at:
            out[i] = at[i]
        elif dependents[int(g)][2] is not None:
            out[i] = at[row[independent_of(dependents, int(g))]]
    return out


def cluster_members(dependents) -> dict[int, list[int]]:
    """`{independent grid: [its RBE2-dependent grids]}` (chains followed)."""
    out: dict[int, list[int]] = {}
    for g, (_, _, n) in sorted(dependents.items()):
        if n is not None:
            out.setdefault(independent_of(dependents, g), []).append(g)
    return out


def lumping(T, model_rows: np.ndarray, indep_rows: np.ndarray):
    """`(T_m (6G, 6M), E (6M, 6N))`, sparse: the deck's motion from the model
    grids' (`u_g = T_m u_m`) and the model grids' from the independent ones
    (`u_m = E u_n`, so `T_m E = T`). The model grids are the independent
    grids and the dependent grids kept as grids of their own (`model_rows`,
    ascending); every other dependent grid rides on its independent grid,
    so `T_m' M T_m` lumps its mass there and keeps the kept grids' apart."""
    G, N, n_model = T.shape[0] // 6, len(indep_rows), len(model_rows)
    at = {int(r): k for k, r in enumerate(model_rows)}
    kept = np.setdiff1d(model_rows, indep_rows)
    dofs = lambda rows: (6 * np.asarray(rows, dtype=np.int64)[:, None] + np.arange(6)).ravel()
    Q = scipy.sparse.csc_array((np.ones(6 * N), (dofs(np.arange(N)), dofs([at[int(r)] for r in indep_rows]))),
                               shape=(6 * N, 6 * n_model))  # u_n = Q u_m
    free = np.ones(6 * G)
    free[dofs(kept)] = 0.0
    J = scipy.sparse.csc_array((np.ones(6 * len(kept)), (dofs(kept), dofs([at[int(r)] for r in kept]))),
                               shape=(6 * G, 6 * n_model))
    T_m = scipy.sparse.csc_array(scipy.sparse.diags_array(free) @ T @ Q + J)
    return T_m, scipy.sparse.csc_array(scipy.sparse.csr_array(T)[dofs(model_rows)])


def card_mass_matrix(deck, grid_ids, position_basic, grid_axes) -> scipy.sparse.csc_array:
    """The g-set mass matrix in basic from CONM2, CONM1 and CMASS2 cards (sparse)."""
    row = {int(g): i for i, g in enumerate(np.asarray(grid_ids))}
    n = 6 * len(row)
    values, rows, cols = [], [], []

    def add(dofs_a, dofs_b, block):
        values.append(np.asarray(block, float).ravel())
        rows.append(np.repeat(dofs_a, len(dofs_b)))
        cols.append(np.tile(dofs_b, len(dofs_a)))

    def grid_row(card, eid, g, field):
        if int(g) not in row:
            raise ModelError(f"{card} {eid} field {field}: grid {g} is not a GRID of the deck")
        return row[int(g)]

    for eid, e in sorted(deck.masses.items()):
        if e.type == "CONM2":
            i = grid_row("CONM2", eid, e.nid, "G")
            if e.cid == -1:
                s = np.asarray(e.X, float) - position_basic[i]
                R = np.eye(3)
            else:
                _, R = coordinate_axes(deck, e.cid, f"CONM2 {eid} field CID")
                s = R @ np.asarray(e.X, float)
            I11, I21, I22, I31, I32, I33 = np.asarray(e.I, float)
            J = R @ np.array([[I11, -I21, -I31], [-I21, I22, -I32], [-I31, -I32, I33]]) @ R.T
            sk = skew(s)
            m = float(e.mass)
            dofs = 6 * i + np.arange(6)
            add(dofs, dofs, np.block([[m * np.eye(3), -m * sk], [m * sk, J + m * sk.T @ sk]]))
        elif e.type == "CONM1":
            i = grid_row("CONM1", eid, e.nid, "G")
            _, R = coordinate_axes(deck, e.cid, f"CONM1 {eid} field CID")
            G = np.kron(np.eye(2), R)
            dofs = 6 * i + np.arange(6)
            add(dofs, dofs, G @ np.asarray(e.mass_matrix, float) @ G.T)
        elif e.type == "CMASS2":
            dofs, v = [], []
            for g, c, sign in ((e.nodes[0], e.c1, 1.0), (e.nodes[1], e.c2, -1.0)):
                if g in (None, 0):
                    continue
                i = grid_row("CMASS2", eid, g, "G1" if sign > 0 else "G2")
                c = int(c)
                if not 1 <= c <= 6:
                    raise ModelError(f"CMASS2 {eid}: component {c} must be 1..6")
                local = np.zeros(6)
                local[c - 1] = 1.0
                dofs.append(6 * i + np.arange(6))
                v.append(sign * np.kron(np.eye(2), grid_axes[i]) @ local)
            if dofs:
                dofs, v = np.concatenate(dofs), np.concatenate(v)
                add(dofs, dofs, float(e.mass) * np.outer(v, v))
        else:
            raise ModelError(f"{e.type} {eid}: mass card not supported (CONM2, CONM1, CMASS2 are)")
    if not values:
        return scipy.sparse.csc_array((n, n))
    return scipy.sparse.csc_array((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


class NotLumped(ValueError):
    """The mass matrix is not one mass element per grid (the message says where)."""


def lumped_elements(M, grid_ids, rtol: float = 1e-10):
    """`(mass (N,), offset (N, 3), inertia (N, 3, 3))` of a block-diagonal
    grid mass matrix (body axes, dense or sparse); `NotLumped` naming the
    grids it couples or the grid whose block is no rigid mass element."""
    n = len(grid_ids)
    coo = scipy.sparse.coo_array(M)
    coo.sum_duplicates()
    scale = max(float(np.abs(coo.data).max(initial=0.0)), 1e-300)
    a, b = coo.row // 6, coo.col // 6
    off = (a != b) & (np.abs(coo.data) > rtol * scale)
    if off.any():
        k = int(np.argmax(off))
        raise NotLumped(f"the mass matrix couples grids {grid_ids[a[k]]} and {grid_ids[b[k]]}")
    on = a == b
    diag = np.zeros((n, 6, 6))
    np.add.at(diag, (a[on], coo.row[on] % 6, coo.col[on] % 6), coo.data[on])
    mass = np.trace(diag[:, :3, :3], axis1=1, axis2=2) / 3
    offset = np.zeros((n, 3))
    inertia = np.zeros((n, 3, 3))
    for i in range(n):
        b, m = diag[i], mass[i]
        tol = rtol * max(np.abs(b).max(), 1e-300)
        if np.abs(b[:3, :3] - m * np.eye(3)).max() > tol:
            raise NotLumped(f"grid {grid_ids[i]}: its translational mass {np.diag(b[:3, :3])} differs in x, y, z")
        msk = b[3:, :3]
        if m > 0:
            sk = msk / m
            if np.abs(sk + sk.T).max() > tol / m:
                raise NotLumped(f"grid {grid_ids[i]}: its translation-rotation mass block is not m sk(s)")
            offset[i] = [sk[2, 1], sk[0, 2], sk[1, 0]]
        elif np.abs(msk).max() > tol:
            raise NotLumped(f"grid {grid_ids[i]}: no mass but a translation-rotation coupling")
        s = skew(offset[i])
        inertia[i] = b[3:, 3:] - m * s.T @ s
        inertia[i] = 0.5 * (inertia[i] + inertia[i].T)
    return mass, offset, inertia


def to_body(a):
    """A matrix on grid DOFs (6N, 6N) from basic to body axes (dense or sparse, kept so)."""
    c = scipy.sparse.diags_array(np.tile(np.diag(BASIC_TO_BODY), a.shape[0] // 3))
    out = c @ a @ c
    return scipy.sparse.csc_array(out) if scipy.sparse.issparse(a) else np.asarray(out)
