"""Loads recovery: force summation (coupled and conventional) and mode
displacement (seed section III, eq. 46-56).

Nodal loads `L_g (N, 6)` at the grids: force and moment (about the grid)
that the rest of the structure must carry, `L_g = P_ext + gravity - inertia`.

Coupled FSM (consistent with the coupled equations of motion). Each mass
element accelerates with the exact kinematics of physics.md,

    a_i = V_dot + Omega x V + Omega_dot x p_i + Omega x (Omega x p_i)
          + 2 Omega x Psi_i eta_dot + Psi_i eta_ddot                  (seed eq. 53)

(`p_i = rbar_i + Psi_i eta`: the seed's coupling terms A, Coriolis, and B,
centrifugal and angular acceleration on the deformation), its local inertia
with `w_dot_i = Omega_dot + Phi_r,i eta_ddot`, so that

    I_i = [ m_i (a_i - g_b) ;  s_i x m_i (a_i - g_b) + J_i w_dot_i ].

The equations of motion also contain, in the moment equation only, the
moment of the deformation about the undeformed grids and the gyroscopic
moment of the (unrotated) local inertias (term C),
`E = sum_i Psi_i eta x m_i (a_i - g_b) + Omega x J_i w_i`. They do no virtual
work on the elastic modes, so flexjax distributes them as a rigid-body
inertia-relief load `M_gg Phi_R M_RR^-1 [0; E]`, which is M-orthogonal to
free-free elastic modes. Then, exactly (to round-off),

    Phi_E' L_g = K_EE eta + B_EE eta_dot,     Phi_R' L_g = 0        (eq. 56)

Conventional FSM: rigid-body accelerations of the undeformed shape plus
`Psi eta_ddot`, with the rigid gyroscopic moment `Omega x J_i Omega`; no A, B,
C. It is not consistent with the coupled equations (`residuals` shows by how
much).

Mode displacement method: `L_g = K_gg Phi eta`, the elastic forces, for
models with stiffness.
"""

from typing import Literal

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._eom import EOMSystem
from .._kinematics import body_to_earth


Method = Literal["fsm", "conventional", "mdm"]


def inertial_nodal_loads(system: EOMSystem, V, Omega, eta, eta_dot, V_dot, Omega_dot, eta_ddot, g_b,
                         coupled: bool = True) -> Float[Array, "N 6"]:
    """Nodal inertial minus gravity loads `I_g (N, 6)` (see module docs)."""
    e = system.elements
    cross = jnp.cross
    p = e.positions(eta) if coupled else e.rbar
    a = V_dot + cross(Omega, V) + cross(Omega_dot, p) + cross(Omega, cross(Omega, p)) + e.psi @ eta_ddot
    if coupled:
        a = a + 2 * cross(Omega, e.psi @ eta_dot)
    f = e.mass[:, None] * (a - g_b)
    w_dot = Omega_dot + e.phi_r @ eta_ddot
    moment = cross(e.offset, f) + jnp.einsum("nij,nj->ni", e.inertia, w_dot)
    if coupled:
        w = Omega + e.phi_r @ eta_dot
        E = jnp.sum(cross(e.psi @ eta, f) + cross(Omega, jnp.einsum("nij,nj->ni", e.inertia, w)), axis=0)
        relief = system.MgR @ (system.M_RR_inv @ jnp.concatenate([jnp.zeros(3), E]))
        return jnp.concatenate([f, moment], axis=1) + relief
    moment = moment + cross(Omega, jnp.einsum("nij,nj->ni", e.inertia, jnp.broadcast_to(Omega, e.offset.shape)))
    return jnp.concatenate([f, moment], axis=1)


def nodal_loads(system: EOMSystem, result, external: Float[Array, "T N 6"] | None = None, *,
                method: Method = "fsm", K_gg=None, gravity=None) -> Float[Array, "T N 6"]:
    """Nodal loads `L_g (T, N, 6)` along a `Result`.

    `external`: external nodal loads `P_ext (T, N, 6)` (aerodynamics,
    thrust), e.g. from `flexjax.loads.external_nodal_loads`; `gravity`
    [m/s^2] defaults to the simulation's. `method`: "fsm" (coupled), "conventional" or
    "mdm" (needs `K_gg`).
    """
    if method == "mdm":
        if K_gg is None:
            raise ValueError("method='mdm' needs the stiffness K_gg (the model has none?)")
        phi = system.shapes.reshape(-1, system.n_modes)
        return jnp.einsum("gh,ha,ta->tg", K_gg, phi, result.eta).reshape(len(result.t), -1, 6)
    if method not in ("fsm", "conventional"):
        raise ValueError(f"method = {method!r}: must be 'fsm', 'conventional' or 'mdm'")
    g = jnp.asarray(result.gravity if gravity is None else gravity, dtype=float)
    T, N = len(result.t), system.shapes.shape[0]
    ext = jnp.zeros((T, N, 6)) if external is None else external
    return force_summation(system, result.states, (result.V_dot, result.Omega_dot, result.eta_ddot), ext, g,
                           coupled=method == "fsm")


def force_summation(system: EOMSystem, states, accelerations, external, gravity, coupled: bool = True):
    """`L_g = P_ext - I_g` (T, N, 6) from a `State` history (leaves with a
    leading time axis), accelerations `(V_dot, Omega_dot, eta_ddot)` (T, .),
    external nodal loads (T, N, 6) and gravity [m/s^2]."""
    g = jnp.asarray(gravity, dtype=float)

    def one(y, V_d, Om_d, eta_dd, ext):
        g_b = body_to_earth(y.quaternion).T @ jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
        return ext - inertial_nodal_loads(system, y.V, y.Omega, y.eta, y.eta_dot, V_d, Om_d, eta_dd, g_b,
                                          coupled=coupled)

    return jax.vmap(one)(states, *accelerations, external)


def external_nodal_loads(loads, system: EOMSystem, result) -> Float[Array, "T N 6"]:
    """External nodal loads `P_ext (T, N, 6)` of a load model along a result."""
    return jax.vmap(lambda t, y, *a: loads.nodal(t, y, system, a))(
        result.t, result.states, result.V_dot, result.Omega_dot, result.eta_ddot)


def residuals(system: EOMSystem, result, L_g: Float[Array, "T N 6"]) -> dict[str, Float[Array, " T"]]:
    """Relative residuals of the loads identities at every output time:
    `elastic = |Phi_E' L_g - (K eta + B eta_dot)| / scale`,
    `rigid = |Phi_R' L_g| / scale`, with `scale` the norm of the projections
    of the separate nodal magnitudes `|L_g|` (so that a residual near 1 means
    no cancellation at all)."""
    t = system.tensors
    elastic = jnp.einsum("nka,tnk->ta", system.shapes, L_g)
    rigid = jnp.einsum("nkr,tnk->tr", system.rigid_modes, L_g)
    target = result.eta @ t.K_EE.T + result.eta_dot @ t.B_EE.T
    scale_e = jnp.linalg.norm(jnp.einsum("nka,tnk->ta", jnp.abs(system.shapes), jnp.abs(L_g)), axis=1)
    scale_r = jnp.linalg.norm(jnp.einsum("nkr,tnk->tr", jnp.abs(system.rigid_modes), jnp.abs(L_g)), axis=1)
    ratio = lambda num, den: jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0)  # no loads: 0
    return {
        "elastic": ratio(jnp.linalg.norm(elastic - target, axis=1), scale_e),
        "rigid": ratio(jnp.linalg.norm(rigid, axis=1), scale_r),
    }
