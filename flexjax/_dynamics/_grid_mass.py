"""Coupling tensors and inertia loads from a general grid mass matrix
(theory §4b).

A mass that couples grids (a consistent mass matrix, mass carried by an
RBE3, a CMASS2 between grids) has no mass elements with positions. It fixes
exactly what is bilinear in a rigid-body and an elastic motion,

    m, c0 (from Phi_T' M R0 = -sk(c0)), S = Phi_T' M Phi, J0 = R0' M R0,
    H0 = R0' M Phi, M_EE = Phi' M Phi,

(`Phi_T` unit translations, `R0` unit rotations about the origin: at grid
i the translation `-sk(r_i)` and the rotation `I`), but not the terms of
second order in the deformation, which depend on how the mass lies between
the grids. flexjax moves each grid's mass with the *mass-consistent
translation*

    Psi = M_tt^+ (M_gg Phi)_t,     p_i(eta) = r_i + Psi_i eta,

(`M_tt` the translational part of `M_gg`, `^+` its pseudo-inverse: exact,
since the translational rows of a positive semi-definite `M_gg` lie in the
range of `M_tt`), so that, with the rotations about the deformed aircraft
`Phi_Rot(eta) = R0 + sum_a eta_a R1_a` (translations `-sk(p_i)`),

    J(eta) = Phi_Rot(eta)' M Phi_Rot(eta) = J0 + J1.eta + eta.J2.eta
    H1[:, a, b] = antisymmetric part of R1_a' M Phi_b
    c(eta) = c0 + S eta.

For one mass element per grid `(M Phi)_t = m_i (Phi_t - sk(s_i) Phi_r)`, so
`Psi_i` is the element's translation and every tensor is the mass
elements' one (tested to 1e-12). For a mass that couples translations of
different directions the two choices that keep the structure of a mass
distribution are explicit: the first moment moves with `S` (the linear
momentum is the mass times the c.g. velocity, so the angular momentum about
the c.g. is conserved) and `H1` is antisymmetric (the relative angular
momentum `sum m u_a x u_b` of a mass distribution).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._geometry import LEVI_CIVITA, cross, skew
from .._model._structure import rigid_modes_at


class GridMass(eqx.Module):
    """A general grid mass matrix and the kinematics derived from it.

    `M_gg (6N, 6N)`; `position (N, 3)` grid positions `r_i` [m]; `psi (N, 3, n)`
    the mass-consistent translations per mode [m]; `shapes (N, 6, n)`;
    `R0 (6N, 3)` unit rotations of the undeformed aircraft; `basis (6N, 6+n)`
    `[Phi_T, R0, Phi]` and `basis_mass_inv` the inverse of
    `basis' M basis` (for the consistent distribution of inertia loads).
    """

    M_gg: Float[Array, "dof dof"]
    position: Float[Array, "N 3"]
    psi: Float[Array, "N 3 n"]
    shapes: Float[Array, "N 6 n"]
    R0: Float[Array, "dof 3"]
    basis: Float[Array, "dof k"]
    basis_mass_inv: Float[Array, "k k"]

    @classmethod
    def build(cls, M_gg, position, shapes) -> "GridMass":
        n_grids, n = position.shape[0], shapes.shape[2]
        phi = shapes.reshape(6 * n_grids, n)
        W = (M_gg @ phi).reshape(n_grids, 6, n)
        Mtt = M_gg.reshape(n_grids, 6, n_grids, 6)[:, :3, :, :3].reshape(3 * n_grids, 3 * n_grids)
        psi = (jnp.linalg.pinv(Mtt, rtol=1e-12, hermitian=True) @ W[:, :3].reshape(3 * n_grids, n))
        rigid = rigid_modes_at(position).reshape(6 * n_grids, 6)
        R0 = rigid[:, 3:]
        basis = jnp.concatenate([rigid, phi], axis=1)
        return cls(M_gg, position, psi.reshape(n_grids, 3, n), shapes, R0, basis,
                   jnp.linalg.inv(basis.T @ M_gg @ basis))

    def accelerations(self, V, Omega, eta, eta_dot, V_dot, Omega_dot, eta_ddot, g_b) -> Float[Array, "N 6"]:
        """Grid accelerations (inertial, body axes) minus gravity of the
        grid velocities `V + Omega x p_i + Phi_t,i eta_dot` and
        `Omega + Phi_r,i eta_dot`: translations
        `V_dot + Omega x V + Omega_dot x p + Omega x (Omega x p)
        + Omega x (Psi + Phi_t) eta_dot + Phi_t eta_ddot - g`, rotations
        `Omega_dot + Phi_r eta_ddot`."""
        p = self.position + self.psi @ eta
        every = lambda v: jnp.broadcast_to(v, p.shape)
        phi_t, phi_r = self.shapes[:, :3], self.shapes[:, 3:]
        Om = every(Omega)
        a = (every(V_dot + cross(Omega, V) - g_b) + cross(every(Omega_dot), p) + cross(Om, cross(Om, p))
             + cross(Om, (self.psi + phi_t) @ eta_dot) + phi_t @ eta_ddot)
        return jnp.concatenate([a, every(Omega_dot) + phi_r @ eta_ddot], axis=1)

    def consistent_loads(self, grid_accelerations, generalized) -> Float[Array, "N 6"]:
        """Nodal inertia loads `M a` with the remainder to the equations'
        generalised inertia forces `generalized (6+n,)` distributed as
        `M B (B'MB)^-1 r` over the basis `B = [Phi_T, R0, Phi]`, so that
        `B' I_g = generalized` exactly (theory §9)."""
        Ma = self.M_gg @ grid_accelerations.reshape(-1)
        rest = generalized - self.basis.T @ Ma
        return (Ma + self.M_gg @ (self.basis @ (self.basis_mass_inv @ rest))).reshape(-1, 6)


def grid_mass_tensors(M_gg, position, shapes):
    """`(mass, c0, S, J0, J1, J2, H0, H1, M_EE)` of a general grid mass
    matrix (see module docs), dense, by `einsum`."""
    g = GridMass.build(M_gg, position, shapes)
    n_grids, n = position.shape[0], shapes.shape[2]
    phi = shapes.reshape(6 * n_grids, n)
    M = M_gg
    T = g.basis[:, :3]
    MR0 = (M @ g.R0).reshape(n_grids, 6, 3)
    W = (M @ phi).reshape(n_grids, 6, n)
    m_tt = T.T @ M @ T
    mass = jnp.trace(m_tt) / 3
    A0 = T.T @ M @ g.R0
    c0 = jnp.stack([A0[1, 2], A0[2, 0], A0[0, 1]])
    # R1_a' Y = sum_i Psi_a,i x Y_t,i for a grid vector Y (only translations move).
    cross = lambda Y: jnp.einsum("lmk,ima,ikc->cla", LEVI_CIVITA, g.psi, Y[:, :3])  # (cols of Y, 3, n)
    B = cross(MR0)  # R0' M R1_a, (3, 3, n)
    J1 = B + jnp.swapaxes(B, 0, 1)
    Q = -skew(jnp.swapaxes(g.psi, 1, 2))  # (N, n, 3, 3): R1_a at grid i, translation rows
    Mtt = M.reshape(n_grids, 6, n_grids, 6)[:, :3, :, :3]
    MQ = jnp.einsum("ipjq,jbql->ipbl", Mtt, Q)  # M_tt R1_b (N, 3, n, 3)
    R1MR1 = jnp.einsum("iapk,ipbl->klab", Q, MQ)  # R1_a' M R1_b
    J2 = 0.5 * (R1MR1 + jnp.swapaxes(R1MR1, 2, 3))
    J0 = g.R0.T @ M @ g.R0
    H0 = g.R0.T @ W.reshape(6 * n_grids, n)
    X = jnp.einsum("bla->lab", cross(W))  # X[:, a, b] = R1_a' M Phi_b
    H1 = 0.5 * (X - jnp.swapaxes(X, 1, 2))
    M_EE = phi.T @ W.reshape(6 * n_grids, n)
    S = T.T @ W.reshape(6 * n_grids, n)
    return mass, c0, S, J0, J1, J2, H0, H1, M_EE

