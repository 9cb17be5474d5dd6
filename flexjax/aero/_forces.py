"""Aerodynamic and propulsive load models for the vector field.

Normalwash at each panel's control point (relative airflow along the panel
normal over the airspeed `U = |V|`), linear in the small quantities:

    w_j = [ - n_j.(V + Omega x r_j)                rigid-body motion (alpha, beta, p, q, r)
            - V_a.(theta_j(eta) x n_j)             elastic rotation of the panel
            - n_j.u_j(eta_dot)                     elastic velocity
            - V_a.(sum_c delta_c h_c x n_j)        control-surface rotation about hinge h_c
            + n_j.v_gust(t, x_j) ] / U             gust, analytic in t, per panel
          + w0_j                                   camber and twist (panels.downwash)

The rotated normals see the relative wind `V_a = V - mean(v_gust)`, the
gust averaged over the panels by area: a gust then acts on the deformed
aircraft, deflected surfaces included, as the equal body velocity does
(exactly for a uniform gust). The rotation terms are second order (the
rotation times the gust angle, and zero to first order on a surface whose
normal is along the gust), and with the mean gust they are a combination
of fixed panel patterns (`motion_patterns`): the gust is then panel-wise
in the one term `n_j.v_gust(t, x_j)`, which a 1-cos gust evaluates in
closed form (`GustSums`).

`Delta cp = Q_jj w`, and each panel carries the Kutta-Joukowski force of
its bound vortex (along `n_j x x`, across the chord) in the relative wind:
`f_j = q A_j Delta cp_j (n_j v_x - x (n_j.v))` at the 1/4-chord load point,
`q = rho U^2 / 2`, `v = V_a / U`, `V_a = V - mean(v_gust)`. It is the
normal force `q A cp n` at zero incidence, perpendicular to the relative
wind always, and of the lattice's lift in magnitude at any incidence in
pitch: the lift is turned with the wind, not projected (theory §8). The
forces are carried to the grids by the spline and projected on the
rigid-body and elastic modes by one dense matrix `G` ([R] eq. 27, 57),
the turn by the precomputed `tilt`, linear in `v - x`. Everything is
precomputed in `AeroSystem`; the vector field only does matrix products.
"""

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .._forcing import (
    AbstractLoads,
    AbstractStatelessLoads,
    GeneralizedLoads,
    generalized_from_nodal,
    generalized_from_vector,
    generalized_of_linear,
    with_fields,
)
from .._geometry import LEVI_CIVITA, cross
from .._linalg import inv
from .._model._model import Model
from .._model._spline import RigidSpline
from ._aic import vlm_aic
from ._atmosphere import isa
from ._gust import AbstractGust, OneMinusCosineGust
from ._gust_sums import GustSums
from ._patterns import motion_patterns
from ._rfa import RationalApproximation


def _point_modes(spline: RigidSpline, shapes) -> tuple[Float[Array, "K 3 n"], Float[Array, "K 3 n"]]:
    """Translations and rotations per unit modal coordinate at spline points."""
    s = shapes[spline.grid]  # (K, 6, n)
    trans = s[:, :3] + jnp.einsum("ijk,pja,pk->pia", LEVI_CIVITA, s[:, 3:], spline.arm)
    return trans, s[:, 3:]


# The lattice's chords lie along body x: the airflow direction of zero incidence.
_CHORD = np.array([1.0, 0.0, 0.0])


def turn_patterns(normal: Float[Array, "P 3"]) -> Float[Array, "P 3 3"]:
    """`e_j,d (P, d, 3)`: the change of panel j's force direction per unit
    change of the airflow direction `v_d` from the chord `x`, `e_d = n
    delta_d0 - x n_d` (theory §8): the Kutta-Joukowski force of the bound
    vortex along `n x x` in the airflow `v` is along `n v_x - x (n.v)`,
    linear in `v`, and is `n` at `v = x`."""
    n, x = jnp.asarray(normal), jnp.asarray(_CHORD)
    return x[None, :, None] * n[:, None, :] - n[:, :, None] * x[None, None, :]


