"""Rational function approximation (Roger) of the unsteady panel aerodynamics.

The generalised panel matrix `H(k) = G Q_jj(k)` maps the normalwash of every
panel to the generalised forces (rigid body and elastic), per unit dynamic
pressure. Roger's form in the reduced Laplace variable `p = i k b` (`b` the
reference semichord, `k = omega / U` [1/m]):

    H(p) ~ A0 + A1 p + sum_l A_l p / (p + beta_l),     A0 = H(0) exactly

is fitted by linear least squares over the reduced-frequency range, real and
imaginary parts together. In the time domain, with `w(t)` the panel
normalwash,

    F / q = A0 w + A1 (b / U) w_dot + sum_l x_l,
    x_l_dot = -(U / b) beta_l x_l + A_l w_dot,

so the lag states `x_l` are one vector per pole of the rows of `H`: 6 + n
for the generalised form above (`fit_model_rfa`), 6N for the nodal form
(`fit_model_rfa(..., nodal=True)`, rows `T_g Q_jj(k)` at the grid DOFs, for
force summation; theory §8). The input stays panel-wise, a gust with each
panel's own penetration delay included. The panel-input matrix contains the
wake delays between surfaces (wing to tail), which are not rational: expect to
need 10-16 poles for a 2 % fit up to reduced frequency 1; `fit_rfa` reports
the error.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


class RationalApproximation(eqx.Module):
    """Fitted Roger approximation: `A0 (k, P)`, `A1 (k, P)`, lag matrices
    `A (L, k, P)`, reduced `poles (L,)`, `semichord_m` [m], fitted reduced
    frequencies `k_reduced (K,)` and the relative fit error per frequency
    `error (K,)` (Frobenius norm of the misfit over that of `H(k)`);
    `projection (6+n, R)` maps the rows to generalised forces when they are
    grid DOFs (a nodal RFA), else `None`."""

    A0: Float[Array, "k P"]
    A1: Float[Array, "k P"]
    A: Float[Array, "L k P"]
    poles: Float[Array, " L"]
    semichord_m: float = eqx.field(static=True)
    k_reduced: Float[Array, " K"] = eqx.field(converter=np.asarray)
    error: Float[Array, " K"] = eqx.field(converter=np.asarray)
    projection: Float[Array, "k R"] | None = None

    @property
    def n_poles(self) -> int:
        return self.poles.shape[0]

    def evaluate(self, k_reduced) -> np.ndarray:
        """The approximation `H(i k b)` at reduced frequencies `(K,)`, complex."""
        p = 1j * np.atleast_1d(k_reduced)[:, None, None]
        A0, A1, A = (np.asarray(x) for x in (self.A0, self.A1, self.A))
        lags = sum(A[l] * p / (p + float(self.poles[l])) for l in range(self.n_poles))
        return A0 + A1 * p + lags


def default_poles(n_poles: int, k_max: float) -> np.ndarray:
    """Reduced poles spread geometrically over (0.03 .. 1) x k_max."""
    return k_max * np.geomspace(0.03, 1.0, n_poles)


def fit_rfa(
    H: np.ndarray, k_reduced, semichord_m: float, *, n_poles: int = 14, poles=None
) -> RationalApproximation:
    """Fit Roger's form to `H (K, k, P)` (complex) given at `k_reduced (K,)`,
    which must start with 0 (held exact)."""
    k = np.asarray(k_reduced, float)
    if k[0] != 0.0:
        raise ValueError("k_reduced[0] must be 0: Q(k = 0) is held exact")
    poles = default_poles(n_poles, k.max()) if poles is None else np.asarray(poles, float)
    H = np.asarray(H)
    D = (H - H[0]).reshape(len(k), -1)
    re = [np.zeros_like(k)] + [k**2 / (k**2 + b**2) for b in poles]
    im = [k] + [k * b / (k**2 + b**2) for b in poles]
    basis = np.concatenate([np.stack(re, 1), np.stack(im, 1)])
    coef, *_ = np.linalg.lstsq(basis, np.concatenate([D.real, D.imag]), rcond=None)
    coef = coef.reshape((1 + len(poles),) + H.shape[1:])
    rfa = RationalApproximation(
        jnp.asarray(H[0].real), jnp.asarray(coef[0]), jnp.asarray(coef[1:]), jnp.asarray(poles),
        float(semichord_m), k, np.zeros(len(k)),
    )
    misfit = rfa.evaluate(k) - H
    error = np.linalg.norm(misfit.reshape(len(k), -1), axis=1) / np.linalg.norm(H.reshape(len(k), -1), axis=1)
    return eqx.tree_at(lambda r: r.error, rfa, error)


def default_reduced_frequencies(k_max: float = 1.2, n: int = 14) -> np.ndarray:
    """0 and `n` reduced frequencies spread geometrically up to `k_max`."""
    return np.concatenate([[0.0], np.geomspace(0.01 * k_max, k_max, n)])
