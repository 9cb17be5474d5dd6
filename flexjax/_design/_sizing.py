"""Gradient-based sizing of the wing box against a gust loads envelope.

One design variable `x_k` per spanwise wing segment `k`, shared by the
right and left wing (symmetric design), scales the segment's skin thickness:
its beam stiffness (`p_e = x_k`, every term of the element matrix), its
structural mass (`MassItems` scale `x_k`) and its section modulus
(`Z_k = x_k Z0_k`) together, as for a thin-walled box whose walls thicken.

Objective: wing structural mass `sum_k x_k m_k` [kg] (both wings).
Constraints: per segment, the stress-like measure `|M_b| / Z` (out-of-plane
bending moment over the section modulus) at the segment's inboard station,
aggregated over all cases and times by KS (`flexjax.ks_max`, conservative
by at most `ln(n) / rho`), below the allowable: `r_k(x) <= 1`. The loads,
and so the constraints, depend on `x` through the stiffness (modes, static
aeroelastic trim, dynamic response) and the mass (inertia relief, trim),
all differentiated exactly (`flexjax.LoadsProblem`).

Optimiser: a fully stressed resizing (`x <- x r`, loads only) brings the
design near the optimum, and SciPy's SLSQP with the JAX gradients ends it
at a KKT point (the objective is linear; the constraint Jacobian `(K, K)`
by forward mode, one tangent per segment). See `size_wing`.
"""

import dataclasses
import time
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int
from scipy.optimize import minimize

from .._files import open_for_writing, replaced_group
from .._model._structure import mass_matrix
from ._parameters import Parameters, parametrized_model
from ._sensitivity import LoadsProblem, _check, ks_max

YOUNGS_MODULUS_PA = 70e9  # aluminium alloy
DEPTH_RATIO = 0.12  # wing box depth over chord


class WingSizing(eqx.Module):
    """A sizing problem on a `LoadsProblem` (see module docs).

    `element_segment (E,)` and `item_segment (I,)`: design segment of each
    stiffness element and mass item, -1 if not designed; `segment_mass_kg
    (K,)` nominal structural mass of each segment; `stations (K,)` the
    segments' station rows; `bending_axis (K, 3)` unit vector of the
    out-of-plane bending moment per station, body axes; `section_modulus_m3
    (K,)` nominal `Z0` and `EI_Nm2 (K,)` nominal out-of-plane bending
    stiffness; `edges_y_m (K+1,)` spanwise ends of the segments [m];
    `allowable_Pa`; KS `rho`; bounds on `x`. Build it with `wing_sizing`.
    """

    problem: LoadsProblem
    element_segment: Int[Array, " E"]
    item_segment: Int[Array, " I"]
    segment_mass_kg: Float[Array, " K"]
    stations: tuple[int, ...] = eqx.field(static=True)
    bending_axis: Float[Array, "K 3"]
    section_modulus_m3: Float[Array, " K"]
    EI_Nm2: Float[Array, " K"]
    edges_y_m: Float[Array, " edges"]
    allowable_Pa: float = eqx.field(static=True)
    rho: float = eqx.field(static=True, default=200.0)
    bounds: tuple[float, float] = eqx.field(static=True, default=(0.25, 4.0))

    @property
    def n_segments(self) -> int:
        return len(self.stations)

    def parameters(self, x: Float[Array, " K"]) -> Parameters:
        """Design parameters of thickness factors `x (K,)`."""
        p0 = self.problem.nominal_parameters()
        xe = jnp.concatenate([x, jnp.ones(1)])  # index -1: not designed
        return eqx.tree_at(lambda p: (p.stiffness_scale, p.item_scale), p0,
                           (p0.stiffness_scale * xe[self.element_segment], p0.item_scale * xe[self.item_segment]))

    def wing_mass(self, x) -> Float[Array, ""]:
        """Wing structural mass [kg]."""
        return jnp.dot(self.segment_mass_kg, x)

    def stress(self, x, station_loads: Float[Array, "C T S 6"]) -> Float[Array, "C T K"]:
        """Bending stress-like measure `M_b / (x Z0)` [Pa] per case, time, segment."""
        M = station_loads[:, :, jnp.asarray(self.stations), 3:]
        return jnp.einsum("ctka,ka->ctk", M, self.bending_axis) / (x * self.section_modulus_m3)[None, None, :]

    def stress_ratio(self, x, station_loads, *, smooth: bool = True) -> Float[Array, " K"]:
        """KS (or, `smooth=False`, the true max) of `|stress| / allowable` per segment."""
        r = jnp.abs(self.stress(x, station_loads)) / self.allowable_Pa
        r = r.reshape(-1, self.n_segments)
        return ks_max(r, self.rho, axis=0) if smooth else jnp.max(r, axis=0)

    def constraints(self, x) -> tuple[Float[Array, " K"], Array]:
        """`(r (K,), ok (C,))`: the KS stress ratios of design `x`."""
        r, _, ok = self.ratios(x)
        return r, ok

    def ratios(self, x) -> tuple[Float[Array, " K"], Float[Array, " K"], Array]:
        """`(KS ratios, true maxima (K,), ok (C,))` of design `x`."""
        _, S, ok = self.problem.station_loads(self.parameters(x), forward_mode=True)
        return self.stress_ratio(x, S), self.stress_ratio(x, S, smooth=False), ok

    def constraints_and_jacobian(self, x) -> tuple[Float[Array, " K"], Array, Float[Array, "K K"]]:
        """`(r (K,), ok (C,), dr/dx (K, K))`, the Jacobian by forward mode."""
        return _ratio_and_jacobian(self, jnp.asarray(x, dtype=float))