class AeroSystem(eqx.Module):
    """Dense matrices of the quasi-steady panel aerodynamics of one model at
    one Mach number, built once (`from_model`).

    `Q (P, P)`: steady AIC; `G (6+n, P)`: generalised force per unit Delta cp
    and unit dynamic pressure (rigid force, moment about the origin, modal);
    `GQ = G Q`: generalised force per unit normalwash;
    `normal`, `control_point (P, 3)`; `theta_j`, `u_j (P, 3, n)`: rotation and
    translation of the control points per unit modal coordinate;
    `control_rotation (C, P, 3)`: `h_c x n_j` on the surface's panels, in
    the order of `control_names`; `camber_twist (P,)` [rad] the static
    normalwash of the panels' camber and twist; `tilt (3, 6+n, P)` the
    generalised turn of the lift per unit normalwash and unit component of
    the airflow direction's change from the chord (`lift_tilt`).

    The normalwash of the motion and the controls is a fixed combination
    of `M = 6 + 4n + 3C` panel patterns (`motion_patterns`) with
    coefficients from the state (`motion_coordinates`), so its generalised
    force and lift tilt are precomputed per pattern: `GQ_motion (6+n, M)`,
    `tilt_motion (3, 6+n, M)`, and those of the camber and twist,
    `GQ_camber`, `tilt_camber`. An evaluation then touches a panel-sized
    matrix only for the gust, the one panel-wise input (theory §8).
    """

    Q: Float[Array, "P P"]
    G: Float[Array, "k P"]
    GQ: Float[Array, "k P"]
    normal: Float[Array, "P 3"]
    control_point: Float[Array, "P 3"]
    theta_j: Float[Array, "P 3 n"]
    u_j: Float[Array, "P 3 n"]
    control_rotation: Float[Array, "C P 3"]
    n_dot_u: Float[Array, "P n"]
    r_cross_n: Float[Array, "P 3"]
    load_spline: RigidSpline
    area: Float[Array, " P"]
    r_load: Float[Array, "P 3"]
    u_load: Float[Array, "P 3 n"]
    mach: Float[Array, ""]
    camber_twist: Float[Array, " P"]
    tilt: Float[Array, "3 k P"]
    GQ_motion: Float[Array, "k M"]
    GQ_camber: Float[Array, " k"]
    tilt_motion: Float[Array, "3 k M"]
    tilt_camber: Float[Array, "3 k"]
    control_names: tuple[str, ...] = eqx.field(static=True)

    @classmethod
    def from_model(cls, model: Model, mach: float | Float[Array, ""],
                   Q: np.ndarray | Float[Array, "P P"] | None = None) -> "AeroSystem":
        if model.aero is None:
            raise ValueError(f"model {model.name!r} has no aerodynamic panels (model.aero is None)")
        aero, shapes = model.aero, model.modes.shapes
        panels = aero.panels
        Q = vlm_aic(panels, mach) if Q is None else Q
        # Unit Delta cp on panel j: force A_j n_j at its load point.
        force = panels.area[:, None] * panels.normal  # (P, 3)
        r_load = model.structure.position[aero.load.grid] + aero.load.arm
        trans_l, _ = _point_modes(aero.load, shapes)
        G = jnp.concatenate([
            force.T,
            cross(r_load, force).T,
            jnp.einsum("pka,pk->ap", trans_l, force),
        ])
        u_j, theta_j = _point_modes(aero.control, shapes)
        rotation = panels.control_panels[:, :, None] * cross(
            panels.hinge_axis[:, None, :], panels.normal[None, :, :]
        )
        Q = jnp.asarray(Q)
        # Generalised load per unit force component c at each load point: the
        # force, r x (moment), u . (modes); the turn of the lift per component d
        # of the airflow direction on it (`turn_patterns`).
        eye = jnp.broadcast_to(jnp.eye(3), (panels.n_panels, 3, 3))
        direction = jnp.concatenate([eye, jnp.einsum("kic,pi->pkc", LEVI_CIVITA, r_load),
                                     jnp.moveaxis(trans_l, 2, 1)], axis=1)  # (P, 6+n, 3)
        tilt = jnp.einsum("p,pdc,pkc,pq->dkq", panels.area, turn_patterns(panels.normal), direction, Q)
        n_dot_u = jnp.einsum("pk,pka->pa", panels.normal, u_j)
        r_cross_n = cross(panels.control_point, panels.normal)
        K = motion_patterns(panels.normal, r_cross_n, n_dot_u, theta_j, rotation)
        GQ = G @ Q
        camber = jnp.asarray(panels.camber_twist, dtype=float)
        return cls(Q, G, GQ, panels.normal, panels.control_point, theta_j, u_j, rotation, n_dot_u, r_cross_n,
                   aero.load, panels.area, r_load, trans_l, jnp.asarray(mach, dtype=float), panels.camber_twist,
                   tilt, GQ @ K, GQ @ camber, tilt @ K, tilt @ camber, panels.control_names)

    def with_camber_twist(self, camber_twist: Float[Array, " P"]) -> "AeroSystem":
        """The system with another static normalwash `camber_twist (P,)`
        [rad], its precomputed forces (`GQ_camber`, `tilt_camber`) updated
        (set it this way, not with `eqx.tree_at` alone)."""
        w0 = jnp.asarray(camber_twist, dtype=float)
        return eqx.tree_at(lambda s: (s.camber_twist, s.GQ_camber, s.tilt_camber), self,
                           (w0, self.GQ @ w0, self.tilt @ w0))

    def motion_coordinates(self, V, Omega, eta, eta_dot, deflection, V_air=None) -> Float[Array, " M"]:
        """The coefficients of `motion_patterns` in the normalwash of the
        motion and the controls, `-(V, Omega, eta_dot, eta x V_a, deflection
        x V_a) / U` [-], with `V_air` the velocity relative to the mean gust
        (`relative_velocity`; `V` without a gust)."""
        U = jnp.linalg.norm(V)
        V_air = V if V_air is None else V_air
        return -jnp.concatenate([V, Omega, eta_dot, jnp.outer(eta, V_air).ravel(),
                                 jnp.outer(deflection, V_air).ravel()]) / U

    def motion_rate(self, x, V, V_dot, Omega_dot, eta, eta_dot, eta_ddot, deflection, deflection_rate, V_air,
                    V_air_dot) -> Float[Array, " M"]:
        """The time derivative of `motion_coordinates` `x` [1/s], with the
        accelerations `V_dot` [m/s^2], `Omega_dot` [rad/s^2], `eta_ddot`
        and the rate of the relative velocity `V_air_dot`: `x = -y / U`, so
        `x_dot = -y_dot / U - x U_dot / U`."""
        U = jnp.linalg.norm(V)
        y_dot = jnp.concatenate([V_dot, Omega_dot, eta_ddot,
                                 (jnp.outer(eta_dot, V_air) + jnp.outer(eta, V_air_dot)).ravel(),
                                 (jnp.outer(deflection_rate, V_air) + jnp.outer(deflection, V_air_dot)).ravel()])
        return -y_dot / U - x * (V @ V_dot) / U**2

    def gust_inputs(self, gust: AbstractGust, t):
        """The gust at the panels: speed `u` [m/s] and rate `du` [m/s^2]
        along its direction (`gust.profile`), the normals' alignment
        `n_j . d` with it, all `(P,)`, and the area-weighted mean wind (3,)
        [m/s] and its rate (`relative_velocity`). The gust's panel-wise
        normalwash is `alignment u / U`."""
        u, du = gust.profile(t, self.control_point[:, 0])
        d = gust.direction
        return u, du, self.normal @ d, d * (self.area_weights @ u), d * (self.area_weights @ du)

    @property
    def area_weights(self) -> Float[Array, " P"]:
        """Panel areas over their sum: the weights of the mean wind."""
        return self.area / jnp.sum(self.area)

    def gust_sums(self, gust: OneMinusCosineGust, rows: Float[Array, "r P"]) -> GustSums:
        """`GustSums` of `rows` on a 1-cos gust's panel normalwash `n.d u`
        (times U) and, as the last column, of the area mean of `u`."""
        along = self.normal @ gust.direction
        columns = jnp.concatenate([rows * along[None, :], self.area_weights[None]]).T
        return GustSums.of(gust, self.control_point[:, 0], columns)

    def lift_tilt_of(self, dynamic_pressure, per_component, V_air, U) -> Float[Array, " k"]:
        """The turn of the lift (`lift_tilt`) from its generalised force per
        unit dynamic pressure and component of the airflow direction's
        change, `(3, 6+n)`: `q (V_a / U - x) . per_component`."""
        return dynamic_pressure * ((V_air / U - jnp.asarray(_CHORD)) @ per_component)

    def lift_tilt(self, dynamic_pressure, w, V_air, U) -> Float[Array, " k"]:
        """Generalised force of the turn of each panel force from its normal
        to the Kutta-Joukowski direction in the relative airflow (theory §8):
        `f_j = q A_j cp_j (n_j v_x - x (n_j.v))` with `v = V_a / U`, the
        velocity relative to the air `V_a` (`relative_velocity`) over the
        airspeed `U = |V|`, and the quasi-steady `cp = Q w` of the normalwash
        `w`; the part beyond `q A cp n`, which `G` holds. At incidence it is
        the forward component of the lift that balances drag-free flight, and
        the magnitude of the lift is kept: `|f_j| = q A_j |cp_j| |V_a| / U`.
        Linear in `V_a`, so one product of the precomputed `tilt` with `w`
        gives it."""
        return self.lift_tilt_of(dynamic_pressure, self.tilt @ w, V_air, U)

    def relative_velocity(self, V, wind: Float[Array, "P 3"]) -> Float[Array, "3"]:
        """`V - mean(wind)` [m/s]: the velocity relative to the air that the
        lift tilt sees, the wind at the control points averaged by panel
        area (one direction for all panels keeps the tilt a product with
        the precomputed `tilt`)."""
        return V - self.area_weights @ wind

    def panel_forces(self, dynamic_pressure, cp, V_air, U) -> Float[Array, "P 3"]:
        """Panel forces at the load points [N], turned as `lift_tilt` turns
        them: `q A cp (n + (v - x) . e)`, `e = turn_patterns(n)`, `v = V_a /
        U` (`n v_x - x (n.v)` for a normal across the chord)."""
        return (dynamic_pressure * self.area * cp)[:, None] * (self.normal + self.turn(V_air, U))

    def turn(self, V_air, U) -> Float[Array, "P 3"]:
        """The change of each panel's force direction from its normal, `(v -
        x) . e` (`panel_forces`)."""
        return jnp.einsum("d,pdc->pc", V_air / U - jnp.asarray(_CHORD), turn_patterns(self.normal))

    def _tilt(self, eta, deflection):
        """Rotation of each panel normal by elastic rotation and controls."""
        theta = jnp.einsum("pka,a->pk", self.theta_j, eta)
        return cross(theta, self.normal) + jnp.einsum("c,cpk->pk", deflection, self.control_rotation)

    def normalwash(self, V, Omega, eta, eta_dot, deflection, wind, tilt=None) -> Float[Array, " P"]:
        """`w_j` [-] (see module docs); `deflection (C,)` [rad], `wind (P, 3)`
        [m/s]; `tilt`: `_tilt(eta, deflection)` where the caller has it."""
        tilt = self._tilt(eta, deflection) if tilt is None else tilt
        return self._motion_normalwash(V, Omega, eta_dot, tilt, wind) + self.camber_twist

    def _motion_normalwash(self, V, Omega, eta_dot, tilt, wind):
        """The part of `w_j` that the motion, controls and gust make, with
        the normals' rotation `tilt (P, 3)`: the rotation sees the mean
        relative wind."""
        U = jnp.linalg.norm(V)
        num = (
            jnp.sum(self.normal * (wind - V[None, :]), axis=1) - tilt @ self.relative_velocity(V, wind)
            - self.r_cross_n @ Omega - self.n_dot_u @ eta_dot
        )
        return num / U

    def normalwash_rate(self, V, Omega, eta, eta_dot, deflection, wind, deflection_rate, wind_rate):
        """`w_dot = W a + w_dot_rest`: the Jacobian `W (P, 6+n)` with respect to
        `a = (V_dot, Omega_dot, eta_ddot)` and the rest, both analytic."""
        U = jnp.linalg.norm(V)
        tilt = self._tilt(eta, deflection)
        w_motion = self._motion_normalwash(V, Omega, eta_dot, tilt, wind)
        w = w_motion + self.camber_twist
        # The camber and twist normalwash is fixed: it does not scale with 1/U.
        dw_dV = (-self.normal - tilt) / U - w_motion[:, None] * V[None, :] / U**2
        W = jnp.concatenate([dw_dV, -self.r_cross_n / U, -self.n_dot_u / U], axis=1)
        tilt_rate = self._tilt(eta_dot, deflection_rate)
        rest = (jnp.sum(self.normal * wind_rate, axis=1) + tilt @ (self.area_weights @ wind_rate)
                - tilt_rate @ self.relative_velocity(V, wind)) / U
        return w, W, rest


