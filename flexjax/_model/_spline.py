"""Spline between aerodynamic points and structural grids: rigid arms.

Each aerodynamic point k (a panel's load or control point) is carried by one
structural grid g(k) through a rigid arm `d_k = x_k - x_g`:

    u_k = u_g + theta_g x d_k,   theta_k = theta_g            (displacements)
    F_g = sum_k F_k,   M_g = sum_k (M_k + d_k x F_k)          (loads, T_kg')

Why rigid arms: flexjax's structures are stick models, whose grids lie on
elastic axes; a surface (thin-plate) spline through colinear grids is
singular, and the beam's own rotations are what carry a chordwise offset
(torsion) to the panels. The rigid-arm spline transfers total force and
moment exactly and reproduces rigid-body motion exactly (both are tested),
because it is the virtual-work transpose of a rigid motion.

Each panel is carried by the nearest candidate grid measured across the
span only (the "spanwise" coordinates of `metric`), so that chordwise strips
of panels ride on one beam node.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._geometry import cross, skew


class RigidSpline(eqx.Module):
    """Rigid-arm spline of K aerodynamic points: `grid (K,)` row of the
    carrying structural grid, `arm (K, 3)` [m] from the grid to the point."""

    grid: Int[Array, " K"]
    arm: Float[Array, "K 3"]

    def displacements(self, u_g: Float[Array, "N 6"]) -> Float[Array, "K 6"]:
        """Point translations and rotations from grid displacements (N, 6)."""
        u = u_g[self.grid]
        return jnp.concatenate([u[:, :3] + cross(u[:, 3:], self.arm), u[:, 3:]], axis=1)

    def grid_loads(self, p_k: Float[Array, "K 6"], n_grids: int) -> Float[Array, "N 6"]:
        """Grid forces and moments (N, 6) from point forces and moments (K, 6)."""
        moments = p_k[:, 3:] + cross(self.arm, p_k[:, :3])
        loads = jnp.concatenate([p_k[:, :3], moments], axis=1)
        return jnp.zeros((n_grids, 6), dtype=p_k.dtype).at[self.grid].add(loads)

    def matrix(self, n_grids: int) -> Float[Array, "kdof dof"]:
        """Dense `T_kg` with `u_k = T_kg u_g` (and `P_g = T_kg' P_k`)."""
        k = self.grid.shape[0]
        block = jnp.concatenate(
            [jnp.concatenate([jnp.broadcast_to(jnp.eye(3), (k, 3, 3)), -skew(self.arm)], 2),
             jnp.concatenate([jnp.zeros((k, 3, 3)), jnp.broadcast_to(jnp.eye(3), (k, 3, 3))], 2)],
            1,
        )  # (K, 6, 6)
        onehot = jnp.eye(n_grids)[self.grid]  # (K, N)
        return jnp.einsum("kab,kn->kanb", block, onehot).reshape(6 * k, 6 * n_grids)


def rigid_spline(
    points: Float[Array, "K 3"],
    grid_positions: Float[Array, "N 3"],
    candidates: list[np.ndarray],
    point_group: np.ndarray,
    metric: list[np.ndarray],
) -> RigidSpline:
    """Attach each point to its nearest candidate grid.

    **Arguments:** `points` [m]; `grid_positions` [m]; `candidates[g]` rows of
    the grids that may carry points of group g; `point_group (K,)` each
    point's group; `metric[g]` weights of x, y, z in the distance (e.g.
    `(0, 1, 1)` to measure across the span of a wing).
    """
    points = np.asarray(points)
    grids = np.asarray(grid_positions)
    owner = np.empty(len(points), dtype=np.int64)
    for g, rows in enumerate(candidates):
        sel = np.flatnonzero(point_group == g)
        if sel.size == 0:
            continue
        d = (points[sel, None, :] - grids[None, rows, :]) * np.asarray(metric[g])
        owner[sel] = np.asarray(rows)[np.argmin(np.sum(d * d, axis=2), axis=1)]
    return RigidSpline(jnp.asarray(owner), jnp.asarray(points - grids[owner]))
