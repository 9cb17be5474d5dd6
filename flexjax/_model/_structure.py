"""Lumped-mass structural model: grids, mass elements and stiffness.

Axes and units, used everywhere in flexjax: body axes x forward, y starboard,
z down; SI units (m, kg, s, N, rad).

One mass element per grid, as a CONM2 card: mass `m_i`, offset `s_i` from the
grid to the element's own c.g., inertia `J_i` about that c.g. ([R], assumption
1 and fig. 1). Several cards on one grid are combined exactly with
`combine_mass_elements` before a `Structure` is built.

A mass that couples grids (a consistent mass matrix, mass carried through an
RBE3, a CMASS2 between grids) is a general grid mass matrix `coupled_mass`,
added to the elements' block-diagonal one (`mass_matrix`); the coupling
tensors are then built from the whole `M_gg` (theory §4b).
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse
from jaxtyping import Array, Float, Int

from .._errors import ModelError
from .._geometry import parallel_axis, skew


class Structure(eqx.Module):
    """Grids and their lumped mass elements.

    **Arguments:**

    - `grid_id`: user grid ids, unique, shape `(N,)`.
    - `position`: grid positions `r_i` in body axes about the body-frame origin
      [m], `(N, 3)`.
    - `mass`: element masses `m_i` [kg], `(N,)`, each > 0.
    - `mass_offset`: offset `s_i` from grid to element c.g. (CONM2 X1..X3) [m],
      `(N, 3)`.
    - `inertia`: element inertia `J_i` about its own c.g. [kg m^2], `(N, 3, 3)`,
      symmetric positive definite.

    - `coupled_mass`: optional general grid mass matrix [SI] `(6N, 6N)`,
      symmetric positive semi-definite, DOFs T1..R3 per grid in body axes,
      added to the elements' mass; `None` for lumped masses only.

    Masses may be zero and inertias singular (point masses): massless DOFs
    are condensed by `free_free_modes`. Shapes are checked here; values
    (signs, symmetry, NaN) by `flexjax.validate_model`, so that a `Structure`
    can also be built from traced arrays inside `jit` or `grad`.
    """

    grid_id: Int[Array, " N"]
    position: Float[Array, "N 3"]
    mass: Float[Array, " N"]
    mass_offset: Float[Array, "N 3"]
    inertia: Float[Array, "N 3 3"]
    coupled_mass: Float[Array, "dof dof"] | None = None

    def __check_init__(self):
        n = self.grid_id.shape[0]
        expected = {
            "position": (n, 3),
            "mass": (n,),
            "mass_offset": (n, 3),
            "inertia": (n, 3, 3),
        }
        if self.coupled_mass is not None:
            expected["coupled_mass"] = (6 * n, 6 * n)
        for name, shape in expected.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ModelError(
                    f"structure/{name} has shape {got}, expected {shape} "
                    f"for {n} grids (structure/grid_id)"
                )

    @property
    def n_grids(self) -> int:
        return self.grid_id.shape[0]

    @property
    def total_mass(self) -> Float[Array, ""]:
        """Total mass [kg]."""
        return jnp.sum(self.mass) + self._coupled_rigid()[0]

    @property
    def center_of_gravity(self) -> Float[Array, "3"]:
        """c.g. of the undeformed aircraft in body axes [m]."""
        rbar = self.position + self.mass_offset
        return (jnp.sum(self.mass[:, None] * rbar, axis=0) + self._coupled_rigid()[1]) / self.total_mass

    @property
    def inertia_about_origin(self) -> Float[Array, "3 3"]:
        """Inertia tensor of the undeformed aircraft about the origin [kg m^2]."""
        rbar = self.position + self.mass_offset
        return jnp.sum(parallel_axis(self.mass, rbar) + self.inertia, axis=0) + self._coupled_rigid()[2]

    def _coupled_rigid(self):
        """Mass, first moment about the origin and inertia of `coupled_mass`
        (its rigid-body mass matrix `Phi_R' M Phi_R`)."""
        if self.coupled_mass is None:
            zero = jnp.zeros((), dtype=self.position.dtype)
            return zero, jnp.zeros(3, dtype=zero.dtype), jnp.zeros((3, 3), dtype=zero.dtype)
        r = rigid_body_modes(self).reshape(-1, 6)
        m_rr = r.T @ self.coupled_mass @ r
        a = m_rr[:3, 3:]  # = -sk(first moment)
        first = jnp.stack([a[1, 2], a[2, 0], a[0, 1]])
        return jnp.trace(m_rr[:3, :3]) / 3, first, m_rr[3:, 3:]

    def index_of(self, grid_ids) -> np.ndarray:
        """Row indices of the given grid ids; raises `KeyError` for unknown ids."""
        lookup = {int(g): i for i, g in enumerate(np.asarray(self.grid_id))}
        try:
            return np.array([lookup[int(g)] for g in np.atleast_1d(grid_ids)])
        except KeyError as e:
            raise KeyError(f"grid id {e.args[0]} is not in structure/grid_id") from None

    def translated(self, shift: Float[Array, "3"]) -> "Structure":
        """The same structure with grid positions `r_i + shift` (a grid mass
        matrix does not depend on the origin)."""
        return eqx.tree_at(lambda s: s.position, self, self.position + jnp.asarray(shift)[None, :])


@eqx.filter_jit
def combine_mass_elements(
    grid_position: Float[Array, "N 3"],
    grid_index: Int[Array, " K"],
    masses: Float[Array, " K"],
    cg_positions: Float[Array, "K 3"],
    inertias: Float[Array, "K 3 3"],
) -> tuple[Float[Array, " N"], Float[Array, "N 3"], Float[Array, "N 3 3"]]:
    """Combine mass elements (CONM2 cards) into one equivalent element per grid.

    Exact for rigidly attached elements: same mass, first and second moments.

    **Arguments:** grid positions [m]; for each of K elements the row of its
    grid, its mass [kg], c.g. position [m] and inertia about its own c.g.
    [kg m^2]. Grids without an element get zero mass (which `validate_model`
    rejects).

    **Returns:** `(mass, mass_offset, inertia)` per grid, as in `Structure`.
    """
    n = grid_position.shape[0]
    m = jax.ops.segment_sum(masses, grid_index, n)
    first = jax.ops.segment_sum(masses[:, None] * cg_positions, grid_index, n)
    cg = first / jnp.where(m > 0, m, 1.0)[:, None]
    steiner = parallel_axis(masses, cg_positions - cg[grid_index])
    inertia = jax.ops.segment_sum(inertias + steiner, grid_index, n)
    return m, jnp.where(m[:, None] > 0, cg - grid_position, 0.0), inertia


def mass_blocks(structure: Structure) -> Float[Array, "N 6 6"]:
    """The lumped elements' 6 x 6 mass block at each grid ([R] section II.B),
    DOFs (T1 T2 T3 R1 R2 R3):

        [ m I        -m sk(s)           ]
        [ m sk(s)    J + m sk(s)' sk(s) ]
    """
    m, s, j = structure.mass, structure.mass_offset, structure.inertia
    sk = skew(s)
    eye = jnp.eye(3, dtype=s.dtype)[None]
    top = jnp.concatenate([m[:, None, None] * eye, -m[:, None, None] * sk], axis=2)
    jg = j + m[:, None, None] * jnp.swapaxes(sk, 1, 2) @ sk
    bottom = jnp.concatenate([m[:, None, None] * sk, jg], axis=2)
    return jnp.concatenate([top, bottom], axis=1)


def mass_matrix(structure: Structure) -> Float[Array, "dof dof"]:
    """Grid mass matrix `M_gg`: the blocks of `mass_blocks` on the diagonal,
    plus the structure's `coupled_mass` where it has one."""
    blocks = mass_blocks(structure)
    n = structure.n_grids
    eye_n = jnp.eye(n, dtype=blocks.dtype)
    lumped = jnp.einsum("ij,iab->iajb", eye_n, blocks).reshape(6 * n, 6 * n)
    return lumped if structure.coupled_mass is None else lumped + structure.coupled_mass


def sparse_mass_matrix(structure: Structure):
    """`mass_matrix` as a `scipy.sparse.csc_array` (host, not traced), for
    large models: the blocks of `mass_blocks`, plus `coupled_mass`."""
    n = structure.n_grids
    lumped = scipy.sparse.bsr_array((np.asarray(mass_blocks(structure)), np.arange(n), np.arange(n + 1)),
                                    shape=(6 * n, 6 * n)).tocsc()
    if structure.coupled_mass is None:
        return lumped
    return scipy.sparse.csc_array(lumped + scipy.sparse.csc_array(np.asarray(structure.coupled_mass)))


def rigid_body_modes(structure: Structure) -> Float[Array, "N 6 6"]:
    """Rigid-body modes `Phi_gR` per grid: unit translations and rotations about
    the body-frame origin ([R] eq. 27), built from geometry.

    Grid `i`, rigid DOF `(x, y, z, rx, ry, rz)`:
    translation `[I, -sk(r_i)]`, rotation `[0, I]`.
    """
    return rigid_modes_at(structure.position)


def rigid_modes_at(r: Float[Array, "N 3"]) -> Float[Array, "N 6 6"]:
    """`rigid_body_modes` of grids at positions `r` [m]."""
    n = r.shape[0]
    eye = jnp.broadcast_to(jnp.eye(3, dtype=r.dtype), (n, 3, 3))
    zero = jnp.zeros((n, 3, 3), dtype=r.dtype)
    top = jnp.concatenate([eye, -skew(r)], axis=2)
    bottom = jnp.concatenate([zero, eye], axis=2)
    return jnp.concatenate([top, bottom], axis=1)


class AbstractStiffness(eqx.Module):
    """Interface of stiffness data: anything that assembles a grid stiffness."""

    @abc.abstractmethod
    def matrix(self, n_grids: int) -> Float[Array, "dof dof"]:
        """Grid stiffness matrix `K_gg` [N/m, N, N m/rad] in body axes."""

    @abc.abstractmethod
    def modal(self, phi: Float[Array, "dof n"]) -> Float[Array, "n n"]:
        """The generalised stiffness `Phi' K_gg Phi` of shapes `phi (6N, n)`
        (theory §4), without assembling `K_gg` where the data need not."""

    @abc.abstractmethod
    def to_scipy(self, n_grids: int):
        """`K_gg` as a `scipy.sparse.csc_array` (host, not traced), for
        writing and for the sparse eigensolver."""


class DenseStiffness(AbstractStiffness):
    """A given dense grid stiffness matrix `K_gg`, `(6N, 6N)`, symmetric."""

    K_gg: Float[Array, "dof dof"]

    def __check_init__(self):
        a, b = self.K_gg.shape
        if a != b or a % 6:
            raise ModelError(
                f"stiffness/K_gg has shape {self.K_gg.shape}, expected (6N, 6N)"
            )

    def matrix(self, n_grids: int) -> Float[Array, "dof dof"]:
        if self.K_gg.shape[0] != 6 * n_grids:
            raise ModelError(
                f"stiffness/K_gg has shape {self.K_gg.shape}, expected "
                f"{(6 * n_grids,) * 2} for {n_grids} grids"
            )
        return self.K_gg

    def modal(self, phi: Float[Array, "dof n"]) -> Float[Array, "n n"]:
        return phi.T @ self.K_gg @ phi

    def to_scipy(self, n_grids: int):
        return scipy.sparse.csc_array(np.asarray(self.matrix(n_grids)))


class SparseStiffness(AbstractStiffness):
    """A given sparse grid stiffness `K_gg` in coordinate form, as a Nastran
    deck's KGG comes: `K_gg[rows[k], columns[k]] += values[k]`, symmetric.

    A production deck's KGG has thousands of grids and some tens of entries
    per row; dense, 5000 grids would take 7 GB. `modal` forms
    `Phi' K_gg Phi` from the entries (and differentiates in `values`);
    `matrix` assembles the dense matrix, for small models only.

    **Arguments:**

    - `rows`, `columns`: DOF indices `6 i + c` (grid row `i` of the
      `Structure`, component `c` in T1..R3) of each entry, `(nnz,)`.
    - `values`: the entries [N/m, N, N m/rad] in body axes, `(nnz,)`.
    - `n_dof`: `6 N`.
    """

    rows: Int[Array, " nnz"]
    columns: Int[Array, " nnz"]
    values: Float[Array, " nnz"]
    n_dof: int = eqx.field(static=True)

    def __check_init__(self):
        shapes = {"rows": self.rows.shape, "columns": self.columns.shape, "values": self.values.shape}
        if len(set(shapes.values())) != 1 or len(self.values.shape) != 1:
            raise ModelError(f"stiffness: rows, columns and values must be vectors of one length, got {shapes}")
        if self.n_dof % 6:
            raise ModelError(f"stiffness/n_dof = {self.n_dof}: must be 6 N (six DOFs per grid)")

    @classmethod
    def from_scipy(cls, a) -> "SparseStiffness":
        """From a `scipy.sparse` matrix (duplicates summed, zeros dropped)."""
        coo = a.tocoo()
        coo.sum_duplicates()
        keep = coo.data != 0
        return cls(jnp.asarray(coo.row[keep].astype(np.int64)), jnp.asarray(coo.col[keep].astype(np.int64)),
                   jnp.asarray(coo.data[keep].astype(np.float64)), int(a.shape[0]))

    def to_scipy(self, n_grids: int):
        self._check_size(n_grids)
        return scipy.sparse.csc_array((np.asarray(self.values), (np.asarray(self.rows), np.asarray(self.columns))),
                                      shape=(self.n_dof, self.n_dof))

    def _check_size(self, n_grids: int) -> None:
        if self.n_dof != 6 * n_grids:
            raise ModelError(f"stiffness/n_dof = {self.n_dof}, expected {6 * n_grids} for {n_grids} grids")

    def matrix(self, n_grids: int) -> Float[Array, "dof dof"]:
        self._check_size(n_grids)
        return jnp.zeros((self.n_dof, self.n_dof), self.values.dtype).at[self.rows, self.columns].add(self.values)

    def modal(self, phi: Float[Array, "dof n"]) -> Float[Array, "n n"]:
        k_phi = jax.ops.segment_sum(self.values[:, None] * phi[self.columns], self.rows, num_segments=self.n_dof)
        return phi.T @ k_phi


class ElementStiffness(AbstractStiffness):
    """Two-node element stiffness contributions, `K_gg(p) = sum_e p_e K_e`.

    **Arguments:**

    - `connectivity`: grid *indices* (rows of `Structure`) of the two nodes of
      each element, `(E, 2)`. In HDF5 these are stored as grid ids.
    - `matrices`: element stiffness `K_e` in body axes, DOFs (node a T1..R3,
      node b T1..R3), `(E, 12, 12)`.
    - `scale`: per-element scale factors `p_e` (design variables for sizing),
      `(E,)`; 1 for the nominal structure.
    - `group`: index into `group_names` for each element, `(E,)`.
    - `group_names`: names of element groups, e.g. `"wing_right"`.
    """

    connectivity: Int[Array, "E 2"]
    matrices: Float[Array, "E 12 12"]
    scale: Float[Array, " E"]
    group: Int[Array, " E"]
    group_names: tuple[str, ...] = eqx.field(static=True)

    def __check_init__(self):
        e = self.connectivity.shape[0]
        if self.connectivity.shape != (e, 2):
            raise ModelError(
                f"stiffness/connectivity has shape {self.connectivity.shape}, "
                "expected (E, 2)"
            )
        for name, shape in {
            "matrices": (e, 12, 12),
            "scale": (e,),
            "group": (e,),
        }.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ModelError(
                    f"stiffness/{name} has shape {got}, expected {shape} for "
                    f"{e} elements"
                )

    @property
    def n_elements(self) -> int:
        return self.connectivity.shape[0]

    @property
    def dofs(self) -> Int[Array, "E 12"]:
        """The grid DOF indices of each element's two nodes (T1..R3 each)."""
        return (6 * self.connectivity[:, :, None] + jnp.arange(6)[None, None, :]).reshape(-1, 12)

    def matrix(self, n_grids: int) -> Float[Array, "dof dof"]:
        dofs = self.dofs
        k = jnp.zeros((6 * n_grids, 6 * n_grids), dtype=self.matrices.dtype)
        contributions = self.scale[:, None, None] * self.matrices
        return k.at[dofs[:, :, None], dofs[:, None, :]].add(contributions)

    def modal(self, phi: Float[Array, "dof n"]) -> Float[Array, "n n"]:
        pe = phi[self.dofs]  # (E, 12, n): the element DOFs of both nodes
        return jnp.einsum("eik,e,eij,ejl->kl", pe, self.scale, self.matrices, pe)

    def to_scipy(self, n_grids: int):
        dofs = np.asarray(self.dofs)
        rows, cols = np.broadcast_arrays(dofs[:, :, None], dofs[:, None, :])
        values = np.asarray(self.scale)[:, None, None] * np.asarray(self.matrices)
        return scipy.sparse.csc_array((values.ravel(), (rows.ravel(), cols.ravel())),
                                      shape=(6 * n_grids, 6 * n_grids))

    def with_scale(self, scale: Float[Array, " E"]) -> "ElementStiffness":
        """The same elements with new scale factors `p_e`."""
        return eqx.tree_at(lambda s: s.scale, self, scale)
