"""The rational function approximation of one model's aerodynamics:
generalised rows (`G Q_jj(k)`) or grid rows (`T_g Q_jj(k)`, a nodal RFA for
force summation with unsteady aerodynamics; theory §8), with lag states per
row or per input direction (`input_basis`)."""

import jax.numpy as jnp
import numpy as np

from .._model._model import Model
from .._model._structure import rigid_body_modes
from ._aic import dlm_aic, dlm_key
from ._cache import cached_arrays, fit_key
from ._forces import AeroSystem
from ._rfa import (
    INPUT_STATE_SPREAD,
    RationalApproximation,
    default_poles,
    default_reduced_frequencies,
    fit_minimum_state,
    fit_rfa,
)

# Minimum-state lags per pole of the input-state RFA. Measured on the default
# transport (8 poles, 130 input directions; benchmarks/bench_rfa_agreement.py):
# max fit error 2.2 % with 8 per pole, 1.2 % with 12, 0.8 % with 16 (Roger's
# form on the inputs, 1040 states: 0.7 %). Peak wing-root shear of a 9 m
# 1-cos gust against the 16-pole row-state RFA: -2.3 % with 12, -0.85 % with
# 16, -0.2 % with 20 (H = 30-107 m within 0.6 % for all three).
STATES_PER_POLE = 16

# Gust patterns are resolved up to this multiple of the fitted frequency range.
_GUST_BAND = 1.5


def nodal_pressure_matrix(model: Model) -> np.ndarray:
    """Grid loads per unit Delta cp and unit dynamic pressure, `(6N, P)`: the
    panel force `A_j n_j` at the load point, carried by the rigid-arm spline."""
    panels, spline = model.aero.panels, model.aero.load
    force = np.asarray(panels.area)[:, None] * np.asarray(panels.normal)
    moment = np.cross(np.asarray(spline.arm), force)
    T = np.zeros((model.n_grids, 6, panels.n_panels))
    cols = np.arange(panels.n_panels)
    grid = np.asarray(spline.grid)
    T[grid, :3, cols] = force
    T[grid, 3:, cols] = moment
    return T.reshape(6 * model.n_grids, panels.n_panels)


def input_basis(system: AeroSystem, k_max_per_m: float, *, tol: float = 1e-10) -> np.ndarray:
    """Orthonormal panel patterns `(P, m)` spanning the normalwash the
    aircraft can produce (`AeroSystem.normalwash`, linear part):

    - rigid motion: `n_j` (3, airspeed components) and `r_j x n_j` (3, rates);
    - elastic motion: `n_j . u_j` per mode (rates) and `(theta_j x n_j)` along
      body x and z per mode (displacements at incidence);
    - control surfaces: `h_c x n_j` along body x and z;
    - gusts: `n_j,c exp(-i k x_j)` for lateral and vertical wind (c = y, z)
      over `0 <= k <= 1.5 k_max_per_m`, the panel-wise penetration delay
      (the leading singular vectors down to `tol`).

    The columns are orthonormal or zero (the rank of the patterns is
    padded to the count `m = 6 + 3n + 2C + gust patterns`, which depends on
    the number of modes, the controls and the panel geometry only, so that
    mass cases share it); where `m` reaches the number of panels, the basis
    is the identity (each panel an input).
    """
    a = _basis_inputs(system)
    n = a["normal"]
    x = a["control_point"][:, 0]
    tilt = np.cross(np.moveaxis(a["theta_j"], 2, 1), n[:, None, :])  # (P, n, 3)
    control = np.moveaxis(a["control_rotation"], 0, 1)  # (P, C, 3)
    motion = np.concatenate([n, a["r_cross_n"], a["n_dot_u"], tilt[..., 0], tilt[..., 2], control[..., 0],
                             control[..., 2]], axis=1)
    k = np.linspace(0.0, _GUST_BAND * k_max_per_m, 200)
    phase = np.exp(-1j * np.outer(x - x.min(), k))
    gust = np.concatenate([n[:, 1:2] * phase, n[:, 2:3] * phase], axis=1)
    u, s, _ = np.linalg.svd(np.concatenate([gust.real, gust.imag], axis=1), full_matrices=False)
    columns = np.concatenate([motion, u[:, s > tol * s[0]]], axis=1)
    scale = np.linalg.norm(columns, axis=0)
    columns = columns / np.where(scale > 0, scale, 1.0)
    P, m = columns.shape
    if m >= P:  # as many patterns as panels: every panel is an input
        return np.eye(P)
    # The span itself (mirror-symmetric where the aircraft is), padded with
    # zero directions to the fixed count m.
    u, s, _ = np.linalg.svd(columns, full_matrices=False)
    return np.where(s > tol * s[0], 1.0, 0.0)[None, :] * u


