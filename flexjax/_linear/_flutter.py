"""Flutter and divergence: the eigenvalues of the linearised aeroelastic
aircraft over airspeed, tracked mode by mode (theory §12).

At every airspeed the aircraft is trimmed (1 g) and linearised with the
unsteady aerodynamics of a nodal RFA, whose lag states are states: the
eigenvalues of `A` are then the aeroelastic roots without a p-k iteration.
The RFA is fitted in reduced frequency at one Mach number, so a sweep over
airspeed at fixed Mach and altitude is a non-matched analysis; a matched
one (`matched_flutter_sweep`) sweeps altitude at the RFA's Mach number,
flying `M a(h)` at each, and finds the flutter EAS at that Mach number.

Tracking. Each elastic mode starts from its wind-off root (`-zeta omega +
i omega sqrt(1 - zeta^2)`, shape the unit modal vector) and is followed
from speed to speed by the assignment (Hungarian) that minimises
`|lambda - lambda_prev| / max(|lambda_prev|, floor) + (1 - MAC)`, MAC the
modal assurance criterion of the eigenvectors' modal parts `eta`:
continuity in the root and in the shape, so that two modes that approach
each other in frequency (a coalescence) keep their identities. Both terms
have floors (`floor` a tenth of the lowest wind-off frequency; a modal
part below 1e-12 of its eigenvector has MAC 0), so a root through zero or
a lag root without modal part gives no 0/0.

What a sweep can and cannot tell. A crossing is bracketed by two speeds of
the sweep; a mode already unstable at the first speed is reported as such
(`at_start`), with a margin of 0, since the sweep does not know where it
became unstable. Speeds must be ascending and at least two. With an RFA,
each root's reduced frequency `k = |Im lambda| b / V` is compared with the
fit's range: a root beyond it is aerodynamics the fit never saw, and is
flagged in the result (`outside_fit`) and warned of.
"""

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Complex, Float
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from .._errors import InputError, ModelError
from .._state import State
from ..aero._atmosphere import isa
from ..aero._model_rfa import project_nodal_rfa
from ..cases._trim import Trim, trim, trim_solution
from ._linearize import linearize


@dataclasses.dataclass(frozen=True)
class Flutter:
    """A flutter sweep. `airspeed (V,)` [m/s]; per speed and tracked elastic
    mode: `eigenvalue (V, n)` [1/s], `frequency_hz (V, n)` (damped,
    `Im lambda / 2 pi`), `damping_ratio (V, n)` (`-Re lambda / |lambda|`;
    `g = -2 zeta` is the V-g plot's damping, positive when unstable),
    `mac (V, n)` of each step of the tracking (the first against the
    wind-off modes); `crossings`: every speed where a mode's damping
    crosses zero, `{"mode", "speed_m_s", "frequency_hz", "kind",
    "bracket_m_s", "at_start", "outside_fit"}`: "kind" "flutter", or
    "divergence" where the root is real; "bracket_m_s" the two speeds of
    the sweep between which it crosses; "at_start" True for a mode already
    unstable at the first speed (its "speed_m_s" is then the first speed,
    an upper bound); "outside_fit" whether its root's reduced frequency is
    beyond the RFA's fit range. `outside_fit (V, n)` flags each root so
    (all False without an RFA); `k_fit_max` the fit's highest reduced
    frequency (`inf` without)."""

    airspeed: np.ndarray
    eigenvalue: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    mac: np.ndarray
    crossings: tuple[dict, ...]
    outside_fit: np.ndarray | None = None
    k_fit_max: float = float("inf")

    @property
    def g(self) -> np.ndarray:
        return -2.0 * self.damping_ratio

    @property
    def unstable_at_start(self) -> tuple[int, ...]:
        """The modes already unstable at the sweep's first speed."""
        return tuple(c["mode"] for c in self.crossings if c["at_start"])

    def speed(self, kind: str = "flutter") -> float:
        """The lowest speed [m/s] of a crossing of `kind` ("flutter" or
        "divergence"), `inf` where none is in the sweep, and 0 where a
        root of that kind is unstable at the first speed already (the sweep
        does not bracket it: start it lower)."""
        speeds = [0.0 if c["at_start"] else c["speed_m_s"] for c in self.crossings if c["kind"] == kind]
        return min(speeds, default=float("inf"))

    def margin(self, v_d: float) -> float:
        """The CS 25.629(b) margin: the lowest flutter or divergence speed
        over 1.15 V_D (> 1 where the aircraft is free of both up to 1.15 V_D;
        speeds in the same kind, e.g. TAS at the sweep's altitude); 0 where
        a mode is unstable at the first speed (`unstable_at_start`)."""
        return min(self.speed("flutter"), self.speed("divergence")) / (1.15 * v_d)


