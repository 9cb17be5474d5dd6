"""Free-free normal modes, differentiable with respect to stiffness and mass.

The six rigid-body modes are built from geometry (`rigid_body_modes`) and
deflated exactly: the elastic problem is solved on the M-orthogonal complement
of the rigid-body space, so no zero eigenvalue is ever computed, and nothing
is differentiated through the six-fold zero eigenvalue.

Derivatives. The eigen-solution is differentiated with a custom JVP that only
involves the retained modes: `d omega_i^2 = phi_i' (dK - omega_i^2 dM) phi_i`
and the eigenvector derivative uses every other eigenpair of the reduced
problem, with `1 / (omega_i^2 - omega_j^2)` for `j != i`. It is well defined
while the retained frequencies are distinct from every other frequency; at a
repeated (or crossing) retained frequency the eigenvectors are not
differentiable (they are not even unique) and the derivative is `inf`/`nan`.
Frequencies stay differentiable there only in the sense of one-sided
derivatives; use symmetric functions of the modes (e.g. loads summed over the
degenerate pair) in objectives if a model has such pairs.
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.sparse
from jaxtyping import Array, Float

from .._errors import ModelError
from ._sparse_modes import lowest_modes
from ._structure import Structure, mass_matrix, rigid_body_modes, sparse_mass_matrix


class Modes(eqx.Module):
    """Elastic modes of the free-free aircraft at the grids.

    **Arguments:**

    - `shapes`: mode shapes `Phi_gE` per grid, DOFs T1 T2 T3 [m] and R1 R2 R3
      [rad] per unit modal coordinate, `(N, 6, n)`.
    - `frequency_hz`: natural frequencies [Hz], `(n,)`.
    - `damping_ratio`: modal damping ratios `zeta` [-], `(n,)` ([R] eq. 44).
    """

    shapes: Float[Array, "N 6 n"]
    frequency_hz: Float[Array, " n"]
    damping_ratio: Float[Array, " n"]

    def __check_init__(self):
        if self.shapes.ndim != 3 or self.shapes.shape[1] != 6:
            raise ModelError(
                f"modes/shapes has shape {self.shapes.shape}, expected (N, 6, n)"
            )
        n = self.shapes.shape[2]
        for name in ("frequency_hz", "damping_ratio"):
            got = getattr(self, name).shape
            if got != (n,):
                raise ModelError(
                    f"modes/{name} has shape {got}, expected ({n},) for {n} modes "
                    "in modes/shapes"
                )

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[2]

    @property
    def omega(self) -> Float[Array, " n"]:
        """Circular frequencies [rad/s]."""
        return 2 * jnp.pi * self.frequency_hz

    def truncated(self, n: int) -> "Modes":
        """The first `n` modes."""
        return Modes(self.shapes[:, :, :n], self.frequency_hz[:n], self.damping_ratio[:n])


@functools.partial(jax.custom_jvp, nondiff_argnums=(1,))
def _lowest_eigh(a: Float[Array, "m m"], n: int):
    w, v = jnp.linalg.eigh(a)
    return w[:n], v[:, :n]


@_lowest_eigh.defjvp
def _lowest_eigh_jvp(n, primals, tangents):
    (a,), (da,) = primals, tangents
    w, v = jnp.linalg.eigh(a)
    vt_da_v = v.T @ da @ v[:, :n]  # (m, n)
    gap = w[:n][None, :] - w[:, None]  # (m, n): w_i - w_j
    own = jnp.arange(w.shape[0])[:, None] == jnp.arange(n)[None, :]
    # Only pairs with a retained mode i enter; j == i is masked out.
    f = jnp.where(own, 0.0, 1.0 / jnp.where(own, 1.0, gap))
    dw = jnp.diagonal(vt_da_v[:n])
    dv = v @ (f * vt_da_v)
    return (w[:n], v[:, :n]), (dw, dv)


def _complement_basis(r: Float[Array, "m 6"]) -> Float[Array, "m m-6"]:
    """Orthonormal basis of the Euclidean complement of the rigid-body space.

    Only its span matters (the solution is projected M-orthogonally below), and
    it complements the rigid-body space under small perturbations too, so it
    carries no derivative.
    """
    q, _ = jnp.linalg.qr(jax.lax.stop_gradient(r), mode="complete")
    return q[:, 6:]


SIGN_TIE = 1e-6
"""Entries of a shape within this fraction of its largest magnitude count
as tied for the sign rule (`_sign`)."""


def _sign(phi: Float[Array, "m n"]) -> Float[Array, " n"]:
    """The sign that makes each shape's largest-magnitude entry positive,
    the first entry (in DOF order) of those within `SIGN_TIE` of the largest
    deciding: an antisymmetric mode of a symmetric aircraft has two largest
    entries of opposite sign, and round-off (which changes with XLA's
    thread count) would otherwise pick either and flip the mode."""
    size = jnp.abs(phi)
    first = jnp.argmax(size >= (1.0 - SIGN_TIE) * jnp.max(size, axis=0, keepdims=True), axis=0)
    return jnp.sign(jnp.take_along_axis(phi, first[None], axis=0)[0])


@eqx.filter_jit
def _free_free_modes(structure, K_gg, M_gg, n_modes, damping_ratio):
    n_dof = 6 * structure.n_grids
    r = rigid_body_modes(structure).reshape(n_dof, 6)
    mr = M_gg @ r
    p = jnp.eye(n_dof, dtype=M_gg.dtype) - r @ jnp.linalg.solve(r.T @ mr, mr.T)
    pq = p @ _complement_basis(r)
    k_red = pq.T @ K_gg @ pq
    m_red = pq.T @ M_gg @ pq
    chol = jnp.linalg.cholesky(0.5 * (k_red + k_red.T))
    a = jax.scipy.linalg.solve_triangular(chol, m_red, lower=True)
    a = jax.scipy.linalg.solve_triangular(chol, a.T, lower=True)
    # The largest mu = 1 / omega^2 are the lowest frequencies.
    minus_mu, z = _lowest_eigh(-0.5 * (a + a.T), n_modes)
    mu = -minus_mu
    y = jax.scipy.linalg.solve_triangular(chol.T, z, lower=False)
    phi = pq @ (y / jnp.sqrt(mu)[None, :])  # (6N, n), phi' M phi = I
    phi = phi * _sign(phi)[None, :]
    frequency_hz = 1.0 / (2 * jnp.pi * jnp.sqrt(mu))
    zeta = jnp.broadcast_to(jnp.asarray(damping_ratio, dtype=M_gg.dtype), (n_modes,))
    return Modes(phi.reshape(structure.n_grids, 6, n_modes), frequency_hz, zeta)


def free_free_modes(
    structure: Structure,
    K_gg: Float[Array, "dof dof"] | scipy.sparse.sparray,
    n_modes: int,
    *,
    damping_ratio: float | Float[Array, " n"] = 0.02,
    M_gg: Float[Array, "dof dof"] | scipy.sparse.sparray | None = None,
) -> Modes:
    """Lowest `n_modes` elastic free-free modes of `K phi = omega^2 M phi`.

    The modes are mass-normalised (`Phi' M_gg Phi = I`) and M-orthogonal to the
    rigid-body modes about the structure's origin (`Phi_R' M_gg Phi = 0`, so
    `S = H0 = 0`, theory §4). The body frame must be at the c.g. for `c0 = 0`:
    see `flexjax.center_at_cg`.

    Method (theory §4a): with rigid-body modes `R` and the M-orthogonal
    projector `P = I - R (R'MR)^-1 R'M` (so `K P = K` for a free structure),
    the problem is solved on `x = P Q y`, `Q` an orthonormal complement of
    `R`, where the reduced stiffness `K_r = Q'P'KPQ` is positive definite and
    the reduced mass `M_r` only semi-definite. So the inverse problem
    `L^-1 M_r L^-T z = (1 / omega^2) z` (`K_r = L L'`) is solved and its
    largest eigenvalues kept: DOFs without mass (point masses without rotary
    inertia, grids without mass) give `1 / omega^2 = 0` and drop out, which
    is exactly their static condensation, with no decision about which DOFs
    are massless.

    **Arguments:**

    - `structure`: grids and mass elements.
    - `K_gg`: grid stiffness [SI], `(6N, 6N)`: a dense array, or a
      `scipy.sparse` matrix (a large deck's), solved by shift-invert Lanczos
      with the same deflation of the rigid-body modes (`_sparse_modes`; on
      the host, not differentiable, `M_gg` sparse or default).
    - `n_modes`: number of elastic modes to keep.
    - `damping_ratio`: modal damping ratio, scalar or per mode.
    - `M_gg`: the grid mass matrix; default `mass_matrix(structure)`.

    **Returns:** `Modes`, frequencies ascending. Each shape is signed so that its
    largest-magnitude entry is positive (the first in DOF order of entries
    equal in magnitude to `SIGN_TIE`, as in an antisymmetric mode).

    **Raises:** `ModelError` (on concrete input) when the stiffness has a
    mechanism or the mass has fewer than `n_modes` elastic DOFs, naming the
    grids; traced input gives NaN there instead.
    """
    n_dof = 6 * structure.n_grids
    if not 0 < n_modes <= n_dof - 6:
        raise ValueError(
            f"n_modes = {n_modes}: must be between 1 and {n_dof - 6} "
            f"(6 x {structure.n_grids} grids - 6 rigid-body modes)"
        )
    if scipy.sparse.issparse(K_gg):
        return _sparse_free_free_modes(structure, K_gg, n_modes, damping_ratio, M_gg)
    M_gg = mass_matrix(structure) if M_gg is None else M_gg
    concrete = not any(isinstance(a, jax.core.Tracer) for a in (K_gg, M_gg))
    if concrete:
        _check_connected(structure, np.asarray(K_gg))
    modes = _free_free_modes(structure, K_gg, M_gg, n_modes, damping_ratio)
    if concrete and not (np.all(np.isfinite(np.asarray(modes.frequency_hz)))
                         and np.all(np.isfinite(np.asarray(modes.shapes)))):
        raise ModelError(_diagnose(structure, np.asarray(M_gg), n_modes))
    return modes


def _sparse_free_free_modes(structure, K_gg, n_modes, damping_ratio, M_gg) -> Modes:
    """`free_free_modes` of a `scipy.sparse` stiffness (`_sparse_modes`)."""
    M_gg = sparse_mass_matrix(structure) if M_gg is None else M_gg
    _check_connected(structure, K_gg)
    rigid = np.asarray(rigid_body_modes(structure)).reshape(-1, 6)
    omega2, phi = lowest_modes(K_gg, M_gg, rigid, n_modes)
    phi = jnp.asarray(phi)
    phi = phi * _sign(phi)[None, :]
    zeta = jnp.broadcast_to(jnp.asarray(damping_ratio, dtype=phi.dtype), (n_modes,))
    return Modes(phi.reshape(structure.n_grids, 6, n_modes), jnp.asarray(np.sqrt(omega2) / (2 * np.pi)), zeta)


DOF_NAMES = ("T1", "T2", "T3", "R1", "R2", "R3")


def unconnected_dofs(K) -> np.ndarray:
    """The DOFs (indices) of `K` (dense or sparse) without stiffness: every
    entry of their row below 1e-12 of the largest."""
    size = abs(K).max(axis=1)
    size = size.toarray().ravel() if scipy.sparse.issparse(size) else np.asarray(size).ravel()
    return np.flatnonzero(size <= 1e-12 * size.max(initial=0.0))


def _check_connected(structure, K) -> None:
    """Every DOF must have stiffness: an unconnected DOF is a mechanism."""
    ids = np.asarray(structure.grid_id)
    free = unconnected_dofs(K)
    if free.size:
        listed = ", ".join(f"grid {ids[i // 6]} {DOF_NAMES[i % 6]}" for i in free[:8])
        more = f" and {free.size - 8} more" if free.size > 8 else ""
        raise ModelError(
            f"free_free_modes: K_gg has no stiffness at {listed}{more}: these DOFs are not connected "
            "to the structure (connect them, or remove the grids)")


def _diagnose(structure, M, n_modes) -> str:
    """Why the eigen-solution failed, in terms of grids and DOFs."""
    ids = np.asarray(structure.grid_id)
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    n_mass = int(np.sum(w > 1e-12 * w.max()))
    if n_mass - 6 < n_modes:
        return (f"free_free_modes: n_modes = {n_modes}, but the mass matrix has only {n_mass} DOFs with "
                f"mass ({6 * len(ids) - n_mass} massless): at most {n_mass - 6} elastic modes exist; ask for fewer")
    return ("free_free_modes: the reduced stiffness is not positive definite: the structure has a "
            "mechanism or a disconnected part (a zero-energy deformation besides the six rigid-body modes)")