def _basis_inputs(system: AeroSystem) -> dict:
    """What `input_basis` reads of the system (and a fit's cache key holds)."""
    names = ("normal", "control_point", "theta_j", "control_rotation", "r_cross_n", "n_dot_u")
    return {name: np.asarray(getattr(system, name)) for name in names}


def fit_model_rfa(model: Model, system: AeroSystem, *, k_reduced=None, n_poles: int | None = None, Q_k=None,
                  nodal: bool = False, states: str | None = None, poles=None,
                  states_per_pole: int | None = None) -> RationalApproximation:
    """Fit the RFA of `H(k) = G Q_jj(k)` for a model's `AeroSystem`.

    With `nodal=True` the rows are the grid loads `T_g Q_jj(k)` (6N rows)
    instead, needed to recover nodal (and station) loads with unsteady
    aerodynamics; the generalised forces are their exact projections
    (`G = Phi' T_g`, and least squares is linear).

    `states`: `"inputs"` (default for nodal rows; 8 poles) lags on the input
    directions of `input_basis` in the minimum-state form,
    `states_per_pole` (default 16) per pole (`fit_minimum_state`; as many
    as the inputs for Roger's form on the inputs, L x m states); `"rows"`
    (default for generalised rows; 14 poles) lags per row, Roger's classic
    realisation. See `flexjax.aero.fit_rfa`.

    The DLM influence matrices `Q_jj(k)` (K, P, P) at `k = k_reduced / b`
    (b = half the reference chord) are taken from `Q_k`, else from the
    model's cache (`flexjax.aero.with_aic`), else computed with panelaero
    (`dlm_aic`).

    The fit is kept in the on-disk cache of `flexjax/aero/_cache.py`, under
    a key of the aerodynamics (`Q_k`'s values, or else the DLM's own key),
    the rows, what the input basis is built from (the panels' kinematics of
    `system`: its modes, c.g. and controls) and every setting: a second fit
    of the same model at the same Mach number (a rerun, a restart, a
    resumed sweep on another number of cores) reads it bit for bit and
    computes no DLM.
    """
    states = ("inputs" if nodal else "rows") if states is None else states
    if states not in ("inputs", "rows"):
        raise ValueError(f"fit_model_rfa: states={states!r}, expected 'inputs' or 'rows'")
    b = 0.5 * model.aero.chord_m
    k_reduced = default_reduced_frequencies() if k_reduced is None else np.asarray(k_reduced, float)
    mach = float(system.mach)
    if Q_k is None:
        Q_k = model.aero.find_aic(mach, k_reduced / b)
    rows = nodal_pressure_matrix(model) if nodal else np.asarray(system.G)
    if states == "inputs" and poles is None:
        poles = default_poles(8 if n_poles is None else n_poles, k_reduced.max(), INPUT_STATE_SPREAD)
    # The key: the aerodynamics (the matrices given, else the DLM's own key, so that a hit reads no DLM),
    # the rows, what the input basis is built from, and every setting of the fit.
    # Exact: what the user sets (frequencies, poles); rounded (`fit_key`): what is computed from the model.
    arrays, derived = {"k_reduced": k_reduced}, {"rows": rows}
    if Q_k is not None:
        derived["Q_k"] = np.asarray(Q_k)
    if states == "inputs":
        derived |= {f"basis_{name}": value for name, value in _basis_inputs(system).items()}
    if poles is not None:
        arrays["poles"] = np.asarray(poles, float)
    settings = {"states": states, "semichord_m": float(b), "n_poles": n_poles, "states_per_pole": states_per_pole,
                "method": _FIT_METHOD, "dlm": None if Q_k is not None else dlm_key(model.aero.panels, mach,
                                                                                    k_reduced / b)}

    def fit() -> dict:
        Q = dlm_aic(model.aero.panels, mach, k_reduced / b) if Q_k is None else Q_k
        return _arrays(_fit(rows, Q, system, k_reduced, b, states, n_poles, poles, states_per_pole))

    rfa = RationalApproximation(**{name: jnp.asarray(value) for name, value in
                                   cached_arrays("rfa", fit_key("model-rfa", arrays, settings, derived), fit).items()},
                                semichord_m=float(b))
    return rfa.with_projection(None, system) if not nodal else project_nodal_rfa(rfa, model, system)


