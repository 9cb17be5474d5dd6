"""Monitoring stations: integrated (cut) loads.

A station cuts the structure at one element. Its loads are the sum of the
nodal loads on the outboard side (the side without the root grid) moved to
the station point, in the station's axes:

    F_s = T_s sum_{i out} F_i,     M_s = T_s sum_{i out} (M_i + (r_i - x_s) x F_i)

with undeformed grid positions `r_i` (linear structure). Components are
(Fx, Fy, Fz, Mx, My, Mz) [N, N m]; `T_s` rows are the station axes in body
axes (identity: body axes).
"""

from collections.abc import Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._geometry import skew

COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


class Stations(eqx.Module):
    """`point (S, 3)` [m], `axes (S, 3, 3)` (rows: station x, y, z in body
    axes), `outboard (S, N)` 1 for grids on the outboard side, `names`."""

    point: Float[Array, "S 3"]
    axes: Float[Array, "S 3 3"]
    outboard: Float[Array, "S N"]
    names: tuple[str, ...] = eqx.field(static=True)

    @property
    def n_stations(self) -> int:
        return self.point.shape[0]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no station {name!r}") from None

    def matrix(self, positions: Float[Array, "N 3"]) -> Float[Array, "S 6 N 6"]:
        """The cut loads per unit nodal load, `W (S, 6, N, 6)`: the
        module's sums as one linear map, `[T_s, 0; T_s [r_i - x_s]x, T_s]`
        on the outboard grids, at grid positions (N, 3) [m]."""
        arm = positions[None, :, :] - self.point[:, None, :]  # (S, N, 3)
        cross = skew(arm)  # (r - x) x F = cross @ F
        T = self.axes[:, None] * self.outboard[:, :, None, None]  # (S, N, 3, 3)
        zero = jnp.zeros_like(T)
        W = jnp.concatenate([jnp.concatenate([T, zero], axis=3),
                             jnp.concatenate([T @ cross, T], axis=3)], axis=2)  # (S, N, 6, 6)
        return jnp.moveaxis(W, 2, 1)

    def loads(self, positions: Float[Array, "N 3"], nodal: Float[Array, "N 6"]) -> Float[Array, "S 6"]:
        """Cut loads (S, 6) from nodal loads (N, 6) at grid positions (N, 3)."""
        return jnp.einsum("scnk,nk->sc", self.matrix(positions), nodal)

    def history(self, positions, nodal: Float[Array, "T N 6"]) -> Float[Array, "T S 6"]:
        """`loads` at every time: one product with `matrix` (the sums over
        the grids' arms at each time step would build S x N x 3 arrays per
        output time)."""
        return jnp.einsum("scnk,tnk->tsc", self.matrix(positions), nodal)


def stations_from_cuts(
    n_grids: int, connectivity: np.ndarray, positions: np.ndarray, cuts: Sequence[tuple[str, int | np.integer]],
    root: int | np.integer, axes: np.ndarray | None = None,
) -> Stations:
    """Stations cutting the element graph.

    **Arguments:** `n_grids`; element `connectivity (E, 2)` (grid rows);
    grid `positions (N, 3)`; `cuts` as `(name, element index)`; `root` the
    grid row that defines "inboard"; optional `axes (S, 3, 3)`.
    The station point is the cut element's node on the root side.
    """
    conn = np.asarray(connectivity)
    neighbours = [[] for _ in range(n_grids)]
    for e, (a, b) in enumerate(conn):
        neighbours[a].append((b, e))
        neighbours[b].append((a, e))
    points, masks = [], []
    for name, cut in cuts:
        seen = np.zeros(n_grids, bool)
        seen[root] = True
        stack = [root]
        while stack:  # the root side, without the cut element
            g = stack.pop()
            for h, e in neighbours[g]:
                if e != cut and not seen[h]:
                    seen[h] = True
                    stack.append(h)
        a, b = conn[cut]
        if seen[a] == seen[b]:
            raise ValueError(f"station {name!r}: element {cut} does not split the structure")
        points.append(positions[a] if seen[a] else positions[b])
        masks.append((~seen).astype(float))
    s = len(cuts)
    axes = np.broadcast_to(np.eye(3), (s, 3, 3)) if axes is None else np.asarray(axes)
    return Stations(jnp.asarray(np.array(points)), jnp.asarray(axes), jnp.asarray(np.array(masks)),
                    tuple(name for name, _ in cuts))