def flutter_sweep(condition, airspeeds, *, rfa=None, coupling: str = "full", trimmed: bool = True) -> Flutter:
    """The aeroelastic roots of `condition`'s aircraft at each of
    `airspeeds` [m/s] (same Mach number and altitude: the RFA's), trimmed at
    1 g at each speed and linearised with `rfa` (a nodal RFA; quasi-steady
    aerodynamics without, which has no aerodynamic lag and so misses most
    of the physics of flutter). `trimmed=False` linearises about straight
    flight at zero incidence, controls and thrust instead (a wing on a
    clamp, or where the 1 g preload does not matter: the elastic roots do
    not see a uniform gravity field). Module docs for the tracking; the
    speeds must be ascending, positive and at least two."""
    airspeeds = _sweep_speeds(airspeeds, "flutter_sweep: airspeeds")
    points = [eqx.tree_at(lambda c: c.airspeed, condition, jnp.asarray(V)) for V in airspeeds]
    return _tracked(condition.model, points, airspeeds, rfa, coupling, trimmed)


def matched_flutter_sweep(condition, altitudes_m, *, rfa=None, coupling: str = "full",
                          trimmed: bool = True) -> Flutter:
    """A matched flutter sweep: at the condition's Mach number (the RFA's,
    so the aerodynamics are those of the speed flown) over `altitudes_m`,
    flying `V = M a(h)` at each. The result's `airspeed` is the equivalent
    airspeed `V_EAS = V sqrt(rho / rho_0)` [m/s EAS], ascending as the
    altitude falls, so its crossings are flutter EAS at this Mach number
    (compare with V_D in EAS); each crossing also has its `altitude_m`,
    interpolated. The condition's extra loads (e.g. a drag correction) stay
    those of its own altitude."""
    altitudes = np.asarray(altitudes_m, float).ravel()
    if altitudes.size < 2 or not np.all(np.isfinite(altitudes)) or np.unique(altitudes).size != altitudes.size:
        raise InputError(f"matched_flutter_sweep: altitudes_m = {altitudes_m!r}: give at least two distinct, finite "
                         "altitudes [m]")
    altitudes = np.sort(altitudes)[::-1]
    rho0 = float(isa(0.0).density)
    points, eas = [], []
    for h in altitudes:
        air = isa(h)
        V = condition.mach * air.speed_of_sound
        points.append(eqx.tree_at(lambda c: (c.altitude_m, c.airspeed), condition, (jnp.asarray(h), V)))
        eas.append(float(V * jnp.sqrt(air.density / rho0)))
    result = _tracked(condition.model, points, np.array(eas), rfa, coupling, trimmed)
    crossings = tuple(dict(c, altitude_m=float(np.interp(c["speed_m_s"], result.airspeed, altitudes)))
                      for c in result.crossings)
    return dataclasses.replace(result, crossings=crossings)


def _sweep_speeds(values, what: str) -> np.ndarray:
    """`values` as ascending, positive, finite speeds, at least two."""
    speeds = np.asarray(values, float).ravel()
    if speeds.size < 2:
        raise InputError(f"{what} = {values!r}: a sweep needs at least two speeds to bracket a crossing")
    if not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise InputError(f"{what} = {values!r}: speeds are positive and finite [m/s]")
    if np.any(np.diff(speeds) <= 0):
        raise InputError(f"{what}: the speeds must be strictly ascending (give np.sort(...) of distinct speeds); "
                         "a crossing is found from one speed to the next")
    return speeds


# A modal part below this fraction of its (unit) eigenvector has no shape to correlate: MAC 0.
_MAC_FLOOR = 1e-12
_CANDIDATES = 4  # roots nearest to each tracked one whose shapes are compared
# Below this damping ratio a root counts as unstable at the first speed (round-off of `eig` is far below).
_UNSTABLE = -1e-9


