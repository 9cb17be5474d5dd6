"""Continuous turbulence, CS 25.341(b): von Karman spectrum, A-bar, N0 and
correlated loads from the linear model's gust transfer functions (theory §12).

For an output `y` with frequency response `H_y(omega)` per unit gust
velocity (the gust reaching each panel with its own delay), and the
one-sided von Karman spectrum `Phi(omega)` of unit intensity,

    A_y   = sqrt( int_0^inf |H_y|^2 Phi d omega )                    (A-bar)
    N0_y  = 1 / (2 pi) sqrt( int omega^2 |H_y|^2 Phi / int |H_y|^2 Phi )
    rho_xy = int Re(H_x conj(H_y)) Phi / (A_x A_y)

and the design loads are `y_1g +- U_sigma A_y`, with the loads correlated
with the design value of `x`: `y_1g +- U_sigma A_y rho_xy`.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float
from scipy.linalg import schur

from .._errors import InputError
from ..aero._gust import VON_KARMAN_SCALE_M, von_karman_psd
from ..cases._trim import trim
from ._linearize import StateSpace, linearize_many

# N0 counts as converged where it changes by less than this from half the grid's cut-off to the cut-off.
N0_CONVERGENCE = 0.01


def reference_turbulence_intensity(altitude_m) -> np.ndarray | float:
    """`U_sigma,ref` [m/s TAS] of CS 25.341(b)(3): 27.43 m/s at sea level,
    linearly to 24.08 m/s at 7315 m, then constant to 18288 m."""
    h = np.asarray(altitude_m, float)
    if not np.all((h >= 0.0) & (h <= 18288.0)):
        raise InputError(f"reference_turbulence_intensity: altitude_m = {altitude_m!r}: CS 25.341(b)(3) gives "
                         "U_sigma,ref from 0 to 18288 m")
    return np.where(h <= 7315.0, 27.43 + (24.08 - 27.43) * h / 7315.0, 24.08)


def design_turbulence_intensity(altitude_m, alleviation: float = 1.0, speed: str = "VC") -> np.ndarray | float:
    """`U_sigma = U_sigma,ref F_g` [m/s TAS] at V_C, half of it at V_D
    (CS 25.341(b)(3)); `alleviation` is the flight profile alleviation
    factor `F_g` of 25.341(a)(6), in (0, 1]."""
    if speed not in ("VC", "VD"):
        raise InputError(f"design_turbulence_intensity: speed = {speed!r}, expected 'VC' or 'VD'")
    if not 0.0 < float(alleviation) <= 1.0:
        raise InputError(f"design_turbulence_intensity: alleviation = {alleviation!r}: the flight profile "
                         "alleviation factor F_g of CS 25.341(a)(6) is in (0, 1]")
    return reference_turbulence_intensity(altitude_m) * alleviation * (0.5 if speed == "VD" else 1.0)


def _positive(value, what: str) -> float:
    """`value` as a positive, finite float, or an `InputError` naming it."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what} = {value!r}: a positive number") from None
    if not (np.isfinite(v) and v > 0):
        raise InputError(f"{what} = {value!r}: a positive, finite number")
    return v


def _one_sided_grid(omega, what: str) -> np.ndarray:
    """`omega` as a one-sided frequency grid [rad/s]: finite, non-negative,
    strictly ascending, at least two points."""
    w = np.asarray(omega, float)
    if w.ndim != 1 or w.size < 2:
        raise InputError(f"{what}: omega has shape {w.shape}; give a 1-D grid of at least two frequencies [rad/s]")
    if not np.all(np.isfinite(w)) or w[0] < 0:
        raise InputError(f"{what}: omega must be finite and non-negative (the von Karman spectrum here is "
                         f"one-sided, omega >= 0 rad/s); it spans {w.min():g} to {w.max():g}")
    if np.any(np.diff(w) <= 0):
        raise InputError(f"{what}: omega must be strictly ascending (np.sort(np.unique(omega)))")
    return w


