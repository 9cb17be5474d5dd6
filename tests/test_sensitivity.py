"""Load sensitivities: design parameters, gradients against central finite
differences, forward against reverse mode, KS against the hard max."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax

# Central differences with a relative step h = 1e-4: the truncation error
# (h^2 f''' / 6, about 1e-8 relative here) and the round-off (about
# 1e-16 |f| / h = 1e-12 relative, plus the trim's Newton tolerance) both stay
# far below the 1e-4 asked for.
STEP = 1e-4


REDUCED = dict(aero_mesh="coarse", n_modes=6)


@pytest.fixture(scope="module")
def problem():
    """Reduced model: coarse panels, 6 modes, two 0.6 s vertical gusts."""
    model = flexjax.models.generic_transport(**REDUCED)
    items = flexjax.models.transport_structural_masses(**REDUCED)

    def gusts(trim):
        return [flexjax.cases.gust_encounter(trim, gradient_m=H, duration=0.6, lead_m=5.0, label="gust")
                for H in (20.0, 60.0)]

    return flexjax.LoadsProblem([flexjax.FlightCondition(model, 0.5)], gusts, items=items,
                                integrator=flexjax.FixedStep(5e-3), n_out=41)


@pytest.fixture(scope="module")
def root_bending(problem):
    """Peak wing-root bending, its nominal loads and the pullback of the loads."""
    response = flexjax.peak_load(problem, "wing_right_00", "Mx")
    p0 = problem.nominal_parameters()
    S0, pullback = jax.vjp(lambda p: problem.station_loads(p)[1], p0)
    return response, p0, S0, pullback


def test_nominal_parameters_reproduce_the_model(problem):
    model = problem.model
    again = flexjax.parametrized_model(model, problem.nominal_parameters(), problem.items)
    s, t = model.structure, again.structure
    np.testing.assert_allclose(t.mass, s.mass, rtol=1e-13)
    np.testing.assert_allclose(t.mass_offset, s.mass_offset, atol=1e-12)
    np.testing.assert_allclose(t.inertia, s.inertia, rtol=1e-10, atol=1e-9 * float(jnp.max(s.inertia)))
    np.testing.assert_allclose(again.modes.frequency_hz, model.modes.frequency_hz, rtol=1e-10)


def test_item_scale_moves_mass_and_cg_exactly(problem):
    """Doubling the right wing's structure adds its mass at its own c.g."""
    model, items = problem.model, problem.items
    right = np.asarray(model.stiffness.group)[np.asarray(items.element)] == model.stiffness.group_names.index("wing_right")
    p = eqx.tree_at(lambda p: p.item_scale, problem.nominal_parameters(), jnp.where(jnp.asarray(right), 2.0, 1.0))
    s0, s1 = model.structure, flexjax.parametrized_model(model, p, items).structure
    added = float(jnp.sum(items.mass[right]))
    assert added == pytest.approx(15_000.0, rel=1e-12)
    assert float(s1.total_mass) == pytest.approx(float(s0.total_mass) + added, rel=1e-13)
    first = float(s0.total_mass) * s0.center_of_gravity + jnp.sum(items.mass[right, None] * items.cg[right], axis=0)
    np.testing.assert_allclose(s1.center_of_gravity, first / float(s1.total_mass), atol=1e-12)


@pytest.mark.parametrize("name", ["stiffness_scale",
                                  *(pytest.param(n, marks=pytest.mark.slow) for n in ("mass", "mass_offset", "item_scale"))])
def test_gradient_matches_central_differences(problem, root_bending, name):
    """A random direction through every parameter of one kind at once."""
    response, p0, S0, pullback = root_bending
    (g,) = pullback(jax.grad(response)(S0))
    x = getattr(p0, name)
    v = np.random.default_rng(7).normal(size=x.shape)
    if name == "mass":
        v = v * np.asarray(x)  # relative steps: grid masses span 100 kg to 20 t
    f = lambda p: float(response(problem.station_loads(p)[1]))
    shifted = lambda s: f(eqx.tree_at(lambda p: getattr(p, name), p0, x + s * STEP * v))
    fd = (shifted(1.0) - shifted(-1.0)) / (2 * STEP)
    ad = float(jnp.sum(getattr(g, name) * v))
    assert abs(fd) > 1e-3 * float(response(S0))  # the direction matters
    assert ad == pytest.approx(fd, rel=1e-4)


def test_single_element_gradient_matches_central_differences(problem, root_bending):
    """The root wing element, whose stiffness the root bending feels most."""
    response, p0, S0, pullback = root_bending
    (g,) = pullback(jax.grad(response)(S0))
    e = int(np.flatnonzero(np.asarray(problem.model.stiffness.group) == 1)[0])
    f = lambda s: float(response(problem.station_loads(
        eqx.tree_at(lambda p: p.stiffness_scale, p0, p0.stiffness_scale.at[e].add(s * STEP)))[1]))
    assert float(g.stiffness_scale[e]) == pytest.approx((f(1.0) - f(-1.0)) / (2 * STEP), rel=1e-4)


def test_ks_gradient_tends_to_the_hard_max_gradient(root_bending):
    """The critical case and time are unique here: as KS sharpens its value
    and gradient approach those of the true max."""
    response, _, S0, pullback = root_bending
    hard = dataclasses.replace(response, hard=True)
    (gh,) = pullback(jax.grad(hard)(S0))
    ref = jnp.linalg.norm(gh.stiffness_scale)
    errors, n = [], 2 * S0.shape[0] * S0.shape[1]
    for rho in (1e2, 1e3, 1e4):
        ks = dataclasses.replace(response, rho=rho)
        (gk,) = pullback(jax.grad(ks)(S0))
        errors.append(float(jnp.linalg.norm(gk.stiffness_scale - gh.stiffness_scale) / ref))
        value, peak = float(ks(S0)), float(hard(S0))
        assert peak <= value <= peak + response.scale * np.log(n) / rho
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-2