def _tracked(model, points, x, rfa, coupling, trimmed) -> Flutter:
    """The roots at each flight condition of `points`, tracked mode by mode
    (module docs), and the damping crossings along the sweep variable `x`."""
    modes = model.modes
    n = modes.n_modes
    omega = 2 * np.pi * np.asarray(modes.frequency_hz)
    zeta = np.asarray(modes.damping_ratio)
    previous = -zeta * omega + 1j * omega * np.sqrt(1 - zeta**2)
    floor = 0.1 * float(np.min(omega))  # [1/s] of the relative distance's denominator
    shapes = np.eye(n, dtype=complex)
    semichord = None if rfa is None else float(rfa.semichord_m)
    k_max = float("inf") if rfa is None else float(np.max(np.asarray(rfa.k_reduced)))
    roots, macs, reduced = [], [], []
    for flown in points:
        about = trim(flown, coupling=coupling) if trimmed else straight_flight(flown, coupling)
        linear = linearize(about, coupling=coupling, rfa=rfa)
        rows = [linear.state_names.index(f"eta[{a}]") for a in range(n)]
        A = np.asarray(linear.A)
        lam = np.linalg.eigvals(A)
        keep = lam.imag >= -1e-9 * np.abs(lam).max()  # one root of each conjugate pair
        lam = lam[keep]
        distance = np.abs(lam[None, :] - previous[:, None]) / np.maximum(np.abs(previous), floor)[:, None]
        # Shapes of the roots near a tracked one only (each solve is O(n^3)); a root that is near none
        # keeps MAC 0, so it is taken only where no near root is left.
        near = np.unique(np.argsort(distance, axis=1)[:, :_CANDIDATES])
        part = np.zeros((len(rows), lam.size), complex)
        part[:, near] = _eigenvectors(A, lam[near])[rows]
        mac = _mac(shapes, part)
        cost = distance + (1 - mac)
        if not np.all(np.isfinite(cost)):
            raise FloatingPointError(f"flutter tracking at {float(flown.airspeed):.2f} m/s: the linearised system "
                                     "has non-finite roots (check the RFA and the condition)")
        mode, column = linear_sum_assignment(cost)
        order = column[np.argsort(mode)]
        previous, shapes = lam[order], part[:, order]
        roots.append(previous)
        macs.append(mac[np.arange(n), order])
        if semichord is not None:
            reduced.append(np.abs(previous.imag) * semichord / float(flown.airspeed))
    roots = np.array(roots)
    damping = -roots.real / np.maximum(np.abs(roots), 1e-300)
    outside = np.array(reduced) > k_max if reduced else np.zeros(roots.shape, bool)
    crossings = []
    for a in range(n):
        if damping[0, a] < _UNSTABLE:
            crossings.append({"mode": a, "speed_m_s": float(x[0]), "frequency_hz": float(roots[0, a].imag / (2 * np.pi)),
                              "kind": _kind(roots[0, a]), "bracket_m_s": (float("nan"), float(x[0])), "at_start": True,
                              "outside_fit": bool(outside[0, a])})
        for i in np.flatnonzero((damping[:-1, a] > 0) & (damping[1:, a] <= 0)):
            f = damping[i, a] / (damping[i, a] - damping[i + 1, a])  # linear in x between the two
            speed = x[i] + f * (x[i + 1] - x[i])
            frequency = (roots[i, a].imag + f * (roots[i + 1, a].imag - roots[i, a].imag)) / (2 * np.pi)
            crossings.append({"mode": a, "speed_m_s": float(speed), "frequency_hz": float(frequency),
                              "kind": _kind(roots[i + 1, a]),
                              "bracket_m_s": (float(x[i]), float(x[i + 1])), "at_start": False,
                              "outside_fit": bool(outside[i, a] or outside[i + 1, a])})
    crossings = tuple(sorted(crossings, key=lambda c: c["speed_m_s"]))
    for c in crossings:
        if c["at_start"]:
            warnings.warn(f"flutter sweep: mode {c['mode']} is unstable ({c['kind']}) at the first speed "
                          f"{x[0]:.2f} m/s already; its instability speed is below the sweep (start it lower)",
                          stacklevel=3)
    if outside.any():
        beyond = np.flatnonzero(outside.any(axis=0))
        k_top = float(np.max(np.array(reduced)[outside]))
        suspect = [f"{c['kind']} of mode {c['mode']} at {c['speed_m_s']:.2f} m/s" for c in crossings if c["outside_fit"]]
        warnings.warn(f"flutter sweep: the roots of modes {beyond.tolist()} have reduced frequencies beyond the RFA's "
                      f"fit range (k <= {k_max:g}, up to k = {k_top:.3g}) at {int(outside.any(axis=1).sum())} of "
                      f"{len(x)} speeds: there they are extrapolated (Flutter.outside_fit)"
                      + (f"; refit with a wider k_reduced before trusting the crossings {suspect}" if suspect else ""),
                      stacklevel=3)
    return Flutter(x, roots, roots.imag / (2 * np.pi), damping, np.array(macs), crossings, outside, k_max)


def _kind(root) -> str:
    """"divergence" for a real root, else "flutter"."""
    return "divergence" if abs(root.imag) < 1e-6 * abs(root) else "flutter"