def wing_sizing(problem: LoadsProblem, element_segment, stations, chord_m, EI_Nm2, bending_axis, edges_y_m, *,
                allowable_Pa: float, youngs_modulus_Pa: float = YOUNGS_MODULUS_PA, rho: float = 200.0,
                bounds=(0.25, 4.0)) -> WingSizing:
    """`WingSizing` of K wing segments of any model.

    **Arguments:** `element_segment (E,)`: the segment of each stiffness
    element (-1 if not designed; both wings of a symmetric design share a
    segment); `stations (K,)`: the name of each segment's inboard station;
    `chord_m (K,)` and `EI_Nm2 (K,)` the segments' chord and nominal
    out-of-plane bending stiffness; `bending_axis (K, 3)` the out-of-plane
    bending moment axis at each station (body axes); `edges_y_m (K+1,)` the
    spanwise ends of the segments, root to tip (for plots). The section
    modulus is `Z0 = 2 EI / (E h)` with the box depth `h = 0.12 c` (a box
    whose bending stiffness is carried by its covers). The segments'
    structural masses are the problem's `items` on their elements.
    """
    items = problem.items
    if items is None:
        raise ValueError("wing_sizing: the LoadsProblem needs items= (MassItems of the wing structure, which "
                         "scales with the design)")
    element_segment = np.asarray(element_segment, int)
    k = len(stations)
    item_segment = element_segment[np.asarray(items.element)]
    mass = np.asarray(items.mass)
    segment_mass = np.array([mass[item_segment == s].sum() for s in range(k)])
    EI = np.asarray(EI_Nm2, float)
    Z0 = 2 * EI / (youngs_modulus_Pa * DEPTH_RATIO * np.asarray(chord_m, float))
    rows = tuple(problem.stations.index(name) for name in stations)
    return WingSizing(problem, jnp.asarray(element_segment), jnp.asarray(item_segment), jnp.asarray(segment_mass),
                      rows, jnp.asarray(np.asarray(bending_axis, float)), jnp.asarray(Z0), jnp.asarray(EI),
                      jnp.asarray(np.asarray(edges_y_m, float)), float(allowable_Pa), float(rho),
                      tuple(float(b) for b in bounds))


@eqx.filter_jit
def _ratio_and_jacobian(sizing: WingSizing, x):
    def f(x):
        r, ok = sizing.constraints(x)
        return r, (r, ok)

    jac, (r, ok) = jax.jacfwd(f, has_aux=True)(x)
    return r, ok, jac