@pytest.mark.slow
@pytest.mark.long  # the sensitivity tests check the same gradients against central differences
def test_forward_mode_equals_reverse_mode(problem, root_bending):
    """Two design variables (right and left wing stiffness factors) by
    forward mode, against the reverse-mode element gradient summed."""
    response, p0, S0, pullback = root_bending
    group = jnp.asarray(problem.model.stiffness.group)
    names = problem.model.stiffness.group_names
    masks = jnp.stack([group == names.index("wing_right"), group == names.index("wing_left")]).astype(float)

    def to_parameters(x):
        return eqx.tree_at(lambda p: p.stiffness_scale, p0, p0.stiffness_scale * (1.0 + (x - 1.0) @ masks))

    value, jac = flexjax.sensitivities(problem, response, jnp.ones(2), to_parameters=to_parameters, mode="forward")
    (g,) = pullback(jax.grad(response)(S0))
    assert float(value) == pytest.approx(float(response(S0)), rel=1e-12)
    np.testing.assert_allclose(jac, masks @ g.stiffness_scale, rtol=1e-9)


def test_a_known_trim_gives_the_same_trim_and_derivative(problem):
    """`trim_solution(..., known=trim_unknowns(...))` skips Newton's method
    and takes only its differentiable step: the same trim and, by the
    implicit function theorem at the same solution, the same derivative of
    alpha, pitch command and thrust along a random change of every element
    stiffness. A 2.5 g pull-up: two solves (stabiliser at 1 g, then the
    elevator). Newton stops at rtol 1e-11, so both agree to about that."""
    from flexjax.cases._trim import trim_solution, trim_unknowns

    model, items = problem.model, problem.items
    pull_up = flexjax.FlightCondition(model, 0.5, load_factor=2.5)
    p0 = problem.nominal_parameters()
    v = eqx.tree_at(lambda p: p.stiffness_scale, jax.tree_util.tree_map(jnp.zeros_like, p0),
                    jnp.asarray(np.random.default_rng(3).normal(size=p0.stiffness_scale.shape)))

    def trimmed(p, known):
        condition = pull_up.with_model(flexjax.parametrized_model(model, p, items))
        tr = trim_solution(condition, known=trim_unknowns(condition) if known else None)[0]
        return jnp.stack([tr.alpha, tr.pitch, tr.thrust_N])

    (a, da), (b, db) = (jax.jvp(lambda p: trimmed(p, known), (p0,), (v,)) for known in (False, True))
    np.testing.assert_allclose(b, a, rtol=1e-10)
    np.testing.assert_allclose(db, da, rtol=1e-8, atol=1e-8 * float(jnp.max(jnp.abs(da))))
    assert float(jnp.max(jnp.abs(da))) > 0.0


def test_ks_max_bounds():
    x = jnp.asarray(np.random.default_rng(0).normal(size=(50, 3)))
    for rho in (1.0, 10.0, 1000.0):
        ks = flexjax.ks_max(x, rho, axis=0)
        assert jnp.all(ks >= x.max(axis=0)) and jnp.all(ks <= x.max(axis=0) + np.log(50) / rho)


def test_problem_refuses_cases_it_cannot_differentiate(problem):
    model = problem.model
    other = flexjax.trim(flexjax.FlightCondition(model, 0.44))
    foreign = lambda trim: [flexjax.cases.gust_encounter(other, gradient_m=30.0, duration=0.5)]
    with pytest.raises(ValueError, match="build every case from the trim"):
        flexjax.LoadsProblem([flexjax.FlightCondition(model, 0.5)], foreign)
    light = flexjax.models.generic_transport(fuel_mass_kg=10_000.0, **REDUCED)
    with pytest.raises(ValueError, match="the same Model"):
        flexjax.LoadsProblem([flexjax.FlightCondition(model, 0.5), flexjax.FlightCondition(light, 0.5)], foreign)
    with pytest.raises(ValueError, match="mode"):
        flexjax.sensitivities(problem, lambda S: S.sum(), mode="sideways")


@pytest.mark.slow
def test_unsteady_gradient_matches_central_differences(problem):
    """A gust with unsteady aerodynamics (nodal RFA: grid rows, the same for
    every design; only its projection on the modes is recomputed)."""
    model = problem.model
    condition = flexjax.FlightCondition(model, 0.5)
    rfa = flexjax.aero.fit_model_rfa(model, condition.aero, n_poles=4, nodal=True)

    def gust(trim):
        return [flexjax.cases.gust_encounter(trim, gradient_m=40.0, duration=0.5, lead_m=5.0, rfa=rfa, label="gust")]

    unsteady = flexjax.LoadsProblem([condition], gust, integrator=flexjax.FixedStep(5e-3), n_out=26)
    response = flexjax.peak_load(unsteady, "wing_right_00", "Mx")
    value, g = flexjax.sensitivities(unsteady, response)
    p0 = unsteady.nominal_parameters()
    v = np.random.default_rng(11).normal(size=p0.stiffness_scale.shape)
    f = lambda s: float(response(unsteady.station_loads(
        eqx.tree_at(lambda p: p.stiffness_scale, p0, p0.stiffness_scale + s * STEP * v))[1]))
    fd = (f(1.0) - f(-1.0)) / (2 * STEP)
    assert abs(fd) > 1e-3 * float(value)
    assert float(jnp.dot(g.stiffness_scale, v)) == pytest.approx(fd, rel=1e-4)