class QuasiSteadyAerodynamics(AbstractStatelessLoads):
    """Quasi-steady (k = 0) panel aerodynamics: `Delta cp = Q_jj(0) w`.

    **Arguments:**

    - `system`: `AeroSystem` of the model.
    - `altitude_m`: flight altitude [m] (ISA density).
    - `controls`: `fn(t, state) -> (C,)` surface deflections [rad] in the
      order of `panels.control_names`, or `None` for none.
    - `gust`: a gust (`AbstractGust`: e.g. `OneMinusCosineGust`) or `None`.
    """

    system: AeroSystem
    density: Float[Array, ""]
    controls: Callable | None = None
    gust: AbstractGust | None = None
    gust_sums: GustSums | None = None

    def __init__(self, system, altitude_m=0.0, controls=None, gust=None):
        self.system = system
        self.density = isa(altitude_m).density
        self.controls = controls
        self.gust = gust

    def in_gust(self, gust) -> "QuasiSteadyAerodynamics":
        """Itself: the panels see a gust through the case's own `gust`."""
        return self

    def for_integration(self, system) -> "QuasiSteadyAerodynamics":
        """With a 1-cos gust: its generalised force, lift tilt and mean
        over the panels in closed form (`GustSums`)."""
        if not isinstance(self.gust, OneMinusCosineGust):
            return self
        s = self.system
        rows = jnp.concatenate([s.GQ, s.tilt.reshape(-1, s.tilt.shape[-1])])  # GQ and the lift tilt
        return with_fields(self, gust_sums=s.gust_sums(self.gust, rows))

    def inputs(self, t, state):
        C = self.system.control_rotation.shape[0]
        deflection = jnp.zeros(C) if self.controls is None else jnp.asarray(self.controls(t, state))
        if self.gust is None:
            wind = dwind = jnp.zeros_like(self.system.control_point)
        else:
            wind, dwind = self.gust.wind(t, self.system.control_point[:, 0])
        return deflection, wind, dwind

    def __call__(self, t, state, eom_system) -> GeneralizedLoads:
        # The motion's normalwash through its precomputed patterns; only the
        # gust is panel-wise.
        s, V = self.system, state.V
        U = jnp.linalg.norm(V)
        C = s.control_rotation.shape[0]
        deflection = jnp.zeros(C) if self.controls is None else jnp.asarray(self.controls(t, state))
        V_air, force, per_component = V, s.GQ_camber, s.tilt_camber
        if self.gust_sums is not None:
            k = s.GQ.shape[0]
            sums = self.gust_sums(t)[0]  # GQ and the lift tilt on n.d u, the mean of u
            V_air = V - self.gust.direction * sums[-1]
            force, per_component = force + sums[:k] / U, per_component + sums[k:-1].reshape(s.tilt.shape[:2]) / U
        elif self.gust is not None:
            u, _, along, mean_wind, _ = s.gust_inputs(self.gust, t)
            V_air = V - mean_wind
            w_gust = along * u / U
            force, per_component = force + s.GQ @ w_gust, per_component + s.tilt @ w_gust
        x = s.motion_coordinates(V, state.Omega, state.eta, state.eta_dot, deflection, V_air)
        force, per_component = force + s.GQ_motion @ x, per_component + s.tilt_motion @ x
        q = 0.5 * self.density * U**2
        f = q * force + s.lift_tilt_of(q, per_component, V_air, U)
        return generalized_from_vector(f)

    def nodal(self, t, state, eom_system, accelerations=None):
        """Panel forces (turned, `AeroSystem.panel_forces`) carried to the
        grids by the spline."""
        deflection, wind, _ = self.inputs(t, state)
        s, U = self.system, jnp.linalg.norm(state.V)
        w = s.normalwash(state.V, state.Omega, state.eta, state.eta_dot, deflection, wind)
        q = 0.5 * self.density * U**2
        force = s.panel_forces(q, s.Q @ w, s.relative_velocity(state.V, wind), U)
        p_k = jnp.concatenate([force, jnp.zeros_like(force)], axis=1)
        return s.load_spline.grid_loads(p_k, eom_system.shapes.shape[0])