@dataclasses.dataclass(frozen=True)
class Turbulence:
    """The continuous-turbulence response of every output of a linear model.

    `names (Y,)`, `a_bar (Y,)` [output unit per m/s], `n0_hz (Y,)` [Hz],
    `correlation (Y, Y)`, the steady outputs `y0 (Y,)` (1 g), the frequency
    grid `omega (W,)` [rad/s] and output PSDs `psd (W, Y)` [output unit^2
    per rad/s, per unit intensity], and the `airspeed` [m/s].

    A-bar converges on the default grid (its integrand falls as the
    spectrum does, and its tail is integrated); N0 weighs the spectrum by
    `omega^2` and counts crossings up to the grid's cut-off
    `n0_cutoff_rad_s` only. `n0_change (Y,)` is N0's relative change from
    half the cut-off to the cut-off: where it exceeds 1 % (`n0_converged`
    False) N0 is the grid's, not the output's (an acceleration's typically:
    its response does not fall with frequency), and it grows with the
    cut-off.
    """

    names: tuple[str, ...]
    a_bar: np.ndarray
    n0_hz: np.ndarray
    correlation: np.ndarray
    y0: np.ndarray
    omega: np.ndarray
    psd: np.ndarray
    airspeed: float
    n0_cutoff_rad_s: float = float("nan")
    n0_change: np.ndarray | None = None

    @property
    def n0_converged(self) -> np.ndarray:
        """Per output, whether N0 changed by at most 1 % over the upper half
        of the grid (`n0_change`)."""
        return np.abs(self.n0_change) <= N0_CONVERGENCE

    def limit_loads(self, intensity: float) -> tuple[np.ndarray, np.ndarray]:
        """`(y0 + U_sigma A, y0 - U_sigma A)` at the design intensity
        `U_sigma` [m/s TAS] (CS 25.341(b)(1)), `U_sigma >= 0`."""
        intensity = _non_negative(intensity, "Turbulence.limit_loads: intensity")
        return self.y0 + intensity * self.a_bar, self.y0 - intensity * self.a_bar

    def correlated(self, name: str, intensity: float, sign: float = 1.0) -> np.ndarray:
        """Every output at the design value of output `name` (`sign` +1 for
        its maximum, -1 for its minimum): `y0 + sign U_sigma A_y rho_xy`."""
        intensity = _non_negative(intensity, "Turbulence.correlated: intensity")
        if sign not in (1, -1, 1.0, -1.0):
            raise InputError(f"Turbulence.correlated: sign = {sign!r}, expected +1 (maximum) or -1 (minimum)")
        if name not in self.names:
            raise KeyError(f"no output {name!r}")
        i = self.names.index(name)
        return self.y0 + sign * intensity * self.a_bar * self.correlation[i]


def _non_negative(value, what: str) -> float:
    v = float(value)
    if not (np.isfinite(v) and v >= 0):
        raise InputError(f"{what} = {value!r}: the design intensity U_sigma is a non-negative speed [m/s TAS] "
                         "(the sign of a load is chosen by limit_loads' pair or correlated's sign)")
    return v


def frequency_grid(low: float = 1e-3, high: float = 300.0, n: int = 4000) -> np.ndarray:
    """Log-spaced circular frequencies [rad/s]: fine enough for a rigid-body
    mode of 2 % damping (about 20 points across its half-power band)."""
    return np.geomspace(low, high, n)


def continuous_turbulence(linear: StateSpace, *, airspeed: float | None = None, omega=None,
                          scale_m: float = VON_KARMAN_SCALE_M, tail: bool = True,
                          constant_speed: bool = True) -> Turbulence:
    """A-bar, N0 and the correlation coefficients of every output of
    `linear` in von Karman turbulence along its gust direction (module docs).

    `airspeed` [m/s] defaults to the trim's. `omega` [rad/s]: the
    integration grid (default `frequency_grid()`); the integrals are the
    trapezoid rule on that grid, plus the tail beyond the grid with `|H|` held
    at its last value (`Phi` falls as omega^(-5/3): the tail is
    `1.5 omega_max Phi(omega_max)` per unit |H|^2; `tail=False` integrates
    over the grid alone, e.g. a band). N0 has no such tail: it counts
    crossings of the frequencies on the grid.

    `constant_speed` (default) holds the forward speed `V[0]` at the trim,
    as gust loads analyses usually do (the pilot or the autothrottle holds
    it): free, the lightly damped phugoid answers the low-frequency end of
    the spectrum, where von Karman puts most of its energy (on the coarse
    transport at Mach 0.8, 6000 m it adds 9 % to the wing-root A-bar of
    bending).
    """
    what = "continuous_turbulence"
    airspeed = _positive(linear.airspeed if airspeed is None else airspeed, f"{what}: airspeed")
    scale_m = _positive(scale_m, f"{what}: scale_m")
    omega = frequency_grid() if omega is None else _one_sided_grid(omega, what)
    frozen = ("V[0]",) if constant_speed and "V[0]" in linear.state_names else ()
    H = modal_gust_response(linear, omega, frozen=frozen)  # (W, Y)
    phi = von_karman_psd(omega, airspeed, scale_m)
    weight = _trapezoid(omega) * phi  # d omega Phi per grid point
    beyond = 1.5 * omega[-1] * phi[-1] if tail else 0.0
    cross = (np.einsum("w,wx,wy->xy", weight, H, H.conj()).real
             + beyond * (H[-1][:, None] * H[-1].conj()[None, :]).real)
    variance = np.diag(cross).copy()
    a_bar = np.sqrt(variance)
    n0 = _n0(weight, omega, H, variance)
    # N0 counting the crossings up to half the cut-off only (the trapezoid weights of that part of the grid).
    half = omega <= 0.5 * omega[-1]
    n0_half = n0
    if np.count_nonzero(half) >= 2:
        n0_half = _n0(_trapezoid(omega[half]) * phi[half], omega[half], H[half], variance)
    change = np.where(n0_half > 0, n0 / np.where(n0_half > 0, n0_half, 1.0) - 1.0, 0.0)
    scale = np.where(a_bar > 0, a_bar, 1.0)
    correlation = cross / np.outer(scale, scale)
    return Turbulence(linear.output_names, a_bar, n0, correlation, np.asarray(linear.y0), omega,
                      np.abs(H) ** 2 * phi[:, None], airspeed, float(omega[-1]), change)