@dataclasses.dataclass
class SizingResult:
    """Outcome of `size_wing`: final `x`, `wing_mass_kg`, KS stress ratios
    `ratio` and true maxima `ratio_max` per segment; the start `x0`,
    `wing_mass0_kg`, `ratio0`; per-iteration `history` (`x`, `wing_mass_kg`,
    `max_ratio`, `stage`: "start", "resize" or "slsqp"); SLSQP's
    `success`, `message` and `iterations`; `evaluations` (load
    evaluations), `jacobians` (those with the constraint Jacobian), and
    `seconds`."""

    x: np.ndarray
    wing_mass_kg: float
    ratio: np.ndarray
    ratio_max: np.ndarray
    x0: np.ndarray
    wing_mass0_kg: float
    ratio0: np.ndarray
    history: dict
    success: bool
    message: str
    iterations: int
    evaluations: int
    jacobians: int
    seconds: float

    def save(self, path, group: str = "sizing") -> None:
        """Write every field to HDF5 group `group` of `path` (an existing
        group of that name is replaced once the new one is complete)."""
        with open_for_writing(path) as f, replaced_group(f, group) as g:
            for k, v in dataclasses.asdict(self).items():
                if k == "history":
                    h = g.create_group("history")
                    for hk, hv in v.items():
                        hv = np.asarray(hv)
                        h[hk] = hv.astype("S") if hv.dtype.kind == "U" else hv  # HDF5 holds bytes
                elif isinstance(v, str):
                    g.attrs[k] = v
                else:
                    g[k] = np.asarray(v)


def size_wing(sizing: WingSizing, x0=None, *, max_iterations: int = 80, tolerance: float = 1e-5,
              resize_iterations: int = 30, resize_tolerance: float = 1e-3, progress: bool = True) -> SizingResult:
    """Minimise the wing mass subject to `stress_ratio <= 1`.

    Two stages:

    1. Fully stressed resizing, `x <- clip(x r(x))`: a segment's stress goes
       nearly as `1 / x`, so each resize brings its ratio close to 1 at the
       cost of one load evaluation (no Jacobian). It stops after
       `resize_iterations` or when every free segment's ratio is within
       `resize_tolerance` of 1 (each one at its lower bound below 1).
    2. SLSQP from there with the forward-mode Jacobian: the fully stressed
       design is near the optimum where strength governs, and SLSQP makes
       it a KKT point (load redistribution between segments, bounds) in a
       few iterations, each a load evaluation with its Jacobian.

    `max_iterations` bounds SLSQP's iterations and `tolerance` is its
    tolerance on the (linear) mass. Every design is recorded in `history`.

    **Warns** (`RuntimeWarning`) where a retained mode swaps with a
    discarded one between two recorded designs (MAC below 0.5 against
    every retained mode of the previous design): the truncated basis then
    changes and the loads jump, which no gradient-based optimiser handles;
    keep more modes in the model.

    **Raises:** `SimulationError` if a case fails at some design (the
    bounds keep the design away from that).
    """
    k = sizing.n_segments
    x0 = np.ones(k) if x0 is None else np.asarray(x0, float)
    lower, upper = sizing.bounds
    cache: dict = {}
    counts = {"loads": 0, "jacobians": 0}

    def evaluate(x, jacobian: bool = True):
        key = np.asarray(x, float).tobytes()
        if key not in cache or (jacobian and cache[key][1] is None):
            if jacobian:
                r, ok, jac = sizing.constraints_and_jacobian(x)
                counts["jacobians"] += 1
            else:
                r, _, ok = _ratios(sizing, jnp.asarray(x, dtype=float))
                jac = None
            counts["loads"] += 1
            _check(ok, sizing.problem)
            cache.clear()
            cache[key] = (np.asarray(r), None if jac is None else np.asarray(jac))
        return cache[key]

    m = np.asarray(sizing.segment_mass_kg)
    history = {"x": [], "wing_mass_kg": [], "max_ratio": [], "stage": []}
    watch = _ModeWatch(sizing)

    def record(x, stage="slsqp"):
        r = evaluate(x, jacobian=False)[0]
        watch(x)
        history["x"].append(np.array(x))
        history["wing_mass_kg"].append(float(m @ x))
        history["max_ratio"].append(float(r.max()))
        history["stage"].append(stage)
        if progress:
            print(f"{stage:>6} {len(history['x']) - 1:3d}: wing mass {m @ x:9.1f} kg, max stress ratio {r.max():.4f}")

    t0 = time.perf_counter()
    ratio0 = evaluate(x0, jacobian=False)[0]
    record(x0, "start")
    x = x0
    for _ in range(resize_iterations):
        r = evaluate(x, jacobian=False)[0]
        if _fully_stressed(x, r, lower, resize_tolerance):
            break
        x = np.clip(x * r, lower, upper)
        record(x, "resize")

    # The mass over ten times the initial wing's: SLSQP's first steps
    # (identity Hessian) then stay short against the constraints' curvature.
    scale = 0.1 / float(m.sum())
    out = minimize(
        lambda x: scale * float(m @ x), x, jac=lambda x: scale * m, method="SLSQP",
        bounds=[sizing.bounds] * k, callback=record,
        # 1/r - 1 >= 0: a segment's stress ratio goes nearly as 1/x, so its
        # reciprocal is nearly linear in x and SLSQP's linearised constraints
        # hold over its steps (with 1 - r >= 0 it can stall infeasible).
        # (Trial points of its line search need the ratios only.)
        constraints=[{"type": "ineq", "fun": lambda x: 1.0 / evaluate(x, jacobian=False)[0] - 1.0,
                      "jac": lambda x: -evaluate(x)[1] / evaluate(x)[0][:, None] ** 2}],
        options={"maxiter": max_iterations, "ftol": 0.1 * tolerance},
    )
    x = np.asarray(out.x)
    ratio, ratio_max, ok = (np.asarray(a) for a in _ratios(sizing, jnp.asarray(x)))
    _check(ok, sizing.problem)
    return SizingResult(
        x, float(m @ x), ratio, ratio_max, x0, float(m @ x0), ratio0,
        {key: np.asarray(v) for key, v in history.items()}, bool(out.success), str(out.message),
        int(out.nit), counts["loads"], counts["jacobians"], time.perf_counter() - t0,
    )