class UnsteadyAerodynamics(AbstractLoads):
    """Unsteady panel aerodynamics in the time domain through a Roger rational
    function approximation (see `flexjax.aero.fit_rfa`):

        F / q = A0 w + A1 (b/U) w_dot + lags,

    with `w_dot` analytic: its acceleration part `A1 (b/U) W a` is returned as
    added mass (moved to the left-hand side of the equations of motion), the
    lag states live in `State.aero` with shape `rfa.state_shape`: per row
    (`x_l_dot = -(U/b) beta_l x_l + A_l w_dot`, lags `sum_l x_l`) or in the
    minimum-state form on the input directions (`x_dot = -(U/b) beta x + E
    B' w_dot`, lags `D x`). With input states the motion enters through its
    coordinates (`AeroSystem.motion_coordinates` and `motion_rate`) and the
    precomputed `GeneralisedRFA` matrices on them, the gust through the
    panel rows `gust_rows` (in closed form for a 1-cos gust, `GustSums`).
    Control rates are the time derivative of `controls(t, state)` at fixed
    state.

    The RFA rows are either the generalised coordinates (`fit_model_rfa`, 6+n
    rows) or the grid DOFs (`fit_model_rfa(..., nodal=True)`, 6N rows): then
    `nodal` gives the unsteady grid loads for force summation and the
    generalised forces are their projection `Phi' F` (precomputed in
    `rfa.generalised`), so the loads identities hold exactly.

    **Arguments:** as `QuasiSteadyAerodynamics`, plus `rfa` fitted for the
    same model and Mach number, and `control_rates`: `fn(t, state) -> (C,)`
    [rad/s] where the deflections are states (actuators), else `None` (the
    rates are `d controls / dt` at fixed state).
    """

    system: AeroSystem
    rfa: RationalApproximation
    density: Float[Array, ""]
    controls: Callable | None = None
    gust: AbstractGust | None = None
    control_rates: Callable | None = None
    gust_sums: GustSums | None = None
    camber_force: Float[Array, " k"] | None = None
    elastic_inverse: Float[Array, "n n"] | None = None

    def __init__(self, system, rfa, altitude_m=0.0, controls=None, gust=None, control_rates=None):
        rows, k = rfa.A0.shape[0], system.G.shape[0]
        if (rfa.projection is None and rows != k) or (rfa.projection is not None and rfa.projection.shape[0] != k):
            raise ValueError(f"UnsteadyAerodynamics: the RFA's {rows} rows do not fit this model ({k} coordinates)")
        if rfa.A0.shape[1] != system.Q.shape[0]:
            raise ValueError(f"UnsteadyAerodynamics: the RFA has {rfa.A0.shape[1]} panel columns, the model "
                             f"{system.Q.shape[0]} panels")
        if rfa.generalised is None or rfa.generalised.F1_rates is None:
            rfa = rfa.with_projection(rfa.projection, system)
        self.system, self.rfa = system, rfa
        self.density = isa(altitude_m).density
        self.controls, self.gust, self.control_rates = controls, gust, control_rates

    @property
    def projection(self):
        return self.rfa.projection

    def initial_state(self, eom_system):
        return jnp.zeros(self.rfa.state_shape)

    def in_gust(self, gust) -> "UnsteadyAerodynamics":
        """Itself: the panels see a gust through the case's own `gust`."""
        return self

    def for_integration(self, system) -> "UnsteadyAerodynamics":
        """What stays fixed during a case, made once: the inverse of the
        elastic block of the generalised mass with the added mass (`M_EE +
        rho b / 2 F1_rates[6:, 3:]`, the added mass's part that does not
        depend on the state; see `GeneralizedLoads`). With input states
        also the camber's generalised force `G0 w0`, and with a 1-cos gust
        the sums of its panel normalwash on `gust_rows` and its mean over
        the panels, in closed form (`GustSums`)."""
        s, g = self.system, self.rfa.generalised
        elastic = system.tensors.M_EE + 0.5 * self.density * self.rfa.semichord_m * g.F1_rates[6:, 3:]
        fixed = with_fields(self, elastic_inverse=inv(elastic))
        if self.rfa.basis is None:
            return fixed
        sums = s.gust_sums(self.gust, g.gust_rows) if isinstance(self.gust, OneMinusCosineGust) else None
        return with_fields(fixed, gust_sums=sums, camber_force=g.G0 @ s.camber_twist)

    def _controls(self, t, state):
        """Deflections (C,) [rad] and their rates [rad/s] at fixed state."""
        if self.controls is None:
            zero = jnp.zeros(self.system.control_rotation.shape[0])
            return zero, zero
        if self.control_rates is not None:  # deflections that are states (actuators)
            return jnp.asarray(self.controls(t, state), dtype=float), self.control_rates(t, state)
        return jax.jvp(lambda tt: jnp.asarray(self.controls(tt, state), dtype=float), (t,), (jnp.ones_like(t),))

    def _inputs(self, t, state):
        """`(w, W, rest)` of `normalwash_rate` and the velocity relative to
        the air (`AeroSystem.relative_velocity`)."""
        deflection, deflection_rate = self._controls(t, state)
        if self.gust is None:
            wind = wind_rate = jnp.zeros_like(self.system.control_point)
        else:
            wind, wind_rate = self.gust.wind(t, self.system.control_point[:, 0])
        w, W, rest = self.system.normalwash_rate(
            state.V, state.Omega, state.eta, state.eta_dot, deflection, wind, deflection_rate, wind_rate)
        return w, W, rest, self.system.relative_velocity(state.V, wind)

    def __call__(self, t, state, eom_system) -> GeneralizedLoads:
        return self.loads_and_rate(t, state, eom_system)[0]

    def loads_and_rate(self, t, state, eom_system):
        """The generalised loads and the lag states' rate from one evaluation
        of the normalwash and its rate."""
        U = jnp.linalg.norm(state.V)
        q = 0.5 * self.density * U**2
        b_U = self.rfa.semichord_m / U
        g = self.rfa.generalised
        if self.rfa.basis is not None:
            f, added, rate = self._input_state_loads(t, state, U, q, b_U)
        else:
            w, W, rest, V_air = self._inputs(t, state)
            lags = jnp.sum(state.aero, axis=0)  # row states: the lag forces are the states' sum
            lags = lags if self.projection is None else self.projection @ lags
            f = q * (g.G0 @ w + b_U * (g.F1 @ rest) + lags)
            added = jnp.concatenate([g.F1 @ W[:, :3], -g.F1_rates / U], axis=1)
            rate = lambda acc: self._decay(state, U) + jnp.einsum(
                "lkp,p->lk", self.rfa.A, rest + W @ jnp.concatenate(acc))
            f = f + self.system.lift_tilt(q, w, V_air, U)  # the lift's turn, of quasi-steady pressures
        return generalized_from_vector(f, -q * b_U * added, self.elastic_inverse), rate

    def _input_state_loads(self, t, state, U, q, b_U):
        """`loads_and_rate` with input states: the generalised force without
        the added mass, the added mass's coefficients and the lag rates."""
        g = self.rfa.generalised
        x, x_rest, V_air, wind_rate, gust, gust_rate, (deflection, deflection_rate) = self._input_coordinates(
            t, state)
        G0_gust, F1_gust, E_gust, tilt_gust = gust
        # (G0 on the camber made per solve, not stored: it follows the system's `camber_twist`.)
        camber = g.G0 @ self.system.camber_twist if self.camber_force is None else self.camber_force
        quasi_steady = camber + g.G0_motion @ x + G0_gust
        per_component = self.system.tilt_camber + self.system.tilt_motion @ x + tilt_gust
        # A1 on the normalwash rate in the input directions, `B' w_dot = B' K x_dot + d/dt (B' w_gust)`:
        # here its part without accelerations; the rest is added mass.
        unsteady = g.F1_motion @ x_rest + gust_rate[0]
        f = q * (quasi_steady + b_U * unsteady + g.G_lag @ state.aero)
        f = f + self.system.lift_tilt_of(q, per_component, V_air, U)
        # The acceleration terms of x_dot and of d/dt (1/U) on the gust: V_dot moves U, the
        # elastic and control rotations' airspeed, and V itself.
        k, n = g.F1.shape[0], state.eta.shape[0]
        M_V = g.F1_motion[:, 6 + n:].reshape(k, -1, 3)  # (k, n + C, 3): eta x V_a and deflection x V_a
        rotation = jnp.einsum("kad,a->kd", M_V, jnp.concatenate([state.eta, deflection]))
        F1_u = g.F1_motion @ x + F1_gust
        per_V_dot = -(g.F1_motion[:, :3] + rotation) / U - jnp.outer(F1_u, state.V) / U**2
        added = jnp.concatenate([per_V_dot, -g.F1_rates / U], axis=1)

        def rate(acc):
            V_dot, Omega_dot, eta_ddot = acc
            x_dot = self.system.motion_rate(x, state.V, V_dot, Omega_dot, state.eta, state.eta_dot, eta_ddot,
                                            deflection, deflection_rate, V_air, V_dot - wind_rate)
            u_dot = g.E_motion @ x_dot + gust_rate[1] - E_gust * (state.V @ V_dot) / U**2
            return self._decay(state, U) + u_dot
        return f, added, rate

    def _input_coordinates(self, t, state):
        """Input states: the motion's coordinates `x (M,)`
        (`AeroSystem.motion_coordinates`) and their rate without
        accelerations `x_rest (M,)`, the velocity relative to the air and the
        rate of the mean wind (3,); and the gust's panel normalwash `w_gust =
        n.d u / U` on the `gust_rows` (`GeneralisedRFA.gust_parts`: `G0 w`,
        `F1 B' w`, `E B' w`, the lift tilt) with the rate parts `(F1 B' du /
        U, E B' du / U)`; zeros without a gust; and the deflections and their
        rates. Only the gust is panel-wise, one pass over the panels for it
        and its rate."""
        s, g = self.system, self.rfa.generalised
        deflection, deflection_rate = self._controls(t, state)
        V, U = state.V, jnp.linalg.norm(state.V)
        k, n_lag = g.G0.shape[0], g.E_motion.shape[0]
        if self.gust is None:
            V_air, wind_rate = V, jnp.zeros(3)
            value, rate = jnp.zeros(g.gust_rows.shape[0]), jnp.zeros(g.gust_rows.shape[0])
        elif self.gust_sums is not None:  # a 1-cos gust in closed form
            sums, rates = self.gust_sums(t)
            d = self.gust.direction
            value, rate = sums[:-1], rates[:-1]
            V_air, wind_rate = V - d * sums[-1], d * rates[-1]
        else:
            u, du, along, mean_wind, wind_rate = s.gust_inputs(self.gust, t)
            V_air = V - mean_wind
            value = g.gust_rows @ (along * u)
            rate = jnp.zeros_like(value).at[k:2 * k + n_lag].set(g.gust_rows[k:2 * k + n_lag] @ (along * du))
        x = s.motion_coordinates(V, state.Omega, state.eta, state.eta_dot, deflection, V_air)
        zero = jnp.zeros(3)
        x_rest = s.motion_rate(x, V, zero, zero, state.eta, state.eta_dot, jnp.zeros_like(state.eta), deflection,
                               deflection_rate, V_air, -wind_rate)
        gust = g.gust_parts(value / U)
        return x, x_rest, V_air, wind_rate, gust, g.gust_parts(rate / U)[1:3], (deflection, deflection_rate)

    def nodal(self, t, state, eom_system, accelerations=None):
        """Unsteady grid loads (N, 6) (nodal RFA only), including the part
        proportional to the accelerations (pass them: `(V_dot, Omega_dot,
        eta_ddot)`)."""
        if self.projection is None:
            raise NotImplementedError(
                "UnsteadyAerodynamics: this RFA has generalised rows only; fit it with "
                "fit_model_rfa(..., nodal=True) to recover nodal and station loads"
            )
        if accelerations is None:
            raise ValueError("UnsteadyAerodynamics.nodal needs the accelerations (V_dot, Omega_dot, eta_ddot)")
        if self.rfa.basis is not None:
            return self._nodal_inputs(t, state, eom_system, accelerations)
        # Row states: panel by panel.
        w, W, rest, V_air = self._inputs(t, state)
        w_dot = rest + W @ jnp.concatenate(accelerations)
        U = jnp.linalg.norm(state.V)
        q = 0.5 * self.density * U**2
        r = self.rfa
        f = q * (r.A0 @ w + (r.semichord_m / U) * (r.A1 @ w_dot) + jnp.sum(state.aero, axis=0))
        return f.reshape(-1, 6) + self._nodal_tilt(q, self.system.Q @ w, V_air, U, eom_system)

    def _nodal_inputs(self, t, state, eom_system, accelerations):
        """`nodal` with input states: the motion through its coordinates and
        patterns (`A0_motion`, `A1_motion`, `Q_motion`), the same arithmetic
        as `loads_and_rate`, so that the generalised forces are the nodal
        loads' projection; panel by panel only the gust's steady part `A0
        w_gust`, and its input coordinates `B' w_gust` (in closed form for a
        1-cos gust)."""
        r, s = self.rfa, self.system
        g = r.generalised
        if g.A0_motion is None:
            raise ValueError("UnsteadyAerodynamics.nodal: the RFA has no nodal matrices; project it with "
                             "flexjax.aero.project_nodal_rfa(rfa, model, system)")
        V_dot, Omega_dot, eta_ddot = accelerations
        deflection, deflection_rate = self._controls(t, state)
        V, U = state.V, jnp.linalg.norm(state.V)
        q = 0.5 * self.density * U**2
        steady = r.A0 @ s.camber_twist
        V_air, wind_rate = V, jnp.zeros(3)
        gust = gust_rate = jnp.zeros(r.basis.shape[1])
        if self.gust is not None:
            u, du, along, mean_wind, wind_rate = s.gust_inputs(self.gust, t)
            V_air, steady = V - mean_wind, steady + r.A0 @ (along * u / U)
            if isinstance(self.gust, OneMinusCosineGust):
                # The input coordinates in closed form; made from the fixed case alone, so that a vmap over
                # the output times makes the sums once.
                (gust, gust_rate) = (a[:-1] for a in s.gust_sums(self.gust, r.basis.T)(t))
            else:
                gust, gust_rate = r.basis.T @ (along * u), r.basis.T @ (along * du)
            gust, gust_rate = gust / U, gust_rate / U
        x = s.motion_coordinates(V, state.Omega, state.eta, state.eta_dot, deflection, V_air)
        x_dot = s.motion_rate(x, V, V_dot, Omega_dot, state.eta, state.eta_dot, eta_ddot, deflection,
                              deflection_rate, V_air, V_dot - wind_rate)
        unsteady = g.A1_motion @ x_dot + r.A1 @ (gust_rate - gust * (V @ V_dot) / U**2)
        f = q * (steady + g.A0_motion @ x + (r.semichord_m / U) * unsteady + r.A @ state.aero)
        # The lift tilt of quasi-steady pressures, the gust's through its input coordinates (as `loads_and_rate`).
        cp = g.Q_motion @ x + s.Q @ s.camber_twist + g.Q_basis @ gust
        return f.reshape(-1, 6) + self._nodal_tilt(q, cp, V_air, U, eom_system)

    def _nodal_tilt(self, q, cp, V_air, U, eom_system):
        """Grid loads (N, 6) of the turn of the panel forces `q A cp n` of
        the quasi-steady pressures `cp` (`AeroSystem.lift_tilt`)."""
        s = self.system
        tilt = (q * s.area * cp)[:, None] * s.turn(V_air, U)
        p_k = jnp.concatenate([tilt, jnp.zeros_like(tilt)], axis=1)
        return s.load_spline.grid_loads(p_k, eom_system.shapes.shape[0])

    def state_rate(self, t, state, eom_system, accelerations):
        return self.loads_and_rate(t, state, eom_system)[1](accelerations)

    def _decay(self, state, U):
        poles = self.rfa.poles.reshape(self.rfa.poles.shape + (1,) * (state.aero.ndim - 1))
        return -(U / self.rfa.semichord_m) * poles * state.aero


