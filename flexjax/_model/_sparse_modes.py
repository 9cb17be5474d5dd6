"""The lowest free-free modes of a large sparse structure (a production
deck's KGG), by shift-invert Lanczos: scipy's ARPACK wrapper `eigsh`.

Method. Every eigenvalue of the free structure is `>= 0` (six rigid-body
zeros), so for any negative shift `sigma` the eigenvalues nearest to it are
the lowest; `K - sigma M` is positive definite (a rigid motion has mass,
any other motion strain energy) and is factored once (SuperLU). Lanczos
runs on `P (K - sigma M)^-1 M`, with `P = I - R (R'MR)^-1 R'M` the
M-orthogonal projector off the rigid-body modes `R` (`rigid_body_modes`),
so it sees the elastic modes only: the rigid-body ones are deflated exactly
as in the dense method (theory §4a), and the factor's error along them,
large where `|sigma| M` is small against `K`, drops out with them. Massless
DOFs have infinite eigenvalues, far from the shift, and drop out as in the
dense method. A Rayleigh-Ritz step on the projected Lanczos vectors gives
modes with `Phi' M Phi = I` and `Phi_R' M Phi = 0` to round-off.

Not differentiable (scipy, host): a model that is sized by gradients is
built from elements (`ElementStiffness`) and uses the dense method.
"""

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from .._errors import ModelError

SHIFT = -1.0
"""The shift `sigma` [(rad/s)^2]: below every eigenvalue, so it picks the
lowest ones whatever its size; near zero so that the lowest elastic modes
(aircraft: 0.1-1e6 (rad/s)^2) converge in few Lanczos steps."""

GUARD = 6
"""Modes found beyond those asked: Lanczos converges the lowest of its
Ritz values first, so the asked ones are exact to round-off."""

RIGID_ENERGY = 1e-6
"""A Lanczos vector whose M-norm the projection leaves below this fraction
of the largest is rigid-body round-off (dropped)."""


def lowest_modes(K, M, rigid: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """`(omega^2 (n,), phi (6N, n))`: the `n_modes` lowest elastic modes of
    `K phi = omega^2 M phi` (sparse `K`, `M`, `(6N, 6N)` [SI]), mass-normalised
    and M-orthogonal to `rigid (6N, 6)`, frequencies ascending.

    **Raises:** `ModelError` where a rigid motion has no mass, the structure
    has a mechanism (a further zero eigenvalue) or the eigensolver fails."""
    K, M = scipy.sparse.csc_array(K), scipy.sparse.csc_array(M)
    n_dof = K.shape[0]
    k = min(n_modes + GUARD, n_dof - 8)
    if k < n_modes:
        raise ValueError(f"n_modes = {n_modes}: the sparse eigensolver needs n_modes < {n_dof - 8} DOFs; "
                         "use the dense stiffness for so small a model")
    MR = M @ rigid
    try:
        rigid_mass = scipy.linalg.cho_factor(rigid.T @ MR)
    except np.linalg.LinAlgError:
        raise ModelError("free_free_modes: the rigid-body mass matrix R'MR is singular: a rigid motion has no mass "
                         "(e.g. point masses on one line, without rotary inertia, do not resist a roll about it)") from None

    def deflate(x):  # P x = x - R (R'MR)^-1 R'M x
        return x - rigid @ scipy.linalg.cho_solve(rigid_mass, MR.T @ x)

    try:
        factor = scipy.sparse.linalg.splu((K - SHIFT * M).tocsc())
    except RuntimeError as why:
        raise ModelError(f"free_free_modes: K - sigma M is singular ({why}): the structure has a mechanism without "
                         "mass on it, or a part that is neither connected nor has mass") from None
    # (K - sigma M)^-1, projected: the rigid-body modes (eigenvalue -1/sigma of the inverse, the largest) are
    # never found, and the factor's error along them, large where |sigma| M is small against K, drops out.
    inverse = scipy.sparse.linalg.LinearOperator((n_dof, n_dof), matvec=lambda x: deflate(factor.solve(x)),
                                                 dtype=float)
    try:
        _, v = scipy.sparse.linalg.eigsh(K, k=k, M=M, sigma=SHIFT, which="LM", OPinv=inverse)
    except scipy.sparse.linalg.ArpackError as why:
        raise ModelError(f"free_free_modes: the sparse eigensolver failed ({why})") from None
    # Rayleigh-Ritz on the deflated subspace: M-orthonormal basis, then the small dense problem.
    q = deflate(v)
    gram = q.T @ (M @ q)
    w, u = np.linalg.eigh(0.5 * (gram + gram.T))
    keep = w > RIGID_ENERGY * w.max()
    basis = q @ (u[:, keep] / np.sqrt(w[keep]))
    if basis.shape[1] < n_modes:
        raise ModelError(f"free_free_modes: only {basis.shape[1]} elastic modes found (asked {n_modes}): the "
                         "structure has too few DOFs with mass")
    # On the inverse (as the dense method), not on basis' K basis: K's large entries cancel in K phi for
    # smooth shapes, and the inverse keeps the lowest modes' digits.
    m_basis = M @ basis
    inv_red = m_basis.T @ deflate(factor.solve(m_basis))
    nu, y = scipy.linalg.eigh(0.5 * (inv_red + inv_red.T))
    nu, y = nu[::-1][:n_modes], y[:, ::-1][:, :n_modes]  # the largest 1 / (omega^2 - sigma) first
    if nu[-1] <= 0:
        raise ModelError(f"free_free_modes: the sparse eigensolver found fewer than {n_modes} elastic modes")
    omega2 = SHIFT + 1.0 / nu
    if omega2[0] <= 1e-12 * omega2[-1]:
        raise ModelError(f"free_free_modes: an elastic eigenvalue omega^2 = {omega2[0]:.3g} (rad/s)^2 is zero: the "
                         "structure has a mechanism or a disconnected part (a zero-energy deformation besides the "
                         "six rigid-body modes)")
    return omega2, basis @ y
