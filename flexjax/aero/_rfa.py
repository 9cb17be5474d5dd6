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
  patterns up to the fitted frequency, `input_basis`), in Karpel's
  minimum-state form

      H(p) B ~ A0 B + A1 p + D (p I - R)^-1 E p,      R = -diag(beta_j),

  `D` rows x n, `E` n x m (`fit_minimum_state`): n lag states `x_dot =
  -(U/b) beta x + E B' w_dot`, forces `A0 w + A1 (b/U) B' w_dot + D x`. The
  count n is chosen (default 16 per pole, 128), independent of grids, panels
  and inputs; Roger's form on the input directions (each pole filtering
  every input, n = L m) is the special case `E` = stacked identities. The
  rows stay the grid DOFs, so nodal loads are exact in this form, and the
  generalised forces need only the small products `Phi' D`, `Phi' A1`
  (`generalised`). `A0 w` keeps every panel pattern (the quasi-steady part
  is exact for any normalwash); the part of `w_dot` outside the span of
  `B` has no unsteady increment.

The panel-input matrix contains the wake delays between surfaces (wing to
tail), which are not rational: expect 8 poles with input states, 10-16 with
row states, for a 2 % fit up to reduced frequency 1.2; `fit_rfa` reports the
error per reduced frequency.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import InputError
from ._patterns import motion_patterns


class RationalApproximation(eqx.Module):
    """Fitted rational approximation: `A0 (R, P)`, `A1 (R, I)`, reduced
    `poles`, `semichord_m` [m], fitted reduced frequencies `k_reduced (K,)`
    and the relative fit error per frequency `error (K,)` (Frobenius norm of
    the misfit over that of `H(k)`, on the input directions `basis` where
    there is one); `projection (6+n, R)` maps the rows to generalised forces
    when they are grid DOFs (a nodal RFA), else `None`.

    The lag terms, by realisation (see the module's docs):

    - row states (`basis = None`): `A (L, R, P)`, one matrix per pole
      `poles (L,)`;
    - input states (`basis (P, m)` orthonormal input directions): the
      minimum-state form, `A (R, n)` the lag outputs `D`, `lag_inputs (n, m)`
      the lag inputs `E`, `poles (n,)` one per lag state.

    `generalised` (`GeneralisedRFA`) holds the matrices the equations of
    motion use; set it with `with_projection` whenever `projection` or the
    mode shapes change.
    """

    A0: Float[Array, "R P"]
    A1: Float[Array, "R I"]
    A: Float[Array, "L R P"] | Float[Array, "R n"]
    poles: Float[Array, " L"]
    semichord_m: float = eqx.field(static=True)
    k_reduced: Float[Array, " K"] = eqx.field(converter=np.asarray)
    error: Float[Array, " K"] = eqx.field(converter=np.asarray)
    projection: Float[Array, "k R"] | None = None
    basis: Float[Array, "P m"] | None = None
    generalised: "GeneralisedRFA | None" = None
    lag_inputs: Float[Array, "n m"] | None = None

    @property
    def n_poles(self) -> int:
        """Poles of row states; lag states (one pole each) of input states."""
        return self.poles.shape[0]

    @property
    def state_shape(self) -> tuple[int, ...]:
        """Shape of the lag states: `(L, rows)` (row states) or `(n,)`."""
        return tuple(self.A.shape[:2]) if self.lag_inputs is None else (self.poles.shape[0],)

    def evaluate(self, k_reduced) -> np.ndarray:
        """The approximation `H(i k b)` at reduced frequencies `(K,)`, complex,
        `(K, R, P)` (input states: on the panels, through `basis'`)."""
        p = 1j * np.atleast_1d(k_reduced)[:, None, None]
        A0, A1, A = (np.asarray(x) for x in (self.A0, self.A1, self.A))
        beta = np.asarray(self.poles)
        if self.lag_inputs is None:
            unsteady = A1 * p + sum(A[l] * p / (p + beta[l]) for l in range(self.n_poles))
        else:
            unsteady = A1 * p + (A * (p / (p + beta))) @ np.asarray(self.lag_inputs)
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
            g = g.with_system(system, self.basis, self.lag_inputs,
                              None if projection is None else (self.A0, self.A1))
        return eqx.tree_at(lambda r: (r.projection, r.generalised), self, (projection, g),
                           is_leaf=lambda x: x is None)