# The version of what `_fit` computes, part of every fit's cache key: raise it with any change of the method.
_FIT_METHOD = 1
_FITTED = ("A0", "A1", "A", "poles", "k_reduced", "error", "basis", "lag_inputs")


def _fit(rows, Q_k, system, k_reduced, b, states, n_poles, poles, states_per_pole) -> RationalApproximation:
    """`fit_model_rfa`'s fit of `rows @ Q_k`, computed (no projection)."""
    if states == "rows":
        H = np.matmul(rows, Q_k.real) + 1j * np.matmul(rows, Q_k.imag)  # (K, rows, P), two real products
        return fit_rfa(H, k_reduced, b, n_poles=14 if n_poles is None else n_poles, poles=poles)
    basis = input_basis(system, k_reduced.max() / b)
    A0 = rows @ Q_k[0].real
    # H B = T (Q B): real and imaginary parts as two stacked real products.
    K, P, _ = Q_k.shape
    QB = np.concatenate([Q_k.real.reshape(K * P, P), Q_k.imag.reshape(K * P, P)]) @ basis  # (2KP, m)
    QB = QB.reshape(2, K, P, -1).transpose(2, 0, 1, 3).reshape(P, -1)
    HB = (rows @ QB).reshape(rows.shape[0], 2, K, -1)
    HB = (HB[:, 0] + 1j * HB[:, 1]).transpose(1, 0, 2)
    rfa = fit_minimum_state(HB, k_reduced, b, poles, STATES_PER_POLE if states_per_pole is None
                            else states_per_pole)
    return RationalApproximation(jnp.asarray(A0), rfa.A1, rfa.A, rfa.poles, b, rfa.k_reduced, rfa.error,
                                 basis=jnp.asarray(basis), lag_inputs=rfa.lag_inputs)


def _arrays(rfa: RationalApproximation) -> dict:
    """The fitted arrays of `rfa`, as the cache keeps them."""
    return {name: np.asarray(getattr(rfa, name)) for name in _FITTED if getattr(rfa, name) is not None}


def project_nodal_rfa(rfa: RationalApproximation, model: Model, system: AeroSystem) -> RationalApproximation:
    """A nodal RFA (grid-load rows) projected on `model`'s rigid-body and
    elastic modes, with the kinematics of `system` (the `AeroSystem` of
    `model`): the rows are design-independent, so a new design of the same
    grids needs only this projection, and it is traceable (derivatives with
    respect to the modes flow through it)."""
    phi = jnp.concatenate([rigid_body_modes(model.structure), model.modes.shapes], axis=2)
    return rfa.with_projection(phi.reshape(6 * model.n_grids, -1).T, system)
