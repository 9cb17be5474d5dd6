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

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._forcing import AbstractTimeFunction
from ._gust import OneMinusCosineGust


class GustSums(AbstractTimeFunction):
    """`sum_j c_jr u_j(t)` and `sum_j c_jr du_j/dt(t)` of a 1-cos gust over
    points of body x, for fixed columns `c (P, r)` (see the module's docs).

    Build it with `GustSums.of(gust, x, columns)`; call it with the time [s]:
    it returns both sums, `(r,)` each, in [m/s] and [m/s^2] times the
    columns' units.
    """

    gust: OneMinusCosineGust
    x_sorted: Float[Array, " P"]
    prefix: Float[Array, "3 P+1 r"]

    @classmethod
    def of(cls, gust: OneMinusCosineGust, x: Float[Array, " P"], columns: Float[Array, "P r"]) -> "GustSums":
        order = jnp.argsort(x)
        xs, c = x[order], columns[order]
        kappa_x = (jnp.pi / gust.gradient_m) * xs
        parts = jnp.stack([c, c * jnp.cos(kappa_x)[:, None], c * jnp.sin(kappa_x)[:, None]])
        zero = jnp.zeros((3, 1, c.shape[1]))
        return cls(gust, xs, jnp.concatenate([zero, _prefix_sums(parts)], axis=1))

    def __call__(self, t) -> tuple[Float[Array, " r"], Float[Array, " r"]]:
        g = self.gust
        front = g.x_front - g.airspeed * t  # the gust's front edge in body x
        # Comparisons with every point, one fused operation: cheaper than a binary search's loop of
        # small steps in every evaluation.
        lo = jnp.searchsorted(self.x_sorted, front, side="left", method="compare_all")
        hi = jnp.searchsorted(self.x_sorted, front + 2 * g.gradient_m, side="right", method="compare_all")
        S0, Sc, Ss = self.prefix[:, hi] - self.prefix[:, lo]
        kappa = jnp.pi / g.gradient_m
        phi = kappa * (g.airspeed * t - g.x_front)
        cos, sin = jnp.cos(phi), jnp.sin(phi)
        half = 0.5 * g.velocity
        return half * (S0 - cos * Sc + sin * Ss), half * kappa * g.airspeed * (sin * Sc + cos * Ss)


def _prefix_sums(a: Float[Array, "k P r"]) -> Float[Array, "k P r"]:
    """`cumsum(a, axis=1)` in blocks of about `sqrt(P)`: the sums within
    each block and the totals of the blocks before it, each a product with
    a triangular matrix of ones. The same sums as `jnp.cumsum` (to rounding);
    XLA's CPU backend lowers a cumulative sum over hundreds of panels to a
    tree of a few dozen reduce-window kernels, and its reverse-mode
    derivative to as many again."""
    k, n, r = a.shape
    b = math.isqrt(max(n - 1, 0)) + 1
    m = -(-n // b)
    blocks = jnp.pad(a, ((0, 0), (0, m * b - n), (0, 0))).reshape(k, m, b, r)
    within = jnp.einsum("ij,kmjr->kmir", np.tril(np.ones((b, b))), blocks)
    before = jnp.einsum("ij,kjr->kir", np.tril(np.ones((m, m)), -1), within[:, :, -1])
    return (within + before[:, :, None]).reshape(k, m * b, r)[:, :n]