class GeneralisedRFA(eqx.Module):
    """The matrices of an RFA that one vector-field evaluation needs, so that
    it does only matrix-vector products with `6+n` or `n_lag` rows (theory §8):

    - `G0 (6+n, P)` = `Phi' A0`; `F1 (6+n, I)` = `Phi' A1`; `G_lag (6+n,
      n_lag)` = `Phi' D` for input states, else `None` (row states carry the
      lag forces themselves);
    - with an `AeroSystem` (`with_system`): `F1_rates (6+n, 3+n)`, the added
      mass of the angular and elastic accelerations, `F1 B' [r x n, n . u]`;
      for input states the normalwash's input terms on the motion
      coordinates (`AeroSystem.motion_coordinates`, the patterns `K`):
      `G0_motion (6+n, M)` = `G0 K`, `F1_motion (6+n, M)` = `F1 B' K`,
      `E_motion (n_lag, M)` = `E B' K`; and the rows a gust's panel-wise
      normalwash meets, `gust_rows (5 (6+n) + n_lag, P)`: `G0`,
      `F1 B'`, `E B'` and the lift tilt of the input-projected normalwash
      `tilt B B'` (`AeroSystem.tilt`, `gust_parts` splits them);
    - for the nodal loads of a nodal RFA with input states (`with_system`
      with `nodal`): the steady and the `A1` rows on the motion patterns,
      `A0_motion (6N, M)`, `A1_motion (6N, M)` = `A1 B' K`, and the steady
      pressures on the motion patterns and the input directions,
      `Q_motion (P, M)` and `Q_basis (P, m)` (the lift tilt), so that the
      loads at an output time touch a panel-sized matrix only for the gust.
    """

    G0: Float[Array, "k P"]
    F1: Float[Array, "k I"]
    G_lag: Float[Array, "k n_lag"] | None
    F1_rates: Float[Array, "k r"] | None = None
    G0_motion: Float[Array, "k M"] | None = None
    F1_motion: Float[Array, "k M"] | None = None
    E_motion: Float[Array, "n_lag M"] | None = None
    gust_rows: Float[Array, "g P"] | None = None
    A0_motion: Float[Array, "R M"] | None = None
    A1_motion: Float[Array, "R M"] | None = None
    Q_motion: Float[Array, "P M"] | None = None
    Q_basis: Float[Array, "P m"] | None = None

    def with_system(self, system, basis, lag_inputs=None, nodal=None) -> "GeneralisedRFA":
        """With the added mass and input kinematics of `system`, and with
        `nodal = (A0 (6N, P), A1 (6N, m))` (a nodal RFA's rows, input
        states) the matrices of its nodal loads."""
        rates = jnp.concatenate([system.r_cross_n, system.n_dot_u], axis=1)
        if basis is None:
            return eqx.tree_at(lambda g: g.F1_rates, self, self.F1 @ rates, is_leaf=lambda x: x is None)
        Bt = basis.T
        K = motion_patterns(system.normal, system.r_cross_n, system.n_dot_u, system.theta_j,
                            system.control_rotation)
        BK = Bt @ K  # (m, M): the motion patterns in the input directions
        tilt = (system.tilt @ basis).reshape(-1, basis.shape[1])  # (3 (6+n), m)
        gust_rows = jnp.concatenate([self.G0, (jnp.concatenate([self.F1, lag_inputs, tilt]) @ Bt)])
        F1_motion = self.F1 @ BK
        matrices = (self.F1 @ (Bt @ rates), self.G0 @ K, F1_motion, lag_inputs @ BK, gust_rows)
        nodal = (None,) * 4 if nodal is None else (nodal[0] @ K, nodal[1] @ BK, system.Q @ K, system.Q @ basis)
        return GeneralisedRFA(self.G0, self.F1, self.G_lag, *matrices, *nodal)

    def gust_parts(self, sums: Float[Array, " g"]):
        """`gust_rows @ v` split into `G0 v`, `F1 B' v`, `E B' v` (the lag
        inputs) and the lift's turn `(3, 6+n)` (`AeroSystem.lift_tilt`)."""
        k, n_lag = self.G0.shape[0], self.E_motion.shape[0]
        return sums[:k], sums[k:2 * k], sums[2 * k:2 * k + n_lag], sums[2 * k + n_lag:].reshape(3, k)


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
    rfa = RationalApproximation(
        jnp.asarray(H[0].real), jnp.asarray(coef[0]), jnp.asarray(coef[1:]), jnp.asarray(poles), float(semichord_m),
        k, _fit_error(fitted, H),
    )
    return _finite(rfa, f"fit_rfa ({len(poles)} poles)", "fewer poles, or reduced frequencies that are distinct "
                   "and finite").with_projection(None)


