"""Rational function approximation (Roger) of the unsteady panel aerodynamics.

The panel matrix `H(k) = T Q_jj(k)` maps the normalwash of every panel to
forces on some rows `T` (the generalised coordinates `G`, or the grid DOFs
for force summation) per unit dynamic pressure. Roger's form in the reduced
Laplace variable `p = i k b` (`b` the reference semichord, `k = omega / U`
[1/m]):

    H(p) ~ A0 + A1 p + sum_l A_l p / (p + beta_l),     A0 = H(0) exactly

is fitted by linear least squares over the reduced-frequency range, real and
imaginary parts together (`fit_rfa`). In the time domain, with `w(t)` the
panel normalwash, the lag terms can be realised in two ways (theory §8):

- **row states** (`basis = None`): one lag vector per pole over the rows,
  `x_l_dot = -(U/b) beta_l x_l + A_l w_dot`, forces `A0 w + A1 (b/U) w_dot +
  sum_l x_l`. L x rows states; each evaluation costs `L x rows x P`.
- **input states** (`basis` B, P x m, orthonormal): the lag terms are fitted
  on the normalwash patterns the aircraft can produce, `w = B u` (its rigid
  and elastic motion, control surfaces and the panel-wise delayed gust
  patterns up to the fitted frequency, `input_basis`), and each pole filters
  the input, `y_l_dot = -(U/b) beta_l y_l + B' w_dot`, forces `A0 w +
  A1 (b/U) B' w_dot + sum_l A_l y_l` with `A1, A_l` rows x m. L x m states,
  independent of grids and panels; the rows stay the grid DOFs, so nodal
  loads are exact in this form, and the generalised forces need only the
  small products `Phi' A_l` (`generalised`). `A0 w` keeps every panel pattern
  (the quasi-steady part is exact for any normalwash); the part of `w_dot`
  outside the span of `B` has no unsteady increment.

The panel-input matrix contains the wake delays between surfaces (wing to
tail), which are not rational: expect 8 poles with input states, 10-16 with
row states, for a 2 % fit up to reduced frequency 1.2; `fit_rfa` reports the
error per reduced frequency.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._patterns import motion_patterns


class RationalApproximation(eqx.Module):
    """Fitted Roger approximation: `A0 (R, P)`, `A1 (R, I)`, lag matrices
    `A (L, R, I)` (`I = P` panels, or `m` input directions with a `basis`),
    reduced `poles (L,)`, `semichord_m` [m], fitted reduced frequencies
    `k_reduced (K,)` and the relative fit error per frequency `error (K,)`
    (Frobenius norm of the misfit over that of `H(k)`, on the input
    directions `basis` where there is one); `projection (6+n, R)` maps the
    rows to generalised forces when they are grid DOFs (a nodal RFA), else
    `None`; `basis (P, m)` the orthonormal input directions of input-state
    lags, else `None`.

    `generalised` (`GeneralisedRFA`) holds the matrices the equations of
    motion use; set it with `with_projection` whenever `projection` or the
    mode shapes change.
    """

    A0: Float[Array, "R P"]
    A1: Float[Array, "R I"]
    A: Float[Array, "L R I"]
    poles: Float[Array, " L"]
    semichord_m: float = eqx.field(static=True)
    k_reduced: Float[Array, " K"] = eqx.field(converter=np.asarray)
    error: Float[Array, " K"] = eqx.field(converter=np.asarray)
    projection: Float[Array, "k R"] | None = None
    basis: Float[Array, "P m"] | None = None
    generalised: "GeneralisedRFA | None" = None

    @property
    def n_poles(self) -> int:
        return self.poles.shape[0]

    @property
    def state_shape(self) -> tuple[int, int]:
        """Shape of the lag states `(L, rows)` or `(L, m)` (input states)."""
        return tuple(self.A.shape[:2]) if self.basis is None else (self.A.shape[0], self.basis.shape[1])

    def evaluate(self, k_reduced) -> np.ndarray:
        """The approximation `H(i k b)` at reduced frequencies `(K,)`, complex,
        `(K, R, P)` (input states: on the panels, through `basis'`)."""
        p = 1j * np.atleast_1d(k_reduced)[:, None, None]
        A0, A1, A = (np.asarray(x) for x in (self.A0, self.A1, self.A))
        lags = sum(A[l] * p / (p + float(self.poles[l])) for l in range(self.n_poles))
        unsteady = A1 * p + lags
        if self.basis is not None:
            unsteady = unsteady @ np.asarray(self.basis).T
        return A0 + unsteady

    def with_projection(self, projection, system=None) -> "RationalApproximation":
        """The approximation with `projection (6+n, R)` (grid rows to
        generalised forces, e.g. of other mode shapes; `None` for rows that
        are the generalised coordinates) and its `generalised` matrices, with
        the added mass and input kinematics of `system` (an `AeroSystem` of
        the same modes) where given."""
        P = (lambda a: a) if projection is None else (lambda a: jnp.einsum("kr,...ri->...ki", projection, a))
        g = GeneralisedRFA(P(self.A0), P(self.A1), None if self.basis is None else P(self.A))
        if system is not None:
            g = g.with_system(system, self.basis, None if projection is None else self.A0)
        return eqx.tree_at(lambda r: (r.projection, r.generalised), self, (projection, g),
                           is_leaf=lambda x: x is None)


class GeneralisedRFA(eqx.Module):
    """The matrices of an RFA that one vector-field evaluation needs, so that
    it does only matrix-vector products with `6+n` or `m` rows (theory §8):

    - `G0 (6+n, P)` = `Phi' A0`; `F1 (6+n, I)` = `Phi' A1`; `G_lag (L, 6+n, m)`
      = `Phi' A_l` for input states, else `None` (row states carry the lag
      forces themselves);
    - with an `AeroSystem` (`with_system`): `F1_rates (6+n, 3+n)`, the added
      mass of the angular and elastic accelerations, `F1 B' [r x n, n . u]`;
      for input states the kinematics of the normalwash in the input
      directions, `B' n (m, 3)`, `B' (r x n) (m, 3)`, `B' (n . u) (m, n)`,
      `B' (theta_a x n) (m, 3, n)` and `B' (h_c x n) (C, m, 3)`; `G0` on
      the motion patterns (`G0_motion (6+n, M)`, `AeroSystem.motion_coordinates`) and the lift tilt on the input
      directions, `tilt_basis (6, 6+n, m)` (`AeroSystem.tilt B`);
    - for the nodal loads of a nodal RFA with input states (`with_system` with `nodal_A0`):
      `A0` on the motion patterns, `A0_motion (6N, M)`, and the steady
      pressures on the motion patterns and the input directions,
      `Q_motion (P, M)` and `Q_basis (P, m)` (the lift tilt), so that the
      loads at an output time touch a panel-sized matrix only for the gust.
    """

    G0: Float[Array, "k P"]
    F1: Float[Array, "k I"]
    G_lag: Float[Array, "L k m"] | None
    F1_rates: Float[Array, "k r"] | None = None
    B_normal: Float[Array, "m 3"] | None = None
    B_r_cross_n: Float[Array, "m 3"] | None = None
    B_n_dot_u: Float[Array, "m n"] | None = None
    B_tilt: Float[Array, "m 3 n"] | None = None
    B_control: Float[Array, "C m 3"] | None = None
    G0_motion: Float[Array, "k M"] | None = None
    tilt_basis: Float[Array, "6 k m"] | None = None
    A0_motion: Float[Array, "R M"] | None = None
    Q_motion: Float[Array, "P M"] | None = None
    Q_basis: Float[Array, "P m"] | None = None

    def with_system(self, system, basis, nodal_A0=None) -> "GeneralisedRFA":
        """With the added mass and input kinematics of `system`, and with
        `nodal_A0 (6N, P)` (a nodal RFA's steady rows, input states) the
        matrices of its nodal loads."""
        rates = jnp.concatenate([system.r_cross_n, system.n_dot_u], axis=1)
        if basis is None:
            return eqx.tree_at(lambda g: g.F1_rates, self, self.F1 @ rates, is_leaf=lambda x: x is None)
        Bt = basis.T
        tilt = jnp.cross(jnp.moveaxis(system.theta_j, 2, 1), system.normal[:, None, :])  # (P, n, 3)
        B_rates = Bt @ rates
        K = motion_patterns(system.normal, system.r_cross_n, system.n_dot_u, system.theta_j,
                            system.control_rotation)
        nodal = (None, None, None) if nodal_A0 is None else (nodal_A0 @ K, system.Q @ K, system.Q @ basis)
        return GeneralisedRFA(self.G0, self.F1, self.G_lag, self.F1 @ B_rates, Bt @ system.normal, B_rates[:, :3],
                              B_rates[:, 3:], jnp.einsum("mp,pad->mda", Bt, tilt),
                              jnp.einsum("mp,cpd->cmd", Bt, system.control_rotation), self.G0 @ K,
                              system.tilt @ basis, *nodal)


def default_poles(n_poles: int, k_max: float, spread=(0.03, 1.0)) -> np.ndarray:
    """Reduced poles spread geometrically over `spread` x k_max."""
    return k_max * np.geomspace(spread[0], spread[1], n_poles)


# Input-state poles from 0.15 to 1.5 k_max. Measured on the default transport
# (8 poles, k_max = 1.2; benchmarks/bench_rfa_agreement.py): peak wing-root
# shear and bending of 1-cos gusts H = 9-107 m within 0.44 % of the 16-pole
# row-state Roger RFA, max fit error 0.7 %. Neighbouring spreads fit as well
# but agree less: (0.2, 2) 1.8 % (H = 9 m) and -1.1 % (30 m), (0.15, 1.2)
# -1.3 %, (0.1, 1.5) -2.5 %; (0.3, 3) diverges at H = 9 m (its fastest lag
# is stiff at a 5 ms step). Over 0.03-1 k_max (Roger's spread) the fit error
# is 5 %.
INPUT_STATE_SPREAD = (0.15, 1.5)


def fit_rfa(
    H: np.ndarray, k_reduced, semichord_m: float, *, n_poles: int = 14, poles=None,
) -> RationalApproximation:
    """Fit Roger's form to `H (K, R, P)` (complex) given at `k_reduced (K,)`,
    which must start with 0 (held exact). For input states pass `H B` and
    set `A0` and `basis` afterwards (`fit_model_rfa`)."""
    k = np.asarray(k_reduced, float)
    if k[0] != 0.0:
        raise ValueError("k_reduced[0] must be 0: Q(k = 0) is held exact")
    poles = default_poles(n_poles, k.max()) if poles is None else np.asarray(poles, float)
    H = np.asarray(H)
    D = (H - H[0]).reshape(len(k), -1)
    re = [np.zeros_like(k)] + [k**2 / (k**2 + b**2) for b in poles]
    im = [k] + [k * b / (k**2 + b**2) for b in poles]
    fit_basis = np.concatenate([np.stack(re, 1), np.stack(im, 1)])
    coef, *_ = np.linalg.lstsq(fit_basis, np.concatenate([D.real, D.imag]), rcond=None)
    coef = coef.reshape((1 + len(poles),) + H.shape[1:])
    p = 1j * k[:, None, None]
    fitted = H[0] + coef[0] * p + sum(coef[1 + l] * p / (p + b) for l, b in enumerate(poles))
    error = np.linalg.norm((fitted - H).reshape(len(k), -1), axis=1) / np.linalg.norm(H.reshape(len(k), -1), axis=1)
    rfa = RationalApproximation(
        jnp.asarray(H[0].real), jnp.asarray(coef[0]), jnp.asarray(coef[1:]), jnp.asarray(poles), float(semichord_m),
        k, error,
    )
    return rfa.with_projection(None)


def default_reduced_frequencies(k_max: float = 1.2, n: int = 14) -> np.ndarray:
    """0 and `n` reduced frequencies spread geometrically up to `k_max`."""
    return np.concatenate([[0.0], np.geomspace(0.01 * k_max, k_max, n)])
