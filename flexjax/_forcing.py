"""External (non-conservative) loads and their generalised forces ([R] eq. 24-28).

A load model is an `AbstractLoads` Module called inside the vector field as
`loads(t, state, system) -> GeneralizedLoads`. Gravity is not a load model: it
is conservative and enters the equations of motion exactly (theory §3).

Nodal loads `P_g` (N, 6) act at the grids; their generalised forces follow the
virtual work of [R] (eq. 26-28, small deformations): force and moment about the
body-frame origin from the undeformed grid positions, `[F; M] = Phi_gR' P_g`,
and `Q_E = Phi_gE' P_g`.
"""

import abc
import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


def with_fields(module: eqx.Module, **fields) -> eqx.Module:
    """A copy of `module` with some fields replaced, without its `__init__`
    (for fields that may be `None`, which `eqx.tree_at` cannot tell apart)."""
    new = object.__new__(type(module))
    for f in dataclasses.fields(module):
        object.__setattr__(new, f.name, fields.pop(f.name, getattr(module, f.name)))
    if fields:
        raise TypeError(f"{type(module).__name__} has no fields {sorted(fields)}")
    return new


class AbstractTimeFunction(eqx.Module):
    """An input of a load model that depends on time alone, made once per
    solve (`AbstractLoads.for_integration`): `f(t)` [s] -> a pytree of
    arrays. Its one implementation is the closed-form gust sums
    (`flexjax.aero.GustSums`).

    A reverse-mode solve on fixed steps (`flexjax._dynamics._fixed_step`)
    evaluates it at every stage time before its loop (`StageValues`): read
    inside the loop from a table that depends on the differentiated
    parameters, it would make reverse mode add a table-sized cotangent at
    every evaluation; tabulated, the cotangents are stacked per step and
    reach the table once.
    """

    @abc.abstractmethod
    def __call__(self, t):
        """The value at time `t` [s]."""


class StageValues(eqx.Module):
    """An `AbstractTimeFunction` evaluated at the stage times `times (s,)`
    [s] of one step: `values`, its outputs with a leading `(s,)` axis (built
    for all steps at once, `(K, s)` and `(K, s, ...)`, and sliced per step).
    Called at one of those times it returns that stage's value; at any
    other time, NaN (a time it was not tabulated at is a defect that must
    show, not a silently wrong input)."""

    times: Float[Array, "*steps s"]
    values: object

    @classmethod
    def of(cls, function: AbstractTimeFunction, times: Float[Array, "*steps s"]) -> "StageValues":
        flat = times.reshape(-1)
        values = jax.vmap(function)(flat)
        return cls(times, jax.tree_util.tree_map(lambda v: v.reshape(times.shape + v.shape[1:]), values))

    def __call__(self, t):
        gap = jnp.abs(self.times - t)
        i = jnp.argmin(gap)
        # The stage times are computed as the solver computes them: equal to round-off.
        hit = gap[i] <= 1e-12 * (1.0 + jnp.abs(t))
        return jax.tree_util.tree_map(lambda v: jnp.where(hit, v[i], jnp.nan), self.values)


class GeneralizedLoads(eqx.Module):
    """Loads on the generalised coordinates: `force` [N] and `moment` about the
    body-frame origin [N m] in body axes, `modal` forces `Q_E` (n,).

    `added_mass` (6+n, 6+n), if not `None`, is the part of the loads that is
    proportional to the accelerations `a = (V_dot, Omega_dot, eta_ddot)`:
    the total load is `(force, moment, modal) - added_mass @ a`. The equations
    of motion move it to the left-hand side, so that loads depending on
    accelerations (unsteady aerodynamics) stay explicit.

    `elastic_inverse` (n, n), if not `None`, is `(M_EE + added_mass[6:, 6:])^-1`
    with the generalised mass's constant elastic block `M_EE`: given where
    the added mass's elastic block is constant during a case (unsteady
    aerodynamics at a fixed density), made once per case, so that the
    equations of motion solve a 6 x 6 system per evaluation instead of
    (6+n) x (6+n).
    """

    force: Float[Array, "3"]
    moment: Float[Array, "3"]
    modal: Float[Array, " n"]
    added_mass: Float[Array, "k k"] | None = None
    elastic_inverse: Float[Array, "n n"] | None = None

    def __add__(self, other: "GeneralizedLoads") -> "GeneralizedLoads":
        masses = [m for m in (self.added_mass, other.added_mass) if m is not None]
        # The inverse of one load model's elastic block stays valid only where it is the one added mass.
        inverse = (self.elastic_inverse if other.added_mass is None else
                   other.elastic_inverse if self.added_mass is None else None)
        return GeneralizedLoads(
            self.force + other.force, self.moment + other.moment, self.modal + other.modal,
            sum(masses[1:], masses[0]) if masses else None, inverse,
        )

    @classmethod
    def zeros(cls, n_modes: int) -> "GeneralizedLoads":
        return cls(jnp.zeros(3), jnp.zeros(3), jnp.zeros(n_modes))


