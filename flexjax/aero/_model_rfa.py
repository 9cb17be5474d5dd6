"""The rational function approximation of one model's aerodynamics:
generalised rows (`G Q_jj(k)`) or grid rows (`T_g Q_jj(k)`, a nodal RFA for
force summation with unsteady aerodynamics; theory §8)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._model._model import Model
from .._model._structure import rigid_body_modes
from ._aic import dlm_aic
from ._forces import AeroSystem
from ._rfa import RationalApproximation, default_reduced_frequencies, fit_rfa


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


def fit_model_rfa(model: Model, system: AeroSystem, *, k_reduced=None, n_poles: int = 14, Q_k=None,
                  nodal: bool = False) -> RationalApproximation:
    """Fit the RFA of `H(k) = G Q_jj(k)` for a model's `AeroSystem`.

    With `nodal=True` the rows are the grid loads `T_g Q_jj(k)` (6N rows)
    instead: lag states per grid DOF, needed to recover nodal (and station)
    loads with unsteady aerodynamics; the generalised forces are their exact
    projections (`G = Phi' T_g`, and least squares is linear).

    The DLM influence matrices `Q_jj(k)` (K, P, P) at `k = k_reduced / b`
    (b = half the reference chord) are taken from `Q_k`, else from the
    model's cache (`flexjax.aero.with_aic`), else computed with panelaero.
    """
    b = 0.5 * model.aero.chord_m
    k_reduced = default_reduced_frequencies() if k_reduced is None else np.asarray(k_reduced, float)
    if Q_k is None:
        Q_k = model.aero.find_aic(float(system.mach), k_reduced / b)
    if Q_k is None:
        Q_k = dlm_aic(model.aero.panels, float(system.mach), k_reduced / b)
    rows = nodal_pressure_matrix(model) if nodal else np.asarray(system.G)
    H = np.einsum("hp,kpq->khq", rows, Q_k)
    rfa = fit_rfa(H, k_reduced, b, n_poles=n_poles)
    if not nodal:
        return rfa
    phi = jnp.concatenate([rigid_body_modes(model.structure), model.modes.shapes], axis=2)
    return eqx.tree_at(lambda r: r.projection, rfa, phi.reshape(6 * model.n_grids, -1).T,
                       is_leaf=lambda x: x is None)