def _n0(weight, omega, H, variance) -> np.ndarray:
    """N0 [Hz] of each output on the grid: `sqrt(int omega^2 |H|^2 Phi /
    variance) / 2 pi` (0 for an output without response)."""
    second = np.einsum("w,wy->y", weight * omega**2, np.abs(H) ** 2)
    safe = np.where(variance > 0, variance, 1.0)
    return np.where(variance > 0, np.sqrt(second / safe) / (2 * np.pi), 0.0)


def turbulence_sweep(conditions, *, rfa=None, lateral: bool = False, coupling: str = "full",
                     **options) -> list[Turbulence]:
    """`continuous_turbulence` at each of `conditions` (flight points and
    mass cases of one model's grids and panels): each trimmed at its load
    factor, all linearised in one vmapped computation (`linearize_many`;
    `rfa` one nodal RFA for all, one per condition, or `None`), then the
    eigenvector quadrature per point. `options` go to
    `continuous_turbulence`."""
    batch = linearize_many([trim(c, coupling=coupling) for c in conditions], rfa=rfa, coupling=coupling,
                           lateral=lateral)
    return [continuous_turbulence(batch.entry(i), **options) for i in range(len(conditions))]


def turbulence_a_bar(linear: StateSpace, outputs=None, *, omega=None, scale_m: float = VON_KARMAN_SCALE_M,
                     tail: bool = True, constant_speed: bool = True) -> Float[Array, " Y"]:
    """A-bar [output unit per m/s] of the `outputs` (names, default all) as
    a JAX function of the linear model, for derivatives: the quadrature of
    `continuous_turbulence` (same grid, tail and frozen forward speed), with
    `H` from a complex solve of `(s I - A)` at each frequency instead of the
    Schur form (whose derivatives JAX does not have). Forward mode
    (`jax.jvp`, `jax.jacfwd`) through it, `linearize`, `trim_solution` and
    `parametrized_model` gives `dA/dp`, one pass per parameter direction
    (tests/test_linear.py); reverse mode through the trim and the
    linearisation fails in jax 0.6.2 (a symbolic zero in the transpose of
    the accelerations' linear solve). Each frequency costs one `X x X`
    complex factorisation, so on a large model pass a coarser `omega` (the
    derivative of the quadrature on that grid is exact)."""
    scale_m = _positive(scale_m, "turbulence_a_bar: scale_m")
    omega = frequency_grid() if omega is None else _one_sided_grid(omega, "turbulence_a_bar")
    names = linear.state_names
    held = [names.index("V[0]")] if constant_speed and "V[0]" in names else []
    keep = np.setdiff1d(np.arange(len(names)), held)
    rows = (np.arange(len(linear.output_names)) if outputs is None
            else np.array([linear.output_names.index(name) for name in outputs]))
    w, wd = linear._columns("w"), linear._columns("w_dot")
    A = linear.A[np.ix_(keep, keep)].astype(complex)
    Bw, Bwd = linear.B[keep][:, w].astype(complex), linear.B[keep][:, wd].astype(complex)
    C = linear.C[np.ix_(rows, keep)].astype(complex)
    Dw, Dwd = linear.D[rows][:, w].astype(complex), linear.D[rows][:, wd].astype(complex)
    tau = linear.gust_delay_s.astype(complex)
    velocity = [names.index(f"V[{i}]") for i in range(3)]
    airspeed = jnp.linalg.norm(linear.x0[np.array(velocity)])

    def response(s):
        delay = jnp.exp(-s * tau)
        x = jnp.linalg.solve(s * jnp.eye(A.shape[0], dtype=complex) - A, (Bw + s * Bwd) @ delay)
        return C @ x + (Dw + s * Dwd) @ delay

    H = jax.lax.map(response, jax.lax.complex(jnp.zeros(omega.size), jnp.asarray(omega)), batch_size=32)
    phi = von_karman_psd(omega, airspeed, scale_m)
    variance = jnp.abs(H) ** 2 * (_trapezoid(omega) * phi)[:, None]
    beyond = 1.5 * omega[-1] * phi[-1] * jnp.abs(H[-1]) ** 2 if tail else 0.0
    return jnp.sqrt(jnp.sum(variance, axis=0) + beyond)