def generalized_from_nodal(
    P_g: Float[Array, "N 6"], rigid_modes: Float[Array, "N 6 6"], shapes: Float[Array, "N 6 n"]
) -> GeneralizedLoads:
    """`[F; M] = Phi_gR' P_g`, `Q_E = Phi_gE' P_g` ([R] eq. 27)."""
    rigid = jnp.einsum("ikr,ik->r", rigid_modes, P_g)
    return GeneralizedLoads(rigid[:3], rigid[3:], jnp.einsum("ika,ik->a", shapes, P_g))


def generalized_of_linear(nodal_of: Callable, n_inputs: int, system) -> Float[Array, "k d"]:
    """`(6+n, d)`: the generalised loads per unit input of nodal loads that
    are linear in `d` inputs, `nodal_of(v (d,)) -> (N, 6)`; column `i` is
    `Phi' nodal_of(e_i)`. Made once per solve, it replaces the projection
    of a nodal load on every mode in each evaluation by `(6+n, d) @ v`."""

    def column(e):
        g = generalized_from_nodal(nodal_of(e), system.rigid_modes, system.shapes)
        return jnp.concatenate([g.force, g.moment, g.modal])

    return jax.vmap(column, out_axes=1)(jnp.eye(n_inputs))


def generalized_from_vector(f: Float[Array, " k"], added_mass: Float[Array, "k k"] | None = None,
                            elastic_inverse: Float[Array, "n n"] | None = None) -> GeneralizedLoads:
    """`GeneralizedLoads` of a stacked `(force, moment, modal)` vector."""
    return GeneralizedLoads(f[:3], f[3:6], f[6:], added_mass, elastic_inverse)


class AbstractLoads(eqx.Module):
    """A load model: external loads as a function of time and state.

    A load model may carry states of its own (aerodynamic lag states) in
    `State.aero`: `initial_state` gives them and `state_rate` their rate,
    which gets the accelerations just solved for, so that rates of the
    downwash are analytic and no state is hidden. At most one part of a
    `SumOfLoads` may carry states. A load model of your own without states,
    the same at every solve and blind to a gust, derives from
    `AbstractFixedLoads` and gives `__call__` and `nodal` only.
    Every method is abstract here and final where it is implemented
    (equinox's abstract/final rule): a subclass never overrides behaviour
    it inherits.
    """

    @abc.abstractmethod
    def __call__(self, t, state, system) -> GeneralizedLoads:
        """Generalised loads at time `t` [s] and `state` for the `EOMSystem`."""

    @abc.abstractmethod
    def nodal(self, t, state, system, accelerations=None) -> Float[Array, "N 6"]:
        """The same loads as nodal forces and moments at the grids (N, 6), for
        loads recovery; their generalised forces equal `__call__`'s (with the
        added-mass part evaluated at `accelerations`)."""

    @abc.abstractmethod
    def initial_state(self, system):
        """Initial `State.aero`, or `None` if the model has no states."""

    @abc.abstractmethod
    def state_rate(self, t, state, system, accelerations):
        """Time derivative of `State.aero`; `accelerations = (V_dot,
        Omega_dot, eta_ddot)`."""

    @abc.abstractmethod
    def loads_and_rate(self, t, state, system) -> tuple[GeneralizedLoads, Callable]:
        """`(self(t, state, system), rate)`, `rate(accelerations)` the
        `state_rate`: what the vector field calls, so that a load model with
        states computes what both need (its inputs) once per evaluation
        (`separate_rate` for one that has nothing to share)."""

    @abc.abstractmethod
    def for_integration(self, system) -> "AbstractLoads":
        """The load model as the integrator evaluates it: what depends on
        the case but not on time (a gust's closed-form sums,
        `flexjax.aero.GustSums`) made once per solve, inside the compiled
        function (`prepare`); the model itself where there is nothing."""

    @abc.abstractmethod
    def in_gust(self, gust) -> "AbstractLoads":
        """This load model as flown through `gust` (an `AbstractGust`): a
        model whose loads depend on the wind relative to the aircraft (an
        aerodynamic database in angle of attack) returns a copy that sees
        it; one that does not, itself."""