class Thrust(AbstractStatelessLoads):
    """Engine thrust at grids: `force (E, 3)` [N] body axes at grid rows
    `grid (E,)`, scaled by `throttle(t, state) -> (E,)` if given."""

    grid: Int[Array, " E"]
    force: Float[Array, "E 3"]
    throttle: Callable | None = None
    per_force: Float[Array, "k d"] | None = None  # generalised loads per unit force (`for_integration`)

    def _forces(self, t, state):
        return self.force if self.throttle is None else self.force * jnp.asarray(self.throttle(t, state))[:, None]

    def _nodal_of(self, f, n_grids):
        return jnp.zeros((n_grids, 6)).at[self.grid, :3].add(f.reshape(-1, 3))

    def nodal(self, t, state, eom_system, accelerations=None):
        return self._nodal_of(self._forces(t, state), eom_system.shapes.shape[0])

    def in_gust(self, gust) -> "Thrust":
        """Itself: the engines' force does not depend on the wind."""
        return self

    def for_integration(self, system) -> "Thrust":
        """The generalised loads per unit engine force, made once per solve."""
        per_force = generalized_of_linear(lambda f: self._nodal_of(f, system.shapes.shape[0]), self.force.size, system)
        return with_fields(self, per_force=per_force)

    def __call__(self, t, state, eom_system) -> GeneralizedLoads:
        if self.per_force is not None:
            return generalized_from_vector(self.per_force @ self._forces(t, state).reshape(-1))
        return generalized_from_nodal(self.nodal(t, state, eom_system), eom_system.rigid_modes, eom_system.shapes)