def _fully_stressed(x, r, lower, tolerance) -> bool:
    """Every segment within `tolerance` of its allowable, or at its lower
    bound with margin."""
    at_bound = x <= lower * (1 + 1e-9)
    return bool(np.all(np.where(at_bound, r <= 1 + tolerance, np.abs(r - 1) <= tolerance)))


@eqx.filter_jit
def _ratios(sizing: WingSizing, x):
    return sizing.ratios(x)


@eqx.filter_jit
def _mode_shapes(sizing: WingSizing, x):
    problem = sizing.problem
    model = parametrized_model(problem.model, sizing.parameters(x), problem.items)
    return model.modes.shapes.reshape(-1, model.modes.n_modes), mass_matrix(model.structure)


class _ModeWatch:
    """Warns where the retained modes of consecutive designs do not match
    (a retained mode swapped with a discarded one): MAC in the mass
    metric of the newer design."""

    def __init__(self, sizing: WingSizing):
        self.sizing, self.previous = sizing, None

    def __call__(self, x) -> None:
        phi, M = (np.asarray(a) for a in _mode_shapes(self.sizing, jnp.asarray(x, dtype=float)))
        if self.previous is not None:
            # Both sets are mass-normalised, each in its own design's metric.
            mac = (self.previous.T @ M @ phi) ** 2 / np.einsum("ia,ij,ja->a", self.previous, M, self.previous)[:, None]
            lost = np.flatnonzero(mac.max(axis=1) < 0.5)
            if lost.size:
                warnings.warn(
                    f"size_wing: between two designs, retained mode(s) {', '.join(str(i + 1) for i in lost)} "
                    f"swapped with modes beyond the {phi.shape[1]} kept (MAC < 0.5): the truncated basis "
                    "changes there and the loads jump; build the model with more modes",
                    RuntimeWarning, stacklevel=3)
        self.previous = phi
