"""Aerodynamic corrections from a database (CFD, wind tunnel, flight test).

[R] (section IV) corrects the panel-method forces with measured or computed data,
including nonlinear terms such as alpha*beta or beta^2. Here a correction is
a set of increments of the body-axis force and moment coefficients
`[C_X, C_Y, C_Z, C_l, C_m, C_n]`, each a polynomial in angle of attack
`alpha = atan(w/u)`, sideslip `beta = asin(v/U)` [rad] and the control
deflections [rad]:

    Delta C_i = sum_t c[t, i] alpha^a_t beta^b_t delta_1^d1_t ...

given at several Mach numbers and interpolated linearly at the flight Mach.
Forces are `q S Delta C_{X,Y,Z}`, moments `q S (b Delta C_l, c Delta C_m,
b Delta C_n)` about the reference point; they are applied at the grid nearest
to the reference point (force plus the transfer moment), so their
generalised forces follow the same virtual work as every nodal load. A
`distribution` spreads the force over grids where it acts (e.g. profile
drag over the wing and fuselage grids, in shares of the total); the moment
that keeps the resultant about the reference point exact goes to the
reference grid, so the aircraft's balance does not depend on the spread.

The angles are those of the aircraft relative to the air: in a gust
(`in_gust`, which every case applies to its condition's extra loads) the
velocity is `V - v_wind`, with the wind averaged over the model's panels by
area (the panels' own, delayed, gust inputs: a gust met by the wing acts on
the coefficients as it reaches the wing). An upward gust then changes the
coefficients as the aircraft sinking at the gust's speed would. The
dynamic pressure, like the panels', is that of the airspeed `|V|`.
"""

from collections.abc import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._forcing import (
    AbstractStatelessLoads,
    generalized_from_nodal,
    generalized_from_vector,
    generalized_of_linear,
    with_fields,
)
from .._geometry import skew
from .._model._model import Model
from ._atmosphere import isa
from ._gust import AbstractGust, OneMinusCosineGust
from ._gust_sums import GustSums


