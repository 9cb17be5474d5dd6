"""Weighted sums of a 1-cos gust over the panels in closed form.

The aerodynamics need the gust only through fixed weighted sums over the
panels, `sum_j c_jr u_j(t)` and the same of the rate (the gust's input
coordinates `B'(n.d u)`, its generalised force, its mean over the area).
For the 1-cos gust of `OneMinusCosineGust`, with `phi(t) = kappa (V t -
x_front)` and `kappa = pi / H`,

    u_j(t) = U_ds / 2 (1 - cos(phi + kappa x_j))    for the panels in the gust,

and the panels in the gust, `x_front - V t <= x_j <= x_front - V t + 2 H`,
are a contiguous range once sorted by `x`. So with the prefix sums of `c`,
`c cos(kappa x)` and `c sin(kappa x)` (made once per case),

    sum_j c_j u_j  = U_ds / 2 (S0 - cos(phi) Sc + sin(phi) Ss),
    sum_j c_j du_j = U_ds / 2 kappa V (sin(phi) Sc + cos(phi) Ss),

each `S` the difference of two rows of its prefix sum: an evaluation costs
two counts of the points behind the gust's edges and a few rows, instead
of a product with every panel. Both are exact (the edges of the gust need
no care: `u` and its rate vanish there).
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._forcing import AbstractTimeFunction
from ._gust import OneMinusCosineGust


class GustSums(AbstractTimeFunction):
    """`sum_j c_jr u_j(t)` and `sum_j c_jr du_j/dt(t)` of a 1-cos gust over
    points of body x, for fixed columns `c (P, r)` (see the module's docs).

    Build it with `GustSums.of(gust, x, columns)`; call it with the time [s]:
    it returns both sums, `(r,)` each, in [m/s] and [m/s^2] times the
    columns' units. `prefix[i]` holds the sums of `c`, `c cos(kappa x)` and
    `c sin(kappa x)` over the `i` points of least x.
    """

    gust: OneMinusCosineGust
    x_sorted: Float[Array, " P"]
    prefix: Float[Array, "P+1 3 r"]

    @classmethod
    def of(cls, gust: OneMinusCosineGust, x: Float[Array, " P"], columns: Float[Array, "P r"]) -> "GustSums":
        order = jnp.argsort(x)
        xs = x[order]
        kappa_x = (jnp.pi / gust.gradient_m) * xs
        weights = jnp.stack([jnp.ones_like(kappa_x), jnp.cos(kappa_x), jnp.sin(kappa_x)], axis=1)  # (P, 3)
        return cls(gust, xs, _prefix_sums(weights, columns, order))

    def __call__(self, t) -> tuple[Float[Array, " r"], Float[Array, " r"]]:
        g = self.gust
        front = g.x_front - g.airspeed * t  # the gust's front edge in body x
        # Comparisons with every point, one fused operation: cheaper than a binary search's loop of
        # small steps in every evaluation.
        lo = jnp.searchsorted(self.x_sorted, front, side="left", method="compare_all")
        hi = jnp.searchsorted(self.x_sorted, front + 2 * g.gradient_m, side="right", method="compare_all")
        S0, Sc, Ss = self.prefix[hi] - self.prefix[lo]
        kappa = jnp.pi / g.gradient_m
        phi = kappa * (g.airspeed * t - g.x_front)
        cos, sin = jnp.cos(phi), jnp.sin(phi)
        half = 0.5 * g.velocity
        return half * (S0 - cos * Sc + sin * Ss), half * kappa * g.airspeed * (sin * Sc + cos * Ss)


def _prefix_sums(weights: Float[Array, "P 3"], columns: Float[Array, "P r"],
                 order: Int[Array, " P"]) -> Float[Array, "P+1 3 r"]:
    """`S[i] = sum_{j < i} weights[j, :, None] * columns[order[j], None, :]`
    for `i = 0..P`: one scan over the points that forms each point's three
    weighted rows as it adds them, emitting the sum before each point and,
    at a zero-weighted extra point, the total. The table is the set-up's
    one large array (3 x points x rows per case, 4.6 MB for an unsteady
    case of the default transport), written once and never formed
    unsummed: about 2.5 times faster for a sweep's cases than a cumulative
    sum of the stacked products, whether by `jnp.cumsum` (which XLA's CPU
    backend lowers to a tree of a few dozen reduce-window kernels, as many
    again in reverse mode) or by products with triangular matrices of ones.
    Its reverse mode is a scan too."""
    weights = jnp.concatenate([weights, jnp.zeros((1, 3), weights.dtype)])
    c = columns[jnp.concatenate([order, order[-1:]])]  # (P+1, r): the sort's gather, padded

    def add(before, point):
        w, row = point
        return before + w[:, None] * row[None, :], before

    zero = jnp.zeros((3, columns.shape[1]), jnp.result_type(weights, columns))
    return jax.lax.scan(add, zero, (weights, c))[1]