def _eigenvectors(A, lam) -> np.ndarray:
    """Unit eigenvectors `(n, K)` of `A` for its roots `lam (K,)`, by two
    steps of inverse iteration at each root.

    Not LAPACK's eigenvectors: with the RFA's lag states (each pole
    repeated once per input direction, a nearly defective block) their
    basis has a condition of 1e18-1e25, the vectors of well-separated
    elastic roots have residuals `|A v - lam v|` of order |A|, and round-off
    (XLA's optimisation level) decides whether their modal parts vanish.
    The eigenvalues themselves are accurate; inverse iteration at a shift
    of one part in 1e10 from each gives its vector to the solve's
    round-off (residual ~1e-9 of |A| on the Goland wing)."""
    n = A.shape[0]
    shift = lam + 1e-10 * np.maximum(np.abs(lam), 1.0) * (1 + 1j)
    shifted = A[None, :, :] - shift[:, None, None] * np.eye(n)[None]
    x = np.broadcast_to(np.sin(np.arange(1.0, n + 1.0)), (lam.size, n)).astype(complex)  # not orthogonal to any
    for _ in range(2):
        x = np.linalg.solve(shifted, x[..., None])[..., 0]
        x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x.T


def _mac(shapes, part) -> np.ndarray:
    """The modal assurance criterion `(n_prev, n_roots)` of complex shapes,
    0 for a part with (almost) no modal component."""
    norm_s = np.sqrt(np.sum(np.abs(shapes) ** 2, axis=0))  # parts of unit eigenvectors: at most 1
    norm_p = np.sqrt(np.sum(np.abs(part) ** 2, axis=0))
    s = shapes / np.where(norm_s > _MAC_FLOOR, norm_s, np.inf)
    p = part / np.where(norm_p > _MAC_FLOOR, norm_p, np.inf)
    return np.clip(np.abs(s.conj().T @ p) ** 2, 0.0, 1.0)


class FlutterPoint(eqx.Module):
    """A flutter point refined by `flutter_point`: `speed_m_s` [m/s], the
    root `eigenvalue` [1/s] there (real part zero to the solver's tolerance,
    `Im / 2 pi` the flutter frequency [Hz]), and whether Newton's method
    `converged`."""

    speed_m_s: Float[Array, ""]
    eigenvalue: Complex[Array, ""]
    converged: Bool[Array, ""]


def flutter_point(condition, crossing: dict, *, rfa=None, coupling: str = "full", trimmed: bool = True,
                  rtol: float = 1e-10) -> FlutterPoint:
    """The airspeed at which the root of a flutter `crossing` (an entry of
    `Flutter.crossings`, from a `flutter_sweep` of the same `condition`,
    `rfa`, `coupling` and `trimmed`) has zero damping, by Newton's method on
    `Re lambda(V) = 0`, started inside the crossing's bracket (bisected to a
    thousandth of it) and `converged` only where it ends there; the root is
    the eigenvalue of `A` nearest to `i 2 pi f` of the crossing.

    A differentiable function of the condition: with a design's model
    (`condition.with_model(parametrized_model(model, parameters))`),
    `jax.grad` of `speed_m_s` is `dV_F/dp = -(dRe lambda/dp) / (dRe lambda/dV)`
    (optimistix's implicit differentiation), through the modes, the
    projection of the nodal RFA on them (`rfa` must be nodal: its grid rows
    do not change with the design), the trim (`trimmed`) and the eigenvalue
    problem. The derivative exists where the root is simple: at a
    coalescence of two roots (a double eigenvalue) `dlambda` has no limit,
    and close to one it is large; a root that crosses at zero frequency
    (divergence) meets the rigid-body roots at `s = 0` and is refused.
    """
    if crossing.get("at_start"):
        raise InputError(f"flutter_point: mode {crossing['mode']} is unstable at the sweep's first speed already, so "
                         "the sweep brackets no crossing; sweep from a lower speed and refine that crossing")
    if "altitude_m" in crossing:
        raise InputError("flutter_point: a crossing of a matched sweep (its speeds are EAS over altitude); refine "
                         "a crossing of flutter_sweep at fixed altitude")
    if crossing["kind"] != "flutter":
        raise ValueError(f"flutter_point: a {crossing['kind']} crossing; only flutter crossings (complex roots) "
                         "can be refined (a divergence root crosses through s = 0, where the rigid-body roots are)")
    if rfa is not None and rfa.projection is None:
        raise ValueError("flutter_point: this RFA has generalised rows, which hold the nominal mode shapes; fit it "
                         "with fit_model_rfa(..., nodal=True)")
    target = 2j * np.pi * crossing["frequency_hz"]

    def damping(V, condition):
        flown = eqx.tree_at(lambda c: c.airspeed, condition, V)
        about = trim_solution(flown, coupling=coupling)[0] if trimmed else straight_flight(flown, coupling)
        projected = None if rfa is None else project_nodal_rfa(rfa, flown.model, flown.aero)
        lam = jnp.linalg.eigvals(linearize(about, coupling=coupling, rfa=projected).A)
        root = lam[jnp.argmin(jnp.abs(lam - target))]
        return root.real / jnp.abs(target), root

    V0 = jnp.asarray(crossing["speed_m_s"], dtype=float)
    lower, upper = (float(v) for v in crossing.get("bracket_m_s", (np.nan, np.nan)))
    bracketed = np.isfinite(lower) and np.isfinite(upper)
    if bracketed:
        # Newton from a point bisected inside the bracket (to a thousandth of it): Newton alone, from the
        # interpolated speed, may leave for another root. The bisection holds the design fixed; the
        # derivative is Newton's (implicit), at the root it finds.
        fixed = jax.tree_util.tree_map(lambda a: jax.lax.stop_gradient(a) if eqx.is_inexact_array(a) else a,
                                       condition)
        start = optx.root_find(damping, optx.Bisection(rtol=0.0, atol=1e-3 * (upper - lower)), V0, args=fixed,
                               has_aux=True, options=dict(lower=lower, upper=upper), throw=False)
        V0 = jax.lax.stop_gradient(start.value)
    solution = optx.root_find(damping, optx.Newton(rtol=rtol, atol=rtol), V0, args=condition, has_aux=True,
                              throw=False)
    converged = solution.result == optx.RESULTS.successful
    if bracketed:  # a root outside the sweep's bracket is another crossing's
        slack = 1e-6 * (upper - lower)
        converged = converged & (solution.value >= lower - slack) & (solution.value <= upper + slack)
    return FlutterPoint(solution.value, solution.aux, converged)


