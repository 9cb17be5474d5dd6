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

from .._errors import ModelError
from ._deck import BASIC_TO_BODY, coordinate_axes


def skew(v) -> np.ndarray:
    """`sk(v)` with `sk(v) w = v x w` (numpy, preprocessing)."""
    x, y, z = np.asarray(v, float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def block_rotation(axes: np.ndarray) -> np.ndarray:
    """`blockdiag(R_i, R_i)` over grids `(6G, 6G)` from `R (G, 3, 3)`."""
    g = axes.shape[0]
    out = np.zeros((6 * g, 6 * g))
    for k in range(2):
        for i in range(g):
            out[6 * i + 3 * k:6 * i + 3 * k + 3, 6 * i + 3 * k:6 * i + 3 * k + 3] = axes[i]
    return out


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


def reduction(deck, grid_ids, position_basic, dependents, GM=None, GM_axes=None) -> tuple[np.ndarray, np.ndarray]:
    """`T (6G, 6N)` in basic, `u_g = T u_n`, and the rows of the independent
    grids. `GM (6M, 6N)` from the matrix file is used where given (in the
    grids' CD systems, `GM_axes = (R_m, R_n)`), else the RBE2 cards."""
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    indep = np.array([i for i, g in enumerate(grid_ids) if int(g) not in dependents], dtype=np.int64)
    dep = np.array([i for i, g in enumerate(grid_ids) if int(g) in dependents], dtype=np.int64)
    col = {int(i): k for k, i in enumerate(indep)}
    G, N = len(grid_ids), len(indep)
    T = np.zeros((6 * G, 6 * N))
    for k, i in enumerate(indep):
        T[6 * i:6 * i + 6, 6 * k:6 * k + 6] = np.eye(6)
    if GM is not None:
        if GM.shape != (6 * len(dep), 6 * N):
            raise ModelError(f"matrix GM has shape {GM.shape}, expected ({6 * len(dep)}, {6 * N}): "
                             f"{len(dep)} dependent grids of the rigid elements x {N} independent grids, 6 DOFs each")
        R_m, R_n = GM_axes
        GM_b = block_rotation(R_m) @ GM @ block_rotation(R_n).T
        for a, i in enumerate(dep):
            T[6 * i:6 * i + 6] = GM_b[6 * a:6 * a + 6]
        return T, indep
    for i in dep:
        g = int(grid_ids[i])
        if dependents[g][2] is None:
            card, eid, _ = dependents[g]
            raise ModelError(f"{card} {eid}: without the matrix GM, flexjax builds only RBE2 constraints; "
                             "give matrices= with GM from the Nastran run")
        n = row[independent_of(dependents, g)]
        arm = position_basic[i] - position_basic[n]
        block = np.eye(6)
        block[:3, 3:] = -skew(arm)
        T[6 * i:6 * i + 6, 6 * col[n]:6 * col[n] + 6] = block
    return T, indep


def card_mass_matrix(deck, grid_ids, position_basic, grid_axes) -> np.ndarray:
    """The g-set mass matrix in basic from CONM2, CONM1 and CMASS2 cards."""
    row = {int(g): i for i, g in enumerate(np.asarray(grid_ids))}
    M = np.zeros((6 * len(row), 6 * len(row)))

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
            block = np.block([[m * np.eye(3), -m * sk], [m * sk, J + m * sk.T @ sk]])
            M[6 * i:6 * i + 6, 6 * i:6 * i + 6] += block
        elif e.type == "CONM1":
            i = grid_row("CONM1", eid, e.nid, "G")
            _, R = coordinate_axes(deck, e.cid, f"CONM1 {eid} field CID")
            G = np.kron(np.eye(2), R)
            M[6 * i:6 * i + 6, 6 * i:6 * i + 6] += G @ np.asarray(e.mass_matrix, float) @ G.T
        elif e.type == "CMASS2":
            v = np.zeros(6 * len(row))
            for g, c, sign in ((e.nodes[0], e.c1, 1.0), (e.nodes[1], e.c2, -1.0)):
                if g in (None, 0):
                    continue
                i = grid_row("CMASS2", eid, g, "G1" if sign > 0 else "G2")
                c = int(c)
                if not 1 <= c <= 6:
                    raise ModelError(f"CMASS2 {eid}: component {c} must be 1..6")
                local = np.zeros(6)
                local[c - 1] = 1.0
                v[6 * i:6 * i + 6] += sign * np.kron(np.eye(2), grid_axes[i]) @ local
            M += float(e.mass) * np.outer(v, v)
        else:
            raise ModelError(f"{e.type} {eid}: mass card not supported (CONM2, CONM1, CMASS2 are)")
    return M


class NotLumped(ValueError):
    """The mass matrix is not one mass element per grid (the message says where)."""


def lumped_elements(M: np.ndarray, grid_ids, rtol: float = 1e-10):
    """`(mass (N,), offset (N, 3), inertia (N, 3, 3))` of a block-diagonal
    grid mass matrix (body axes); `NotLumped` naming the grids it couples or
    the grid whose block is no rigid mass element."""
    n = len(grid_ids)
    blocks = M.reshape(n, 6, n, 6)
    scale = max(np.abs(M).max(initial=0.0), 1e-300)
    off = np.abs(blocks).max(axis=(1, 3)) * (1 - np.eye(n)) > rtol * scale
    if off.any():
        i, j = np.argwhere(off)[0]
        raise NotLumped(f"the mass matrix couples grids {grid_ids[i]} and {grid_ids[j]}")
    diag = blocks[np.arange(n), :, np.arange(n), :]  # (N, 6, 6)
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


def to_body(a: np.ndarray) -> np.ndarray:
    """A matrix on grid DOFs (6N, 6N) from basic to body axes."""
    c = np.kron(np.eye(a.shape[0] // 3), BASIC_TO_BODY)
    return c @ a @ c


