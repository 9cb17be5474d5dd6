"""Loads recovery: force summation and mode displacement (theory §9,
[R] section III, eq. 46-56).

Nodal loads `L_g (N, 6)` at the grids: force and moment (about the grid)
that the rest of the structure must carry, `L_g = P_ext - I_g` with the
external nodal loads `P_ext` and the nodal inertia minus gravity loads `I_g`
of the coupling form the equations of motion were solved with
(`AbstractCoupling.inertial_loads`: the coupled force summation for "full"
and "physical", the conventional one for "none"). With the coupled form,
exactly (to round-off),

    Phi_E' L_g = K_EE eta + B_EE eta_dot,     Phi_R' L_g = 0        ([R] eq. 56)

`residuals` evaluates both. The conventional form misses the first by
about 1 % in a rolling maneuver.

Mode displacement method: `L_g = K_gg Phi eta`, the elastic forces, for
models with stiffness.
"""


import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._dynamics._eom import AbstractCoupling, CouplingName, EOMSystem, get_coupling
from .._kinematics import body_to_earth

Method = str  # "fsm", "conventional" or "mdm"; checked with a message


def nodal_loads(system: EOMSystem, result, external: Float[Array, "T N 6"] | None = None, *,
                method: Method | None = None, K_gg=None, gravity=None) -> Float[Array, "T N 6"]:
    """Nodal loads `L_g (T, N, 6)` [N, N m] along a `Result`.

    `external`: external nodal loads `P_ext (T, N, 6)` (aerodynamics,
    thrust), e.g. from `flexjax.loads.external_nodal_loads`; `gravity`
    [m/s^2] defaults to the simulation's. `method`: default the force
    summation consistent with the result's coupling; "fsm" (coupled),
    "conventional", or "mdm" (needs `K_gg`).
    """
    if method == "mdm":
        if K_gg is None:
            raise ValueError("method='mdm' needs the stiffness K_gg (the model has none?)")
        phi = system.shapes.reshape(-1, system.n_modes)
        return jnp.einsum("gh,ha,ta->tg", K_gg, phi, result.eta).reshape(len(result.t), -1, 6)
    methods = {None: result.coupling, "fsm": "full", "conventional": "none"}
    if method not in methods:
        raise ValueError(f"method = {method!r}: must be None, 'fsm', 'conventional' or 'mdm'")
    g = jnp.asarray(result.gravity if gravity is None else gravity, dtype=float)
    T, N = len(result.t), system.shapes.shape[0]
    ext = jnp.zeros((T, N, 6)) if external is None else external
    return force_summation(system, result.states, result.accelerations, ext, g, coupling=methods[method])


def force_summation(system: EOMSystem, states, accelerations, external, gravity,
                    coupling: CouplingName | AbstractCoupling = "full") -> Float[Array, "T N 6"]:
    """`L_g = P_ext - I_g` (T, N, 6) from a `State` history (leaves with a
    leading time axis), accelerations `(V_dot, Omega_dot, eta_ddot)` (T, .),
    external nodal loads (T, N, 6) and gravity [m/s^2], with the inertia
    loads of `coupling`."""
    coupling = get_coupling(coupling)
    g = jnp.asarray(gravity, dtype=float)

    def one(y, V_d, Om_d, eta_dd, ext):
        g_b = body_to_earth(y.quaternion).T @ jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
        return ext - coupling.inertial_loads(system, y, (V_d, Om_d, eta_dd), g_b)

    return jax.vmap(one)(states, *accelerations, external)


def external_nodal_loads(forcing, system: EOMSystem, result) -> Float[Array, "T N 6"]:
    """External nodal loads `P_ext (T, N, 6)` of a load model along a result
    (or a `Solution`: anything with times, states and accelerations)."""
    ts = result.t if hasattr(result, "t") else result.ts
    return jax.vmap(lambda t, y, *a: forcing.nodal(t, y, system, a))(ts, result.states, *result.accelerations)


def residuals(system: EOMSystem, result, L_g: Float[Array, "T N 6"]) -> dict[str, Float[Array, " T"]]:
    """Relative residuals of the loads identities at every output time:
    `elastic = |Phi_E' L_g - (K eta + B eta_dot)| / scale`,
    `rigid = |Phi_R' L_g| / scale`, with `scale` the norm of the projections
    of the separate nodal magnitudes `|L_g|` (so that a residual near 1 means
    no cancellation at all)."""
    t = system.tensors
    elastic = jnp.einsum("nka,tnk->ta", system.shapes, L_g)
    rigid = jnp.einsum("nkr,tnk->tr", system.rigid_modes, L_g)
    target = result.states.eta @ t.K_EE.T + result.states.eta_dot @ t.B_EE.T
    scale_e = jnp.linalg.norm(jnp.einsum("nka,tnk->ta", jnp.abs(system.shapes), jnp.abs(L_g)), axis=1)
    scale_r = jnp.linalg.norm(jnp.einsum("nkr,tnk->tr", jnp.abs(system.rigid_modes), jnp.abs(L_g)), axis=1)
    ratio = lambda num, den: jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0)  # no loads: 0
    return {
        "elastic": ratio(jnp.linalg.norm(elastic - target, axis=1), scale_e),
        "rigid": ratio(jnp.linalg.norm(rigid, axis=1), scale_r),
    }