def mode_symmetry(model, *, tolerance_m: float | None = None) -> np.ndarray:
    """`+1` for each elastic mode of `model` that is symmetric about the
    x-z plane, `-1` for an antisymmetric one, `0` where it is neither: the
    sign of the mode's correlation with its own mirror image, `(x, -y, z)`
    for translations and `(-x, y, -z)` for rotations (a pseudo-vector). A
    symmetric aircraft's symmetric modes are those of a half model at a
    wall. Every grid must have a mirror image within `tolerance_m` [m]
    (default 1e-4 of the model's largest extent: 3 mm on a 30 m aircraft,
    the round-off of a deck's coordinates); a model that is not
    mirror-symmetric raises `ModelError`, naming the grid."""
    position = np.asarray(model.structure.position)
    extent = float(np.max(np.ptp(position, axis=0))) if len(position) else 0.0
    tolerance = 1e-4 * extent if tolerance_m is None else float(tolerance_m)
    if not tolerance > 0:
        raise InputError(f"mode_symmetry: tolerance_m = {tolerance_m!r}: a positive distance [m]")
    distance, image = cKDTree(position).query(position * np.array([1.0, -1.0, 1.0]))
    worst = int(np.argmax(distance))
    if distance[worst] > tolerance:
        grid = int(np.asarray(model.structure.grid_id)[worst])
        raise ModelError(f"mode_symmetry: model {model.name!r} is not mirror-symmetric about the x-z plane: grid "
                         f"{grid} at {position[worst].round(4).tolist()} m has no image within {tolerance:.3g} m "
                         f"(nearest {distance[worst]:.3g} m); pass tolerance_m= if its deck is that coarse")
    shapes = np.asarray(model.modes.shapes)
    reflected = shapes[image] * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])[None, :, None]
    correlation = np.sum(shapes * reflected, axis=(0, 1)) / np.sum(shapes**2, axis=(0, 1))
    return np.where(correlation > 0.99, 1, np.where(correlation < -0.99, -1, 0))


def straight_flight(condition, coupling: str = "full") -> Trim:
    """Straight flight along body x at the condition's airspeed, undeformed,
    at zero incidence, controls and thrust: a reference state for stability
    analyses that need no trim (it balances no loads: under gravity it is
    not an equilibrium of the rigid-body equations)."""
    n, c = condition.model.n_modes, len(condition.aero.control_names)
    U = jnp.asarray(condition.airspeed, dtype=float)
    zero = jnp.zeros_like(U)
    state = State(jnp.zeros(3), jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.stack([U, zero, zero]), jnp.zeros(3),
                  jnp.zeros(n), jnp.zeros(n))
    return Trim(condition, state, zero, zero, jnp.zeros(c), zero, zero, zero, zero, zero, coupling)