def _trapezoid(x: np.ndarray) -> np.ndarray:
    """Trapezoid weights of `int f dx` on the grid `x`."""
    w = np.zeros_like(x)
    dx = np.diff(x)
    w[:-1] += dx / 2
    w[1:] += dx / 2
    return w


def modal_gust_response(linear: StateSpace, omega, *, frozen=(), check_rtol: float = 1e-4) -> np.ndarray:
    """The gust frequency response `(W, Y)` (`linear.gust_frequency_response`)
    through the complex Schur form `A = Z T Z^H`: one `O(X^3)` factorisation,
    then a triangular solve `(s I - T) y = Z^H b(s)`, `O(X^2)`, per frequency
    instead of a complex `X x X` factorisation (4000 frequencies of a
    1000-state model: seconds, not many minutes). The Schur form is unitary,
    so it is as accurate as the direct solve even where the eigenvectors are
    nearly dependent (a flexible transport's: condition numbers of 1e10).
    States that nothing depends on and no output sees (the position) are
    left out, as are the states named in `frozen` (held at the trim: e.g.
    `"V[0]"`, constant speed). Checked against the direct solve at three
    frequencies; where they differ by more than `check_rtol` (relative),
    the direct solve is used at every frequency. Both are backward stable,
    so they differ by about the round-off times the condition number of
    `s I - A`, which near the neutral rigid-body roots at the lowest
    frequency reaches 1e-5 on the transport (lateral): the default
    tolerance sits above that."""
    A, B, C, D = (np.asarray(m) for m in (linear.A, linear.B, linear.C, linear.D))
    held = [linear.state_names.index(name) for name in frozen]
    keep = np.setdiff1d(np.flatnonzero(np.any(A != 0, axis=0) | np.any(C != 0, axis=0)), held)
    w, wd = linear._columns("w"), linear._columns("w_dot")
    A, Bw, Bwd, C = A[np.ix_(keep, keep)], B[keep][:, w], B[keep][:, wd], C[:, keep]
    Dw, Dwd = D[:, w], D[:, wd]
    tau = np.asarray(linear.gust_delay_s)
    omega = np.asarray(omega, float)

    def direct(om):
        s = 1j * om
        delay = np.exp(-s * tau)
        x = np.linalg.solve(s * np.eye(A.shape[0]) - A, (Bw + s * Bwd) @ delay)
        return C @ x + (Dw + s * Dwd) @ delay

    T, Z = schur(A.astype(complex), output="complex")
    zw, zwd, CZ = Z.conj().T @ Bw, Z.conj().T @ Bwd, C @ Z
    H = np.empty((omega.size, C.shape[0]), complex)
    for start in range(0, omega.size, 256):
        s = 1j * omega[start:start + 256]
        delay = np.exp(-s[:, None] * tau[None, :])  # (w, P)
        b = zw @ delay.T + s[None, :] * (zwd @ delay.T)  # (X, w), Schur coordinates
        y = _shifted_triangular_solve(T, s, b)
        H[start:start + 256] = (CZ @ y).T + delay @ Dw.T + s[:, None] * (delay @ Dwd.T)
    probe = [0, omega.size // 2, omega.size - 1]
    exact = np.array([direct(omega[i]) for i in probe])
    if np.linalg.norm(H[probe] - exact) > check_rtol * np.linalg.norm(exact):
        return np.array([direct(om) for om in omega])
    return H


def _shifted_triangular_solve(T, s, b, block: int = 64):
    """`y[:, k]` solving `(s_k I - T) y_k = b_k` for each column `k`, `T`
    upper triangular `(X, X)`, `s (w,)`, `b (X, w)`: back substitution by
    blocks of rows, vectorised over the frequencies, the coupling of a block
    to the rows above it one matrix product."""
    y = b.copy()
    diagonal = np.diag(T)
    for high in range(T.shape[0], 0, -block):
        low = max(0, high - block)
        for i in range(high - 1, low - 1, -1):
            y[i] = (y[i] + T[i, i + 1:high] @ y[i + 1:high]) / (s - diagonal[i])
        y[:low] += T[:low, low:high] @ y[low:high]
    return y
