"""The divergence guard every solve carries: a response that leaves the
physical range stops the integration at once, with the reason, instead of
running to the step limit."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from .._state import State
from ._eom import EOMSystem, VectorFieldArgs

MAX_RATE = 4 * jnp.pi
"""Angular rate [rad/s] beyond which a response counts as diverged (720
deg/s: beyond any aircraft's roll rate)."""


def deflection_bound(system: EOMSystem, eta: Float[Array, "*T n"]) -> Float[Array, "*T"]:
    """An upper bound [m] of the largest elastic grid translation,
    `sum_a |eta_a| reach_a` (no product with the mode shapes)."""
    return jnp.einsum("...a,a->...", jnp.abs(eta), system.mode_reach)


def diverged(t, y: State, args: VectorFieldArgs, **kwargs):
    """The divergence guard of every solve (a diffrax event, checked after
    each step): the elastic translation bound beyond the aircraft's size, an
    angular rate beyond `MAX_RATE`, or a state that is not finite. Such a
    solve stops there and fails with the time and the quantity
    (`flexjax.SimulationError`)."""
    finite = jnp.all(jnp.isfinite(y.V)) & jnp.all(jnp.isfinite(y.Omega)) & jnp.all(jnp.isfinite(y.eta))
    return ((deflection_bound(args.system, y.eta) > args.system.size_m)
            | (jnp.linalg.norm(y.Omega) > MAX_RATE) | ~finite)