def separate_rate(loads: AbstractLoads, t, state, system) -> tuple[GeneralizedLoads, Callable]:
    """`loads.loads_and_rate` of a model whose loads and state rate share
    nothing: the two evaluated apart."""
    return loads(t, state, system), lambda accelerations: loads.state_rate(t, state, system, accelerations)


def no_state_rate(state):
    """The rate of `State.aero` for a load model without states: zero."""
    return jax.tree_util.tree_map(jnp.zeros_like, state.aero)


class AbstractStatelessLoads(AbstractLoads):
    """A load model without states of its own."""

    def initial_state(self, system):
        return None

    def state_rate(self, t, state, system, accelerations):
        return no_state_rate(state)

    def loads_and_rate(self, t, state, system):
        return separate_rate(self, t, state, system)


class AbstractFixedLoads(AbstractStatelessLoads):
    """A load model without states, the same at every solve and blind to a
    gust: subclasses give `__call__` and `nodal`."""

    def for_integration(self, system) -> "AbstractFixedLoads":
        return self

    def in_gust(self, gust) -> "AbstractFixedLoads":
        return self


def no_nodal_form(loads: AbstractLoads):
    return NotImplementedError(
        f"{type(loads).__name__} has no nodal form, so loads recovery (force summation) "
        "cannot use it; give the loads as NodalLoads or use a model with a nodal form"
    )


class NoLoads(AbstractFixedLoads):
    """No external loads (free flight in vacuum)."""

    def __call__(self, t, state, system) -> GeneralizedLoads:
        return GeneralizedLoads.zeros(state.eta.shape[0])

    def nodal(self, t, state, system, accelerations=None):
        return jnp.zeros((system.shapes.shape[0], 6))


class NodalLoads(AbstractFixedLoads):
    """Nodal loads `P_g = fn(t, state)` of shape (N, 6): forces [N] and moments
    [N m] at the grids, body axes. Define `fn` once (it is static under jit)."""

    fn: Callable

    def __call__(self, t, state, system) -> GeneralizedLoads:
        return generalized_from_nodal(self.fn(t, state), system.rigid_modes, system.shapes)

    def nodal(self, t, state, system, accelerations=None):
        return jnp.asarray(self.fn(t, state))


class BodyLoads(AbstractFixedLoads):
    """Body loads `(force, moment) = fn(t, state)`: force [N] and moment about the
    body-frame origin [N m], body axes."""

    fn: Callable

    def __call__(self, t, state, system) -> GeneralizedLoads:
        force, moment = self.fn(t, state)
        return GeneralizedLoads(
            jnp.asarray(force), jnp.asarray(moment), jnp.zeros(state.eta.shape[0])
        )

    def nodal(self, t, state, system, accelerations=None):
        raise no_nodal_form(self)


class SumOfLoads(AbstractLoads):
    """The sum of several load models."""

    parts: tuple[AbstractLoads, ...]

    def __call__(self, t, state, system) -> GeneralizedLoads:
        total = GeneralizedLoads.zeros(state.eta.shape[0])
        for part in self.parts:
            total = total + part(t, state, system)
        return total

    def nodal(self, t, state, system, accelerations=None):
        return sum(part.nodal(t, state, system, accelerations) for part in self.parts)

    def in_gust(self, gust) -> "SumOfLoads":
        return SumOfLoads(tuple(part.in_gust(gust) for part in self.parts))

    def for_integration(self, system) -> "SumOfLoads":
        return SumOfLoads(tuple(part.for_integration(system) for part in self.parts))

    def _stateful(self, system):
        owners = [p for p in self.parts if p.initial_state(system) is not None]
        if len(owners) > 1:
            raise ValueError("SumOfLoads: at most one load model may carry states (State.aero)")
        return owners[0] if owners else None

    def initial_state(self, system):
        owner = self._stateful(system)
        return None if owner is None else owner.initial_state(system)

    def state_rate(self, t, state, system, accelerations):
        owner = self._stateful(system)
        if owner is None:
            return no_state_rate(state)
        return owner.state_rate(t, state, system, accelerations)

    def loads_and_rate(self, t, state, system):
        owner = self._stateful(system)
        if owner is None:
            return separate_rate(self, t, state, system)
        total, rate = owner.loads_and_rate(t, state, system)
        for part in self.parts:
            if part is not owner:
                total = total + part(t, state, system)
        return total, rate
