"""Nodal inertia loads consistent with the equations of motion (theory §9,
[R] eq. 52-55).

Each mass element accelerates with the kinematics of theory §2,

    a_i = V_dot + Omega x V + Omega_dot x p_i + Omega x (Omega x p_i)
          + 2 Omega x Psi_i eta_dot + Psi_i eta_ddot                ([R] eq. 53)

(`p_i = rbar_i + Psi_i eta`; the terms on the deformation are the paper's
coupling terms A, Coriolis, and B, centrifugal and angular acceleration),
its local inertia with `w_dot_i = Omega_dot + Phi_r,i eta_ddot`:

    I_i = [ m_i (a_i - g_b) ;  s_i x m_i (a_i - g_b) + J_i w_dot_i ]

The moment equation also holds, in the moment only, the moment of the
deformation about the undeformed grids and the gyroscopic moment of the
unrotated local inertias (the paper's term C),
`E = sum_i Psi_i eta x m_i (a_i - g_b) + Omega x J_i w_i`. They do no
virtual work on the elastic modes, so they are distributed as a rigid-body
inertia-relief load `M_gg Phi_R M_RR^-1 [0; E]`, M-orthogonal to free-free
elastic modes. The loads identities then hold exactly (theory §9).

The conventional form ("uncoupled") uses the rigid-body accelerations of the
undeformed shape plus `Psi eta_ddot` and the rigid gyroscopic moment
`Omega x J_i Omega`; it is the consistent partner of the mean-axes equations.
"""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._geometry import cross
from ._coupling import MassElements


def inertial_nodal_loads(system, V, Omega, eta, eta_dot, V_dot, Omega_dot, eta_ddot, g_b,
                         coupled: bool = True) -> Float[Array, "N 6"]:
    """Nodal inertial minus gravity loads `I_g (N, 6)` [N, N m] of an
    `EOMSystem` (see module docs); `g_b` gravity in body axes [m/s^2]."""
    e: MassElements = system.elements
    p = e.positions(eta) if coupled else e.rbar
    every = lambda v: jnp.broadcast_to(v, p.shape)  # the same vector at every element
    a = every(V_dot + cross(Omega, V)) + cross(every(Omega_dot), p) + cross(every(Omega), cross(every(Omega), p))
    a = a + e.psi @ eta_ddot
    if coupled:
        a = a + 2 * cross(every(Omega), e.psi @ eta_dot)
    f = e.mass[:, None] * (a - g_b[None, :])
    w_dot = every(Omega_dot) + e.phi_r @ eta_ddot
    moment = cross(e.offset, f) + jnp.einsum("nij,nj->ni", e.inertia, w_dot)
    if coupled:
        w = every(Omega) + e.phi_r @ eta_dot
        E = jnp.sum(cross(e.psi @ eta, f) + cross(every(Omega), jnp.einsum("nij,nj->ni", e.inertia, w)), axis=0)
        relief = system.MgR @ (system.M_RR_inv @ jnp.concatenate([jnp.zeros(3, dtype=E.dtype), E]))
        return jnp.concatenate([f, moment], axis=1) + relief
    moment = moment + cross(every(Omega), jnp.einsum("nij,nj->ni", e.inertia, every(Omega)))
    return jnp.concatenate([f, moment], axis=1)