class CoefficientCorrection(AbstractStatelessLoads):
    """Polynomial coefficient increments (see module docs).

    **Arguments:**

    - `exponents`: `(T, 2 + C)` integer powers of (alpha, beta, delta_1..C).
    - `coefficients`: `(M, T, 6)` coefficient of each term at each Mach
      number of `mach_table (M,)`, for C_X, C_Y, C_Z, C_l, C_m, C_n.
    - `mach`: the flight Mach number (interpolated once).
    - `model`: the `Model` (reference area, span, chord; the grid nearest
      to `reference_point` carries the loads).
    - `reference_point`: moment reference [m], body axes.
    - `altitude_m`: for the ISA density.
    - `controls`: `fn(t, state) -> (C,)` deflections, or `None`.
    - `distribution`: `(grid_ids (K,), shares (K,))`: the force's shares at
      those grids (normalised to sum to 1), or `None` (all at the reference
      grid).
    - `gust`: the gust the angles are taken relative to, or `None`; usually
      left out and set by the case (`in_gust`).
    """

    exponents: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    coefficients: Float[Array, "T 6"]
    grid: int = eqx.field(static=True)
    nodal_map: Float[Array, "N 6 6"]  # nodal loads per unit force and moment about the reference point
    scale: Float[Array, "6"]
    density: Float[Array, ""]
    controls: Callable | None = None
    gust: AbstractGust | None = None
    gust_x: Float[Array, " P"] | None = None
    gust_weights: Float[Array, " P"] | None = None
    gust_sums: GustSums | None = None
    per_load: Float[Array, "k 6"] | None = None  # generalised loads per unit force and moment (`for_integration`)

    def __init__(self, exponents, coefficients, mach_table, mach, model: Model, reference_point,
                 altitude_m=0.0, controls=None, distribution=None, gust=None):
        exponents = np.asarray(exponents, dtype=np.int64)
        coefficients = np.asarray(coefficients, dtype=float)
        mach_table = np.atleast_1d(np.asarray(mach_table, dtype=float))
        if coefficients.shape != (len(mach_table), len(exponents), 6):
            raise ValueError(
                f"CoefficientCorrection.coefficients has shape {coefficients.shape}, expected "
                f"(n_mach={len(mach_table)}, n_terms={len(exponents)}, 6)"
            )
        if not mach_table.min() <= mach <= mach_table.max():
            raise ValueError(f"mach = {mach} is outside the correction table's {mach_table.min()}..{mach_table.max()}")
        interp = np.stack([[np.interp(mach, mach_table, coefficients[:, t, i]) for i in range(6)]
                           for t in range(len(exponents))]).reshape(len(exponents), 6)
        pos = np.asarray(model.structure.position)
        ref = np.asarray(reference_point, dtype=float)
        self.grid = int(np.argmin(np.sum((pos - ref) ** 2, axis=1)))
        a = model.aero
        self.scale = jnp.asarray(a.area_m2 * np.array([1, 1, 1, a.span_m, a.chord_m, a.span_m]))
        self.exponents = tuple(tuple(int(e) for e in row) for row in exponents)
        self.coefficients = jnp.asarray(interp)
        self.density = isa(altitude_m).density
        self.controls = controls
        # The spread to the grids is linear in the force and moment: a fixed map, made here once (one
        # contraction to evaluate and to differentiate, not a dozen small slices and scatters).
        nodal_map = np.zeros((pos.shape[0], 6, 6))
        eye = np.eye(3)
        if distribution is None:  # force and its transfer moment at the reference grid
            nodal_map[self.grid, :3, :3] = eye
            nodal_map[self.grid, 3:, :3] = np.asarray(skew(jnp.asarray(ref - pos[self.grid])))
        else:
            ids, shares = (np.asarray(a) for a in distribution)
            shares = np.asarray(shares, dtype=float)
            if ids.shape != shares.shape or ids.ndim != 1 or not np.all(np.isfinite(shares)) or np.any(shares < 0) \
                    or shares.sum() <= 0:
                raise ValueError("CoefficientCorrection.distribution: give (grid_ids (K,), shares (K,)) with shares "
                                 ">= 0 and a positive sum")
            rows = np.asarray(model.structure.index_of(ids.tolist()))
            shares = shares / shares.sum()
            # The moment that keeps the resultant about the reference point: M + sum_k (ref - r_k) x F_k.
            np.add.at(nodal_map, (rows, slice(0, 3), slice(0, 3)), shares[:, None, None] * eye)
            nodal_map[self.grid, 3:, :3] += np.einsum("k,kab->ab", shares, np.asarray(skew(jnp.asarray(ref[None] - pos[rows]))))
        nodal_map[self.grid, 3:, 3:] += eye
        self.nodal_map = jnp.asarray(nodal_map)
        if model.aero is None:  # no panels: the wind at the reference point
            self.gust_x, self.gust_weights = jnp.asarray(ref[:1]), jnp.ones(1)
        else:
            panels = model.aero.panels
            self.gust_x = jnp.asarray(panels.control_point[:, 0])
            self.gust_weights = jnp.asarray(panels.area / jnp.sum(panels.area))
        self.gust = gust

    def in_gust(self, gust) -> "CoefficientCorrection":
        return with_fields(self, gust=gust, gust_sums=None)

    def for_integration(self, system) -> "CoefficientCorrection":
        """The generalised loads per unit force and moment (`(6+n, 6)`, the
        spread to the grids is linear in them) and, with a 1-cos gust, its
        mean over the panels in closed form (`GustSums`)."""
        per_load = generalized_of_linear(lambda fm: self._nodal_of(fm, system.shapes.shape[0]), 6, system)
        sums = None
        if isinstance(self.gust, OneMinusCosineGust):
            sums = GustSums.of(self.gust, self.gust_x, self.gust_weights[:, None])
        return with_fields(self, gust_sums=sums, per_load=per_load)

    def relative_velocity(self, t, state) -> Float[Array, "3"]:
        """The aircraft's velocity relative to the air, `V - v_wind` [m/s],
        body axes (the wind averaged over the panels by area)."""
        if self.gust is None:
            return state.V
        if self.gust_sums is not None:
            mean = self.gust_sums(t)[0][0]
        else:
            mean = self.gust_weights @ self.gust.profile(t, self.gust_x)[0]
        return state.V - mean * self.gust.direction

    def increments(self, t, state) -> Float[Array, "6"]:
        """`Delta C` (6,) at this state, angles relative to the air."""
        V = self.relative_velocity(t, state)
        variables = jnp.stack([jnp.arctan2(V[2], V[0]), jnp.arcsin(V[1] / jnp.linalg.norm(V))])
        n_controls = len(self.exponents[0]) - 2
        if n_controls:
            variables = jnp.concatenate([variables, jnp.asarray(self.controls(t, state), dtype=float)[:n_controls]])
        # The monomials from a table of each variable's powers, one product per variable over all terms
        # (a few operations whatever the number of terms).
        exponents = np.asarray(self.exponents)  # (T, 2 + C)
        powers = jnp.stack([jnp.ones_like(variables)] + [variables**e for e in range(1, int(exponents.max()) + 1)])
        monomials = jnp.ones(exponents.shape[0])
        for i in range(exponents.shape[1]):
            monomials = monomials * powers[exponents[:, i], i]
        return monomials @ self.coefficients

    def _loads(self, t, state) -> Float[Array, "6"]:
        """Force [N] and moment about the reference point [N m], body axes."""
        q = 0.5 * self.density * jnp.sum(state.V**2)
        return q * self.scale * self.increments(t, state)

    def nodal(self, t, state, eom_system, accelerations=None):
        return self._nodal_of(self._loads(t, state), eom_system.shapes.shape[0])

    def _nodal_of(self, fm, n_grids):
        """The nodal loads (N, 6) of force and moment `fm (6,)` (linear)."""
        if n_grids != self.nodal_map.shape[0]:
            raise ValueError(f"CoefficientCorrection: built for a model of {self.nodal_map.shape[0]} grids, "
                             f"applied to one of {n_grids}; build it with the model it flies with")
        return jnp.einsum("gkd,d->gk", self.nodal_map, fm)

    def __call__(self, t, state, eom_system):
        if self.per_load is not None:
            return generalized_from_vector(self.per_load @ self._loads(t, state))
        return generalized_from_nodal(self.nodal(t, state, eom_system), eom_system.rigid_modes, eom_system.shapes)