@eqx.filter_jit
def _alternate(G, FF, D, E, iterations: int):
    """`iterations` alternations of the minimum-state fit's two linear
    least-squares problems (`fit_minimum_state`), `G = F' data (n, R, m)`."""
    ridge = 1e-12 * jnp.eye(FF.shape[0])

    def step(_, DE):
        D, E = DE
        M = FF * (E @ E.T)
        D = jnp.linalg.solve(M + ridge * jnp.trace(M), jnp.einsum("jri,ji->jr", G, E)).T
        M = FF * (D.T @ D)
        E = jnp.linalg.solve(M + ridge * jnp.trace(M), jnp.einsum("jri,rj->ji", G, D))
        scale = jnp.linalg.norm(E, axis=1, keepdims=True)  # each state's input of unit size
        return D * scale.T, E / scale

    return jax.lax.fori_loop(0, iterations, step, (D, E))


def fit_minimum_state(H: np.ndarray, k_reduced, semichord_m: float, poles, states_per_pole: int, *,
                      iterations: int = 100) -> RationalApproximation:
    """Fit the minimum-state form `H(p) ~ H(0) + A1 p + D diag(p / (p +
    beta)) E` to `H (K, R, m)` (complex; the rows on the input directions)
    with `states_per_pole` lag states at each of `poles (L,)`.

    Karpel's form is bilinear in `D` and `E`: with `A1` eliminated (it is
    the least-squares fit of the misfit's imaginary part per entry) each of
    them is a linear least-squares problem when the other is fixed, one
    `n x n` normal equation shared by all rows (or all inputs), whose
    matrix is the Hadamard product of the lag functions' Gram matrix and
    `E E'` (or `D' D`). Started from Roger's fit on the inputs (`fit_rfa`)
    truncated per pole to its leading singular directions, `iterations`
    alternations; the misfit is weighted by `1 / |H(k)|` per frequency,
    the relative error that `error` reports. Where `states_per_pole` reaches
    the inputs, this is Roger's fit itself (`E` stacked identities).

    Set `A0` and `basis` on the result (`fit_model_rfa`)."""
    roger = fit_rfa(H, k_reduced, semichord_m, poles=poles)
    A, poles = np.asarray(roger.A), np.asarray(roger.poles)
    L, R, m = A.shape
    r = min(int(states_per_pole), m)
    if r < 1:
        raise ValueError(f"fit_minimum_state: states_per_pole={states_per_pole}, expected at least 1")
    if r < m:  # a pole's lag matrix (R, m) has at most R directions: fewer rows than states (generalised rows)
        r = min(r, R)
    # Input directions that carry anything (the input basis pads with zero columns): more lag states per
    # pole than these make the alternation's normal equations singular.
    H_in = np.asarray(H).reshape(-1, m)
    active = int(np.sum(np.linalg.norm(H_in, axis=0) > 1e-12 * max(float(np.linalg.norm(H_in)), 1e-300)))
    if r < m and r > active:
        raise InputError(f"fit_minimum_state: states_per_pole={states_per_pole}, but the rows have only {active} "
                         f"non-zero input directions (of {m}): the minimum-state fit is singular; pass "
                         f"states_per_pole <= {active} (fit_model_rfa(..., states_per_pole={active}))")
    beta = np.repeat(poles, r)
    if r == m:  # every input filtered by every pole: Roger's form
        A1, D, E = np.asarray(roger.A1), np.concatenate(list(A), axis=1), np.tile(np.eye(m), (L, 1))
    else:
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        D = (U[..., :r] * sv[:, None, :r]).transpose(1, 0, 2).reshape(R, -1)
        E = Vt[:, :r].reshape(-1, m)
        k = np.asarray(k_reduced, float)
        H = np.asarray(H)
        weight = 1.0 / np.maximum(np.linalg.norm(H.reshape(len(k), -1), axis=1), 1e-300)

        def real(z):  # (K, ...) complex -> (2K, ...) real, weighted per frequency
            z = weight.reshape((-1,) + (1,) * (z.ndim - 1)) * z
            return np.concatenate([z.real, z.imag])

        p = 1j * k
        a1 = real(p)  # the A1 term's function of k
        keep = np.eye(2 * len(k)) - np.outer(a1, a1) / (a1 @ a1)  # A1 eliminated
        lags = real(p[:, None] / (p[:, None] + beta[None, :]))  # (2K, n)
        F = keep @ lags
        data = real(H - H[0])
        G = np.einsum("aj,ari->jri", F, (keep @ data.reshape(2 * len(k), -1)).reshape(data.shape), optimize=True)
        D, E = _alternate(jnp.asarray(G), jnp.asarray(F.T @ F), jnp.asarray(D), jnp.asarray(E), iterations)
        D, E = np.asarray(D), np.asarray(E)
        A1 = (np.einsum("a,ari->ri", a1, data) - (D * (a1 @ lags)) @ E) / (a1 @ a1)
    rfa = RationalApproximation(roger.A0, jnp.asarray(A1), jnp.asarray(D), jnp.asarray(beta), float(semichord_m),
                                roger.k_reduced, roger.error, lag_inputs=jnp.asarray(E))
    rfa = eqx.tree_at(lambda f: f.error, rfa, _fit_error(rfa.evaluate(roger.k_reduced), H))
    return _finite(rfa, f"fit_minimum_state ({r} states per pole, {len(poles)} poles)",
                   f"fewer states per pole (states_per_pole < {r}) or fewer poles")


def _finite(rfa: RationalApproximation, what: str, fix: str) -> RationalApproximation:
    """`rfa`, or an `InputError` naming the fit and the fix where any of its
    matrices or its error is not finite (a singular fit)."""
    parts = {"A1": rfa.A1, "A": rfa.A, "error": rfa.error, "lag_inputs": rfa.lag_inputs}
    bad = [name for name, a in parts.items() if a is not None and not np.all(np.isfinite(np.asarray(a)))]
    if bad:
        raise InputError(f"{what}: the fit is singular ({', '.join(bad)} not finite); use {fix}")
    return rfa


def _fit_error(fitted: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Frobenius norm of the misfit over that of `H`, per frequency `(K,)`."""
    K = H.shape[0]
    return np.linalg.norm((fitted - H).reshape(K, -1), axis=1) / np.linalg.norm(H.reshape(K, -1), axis=1)


def default_reduced_frequencies(k_max: float = 1.2, n: int = 14) -> np.ndarray:
    """0 and `n` reduced frequencies spread geometrically up to `k_max`."""
    return np.concatenate([[0.0], np.geomspace(0.01 * k_max, k_max, n)])
