"""Flutter (issue 16): the Goland wing's roots over airspeed, tracked by
mode, against its published three-dimensional flutter point and against the
nonlinear simulation on either side of the flutter speed."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax.cases._maneuvers import ControlSchedule, Maneuver

SPEEDS = np.arange(150.0, 186.0, 5.0)


@pytest.fixture(scope="module")
def goland():
    model = flexjax.models.goland_wing(n_modes=6)
    # The published points' density (1.02 kg/m^3), a near-incompressible doublet lattice.
    condition = flexjax.FlightCondition(model, 0.1, flexjax.models.GOLAND_ALTITUDE_M)
    rfa = flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True)
    return model, condition, rfa


@pytest.fixture(scope="module")
def sweep(goland):
    _, condition, rfa = goland
    return flexjax.flutter_sweep(condition, SPEEDS, rfa=rfa, trimmed=False)


def test_goland_wind_off_modes_are_the_coupled_cantilevers(goland):
    """Symmetric and antisymmetric pairs (the heavy root clamps); the c.g.
    behind the elastic axis couples bending and torsion, which pushes the
    first frequency below the uncoupled bending one, 3.516 sqrt(EI / m L^4)
    = 49.5 rad/s, and the second above the uncoupled torsion, pi/2
    sqrt(GJ / I L^2) = 87.1 rad/s."""
    model, _, _ = goland
    w = 2 * np.pi * np.asarray(model.modes.frequency_hz)
    np.testing.assert_allclose(w[0::2], w[1::2], rtol=1e-4)
    p, L = flexjax.models.GOLAND, flexjax.models.GOLAND["semispan_m"]
    bending = 1.8751**2 * np.sqrt(p["EI_Nm2"] / (p["mass_kg_m"] * L**4))
    torsion = np.pi / 2 * np.sqrt(p["GJ_Nm2"] / (p["pitch_inertia_ea_kg_m"] * L**2))
    assert 0.9 * bending < w[0] < bending and torsion < w[2] < 1.2 * torsion


def test_goland_flutter_is_the_published_three_dimensional_point(goland, sweep):
    """The cantilever at its wall is the mirror model's symmetric modes.
    Their flutter is bending-torsion, the torsion branch going unstable, at
    the three-dimensional potential-flow speed (166 m/s, unsteady vortex
    lattice) within 3 % and at Goland's frequency (70.7 rad/s) within 3 %;
    strip theory's 137.2 m/s lacks the finite wing's tip relief."""
    model, _, _ = goland
    symmetric = flexjax.mode_symmetry(model)
    assert sorted(symmetric) == [-1, -1, -1, 1, 1, 1]
    first = next(c for c in sweep.crossings if symmetric[c["mode"]] == 1)
    assert first["kind"] == "flutter"
    assert first["mode"] == np.flatnonzero(symmetric == 1)[1]  # the second symmetric mode: first torsion
    assert first["speed_m_s"] == pytest.approx(flexjax.models.GOLAND_FLUTTER_SPEED_3D_M_S, rel=0.03)
    assert 2 * np.pi * first["frequency_hz"] == pytest.approx(flexjax.models.GOLAND_FLUTTER_FREQUENCY_RAD_S, rel=0.03)
    assert np.all(sweep.damping_ratio[0] > 0)  # stable at the lowest speed
    # Speed to speed, the tracking followed every mode (the first row compares with the wind-off modes,
    # which the air at 150 m/s mixes).
    assert sweep.mac[1:].min() > 0.9
    assert sweep.margin(sweep.speed() / 1.15) == pytest.approx(1.0)


def test_mode_symmetry_tells_symmetric_from_antisymmetric_modes(goland):
    """Against the definition: a symmetric mode lifts both tips alike, an
    antisymmetric one lifts them opposite."""
    model, _, _ = goland
    tips = [int(np.argmax(np.asarray(model.structure.position)[:, 1])),
            int(np.argmin(np.asarray(model.structure.position)[:, 1]))]
    lift = np.asarray(model.modes.shapes)[tips, 2, :]
    np.testing.assert_array_equal(flexjax.mode_symmetry(model), np.sign(lift[0] * lift[1]).astype(int))


@pytest.mark.parametrize("factor", [0.95, 1.05])
def test_the_nonlinear_simulation_decays_below_and_grows_above_the_flutter_speed(factor, goland, sweep):
    _, condition, rfa = goland
    V = factor * sweep.speed("flutter")
    flown = eqx.tree_at(lambda c: c.airspeed, condition, jnp.asarray(V))
    start = eqx.tree_at(lambda t: t.state.eta, flexjax.straight_flight(flown), jnp.full(6, 1e-3))
    case = Maneuver(start, ControlSchedule(jnp.array([0.0, 1.0]), jnp.zeros((2, 1))), 3.0, rfa=rfa, label="kick",
                    g=0.0)
    eta = np.abs(np.asarray(flexjax.simulate(case, n_out=601, integrator=flexjax.FixedStep(1e-3)).eta))
    ratio = eta[-150:].max() / eta[50:200].max()
    assert (ratio < 0.5) if factor < 1 else (ratio > 2.0)


@pytest.mark.slow
@pytest.mark.long  # 130 s; the flutter point itself is checked by test_goland_flutter_is_the_published_three_dimensional_point
def test_flutter_point_and_its_gradient_match_central_differences(goland, sweep):
    """The crossing refined by Newton's method; dV_F/dp by implicit differentiation through the modes, the nodal
    RFA's projection and the eigenvalue problem, against central
    differences, for design changes that keep the wing and its mirror
    image alike (the wall): an asymmetric change mixes each symmetric mode
    with its antisymmetric twin, whose frequency differs by the root body's
    mass ratio, so its derivative holds over steps of that size only."""
    model, condition, rfa = goland
    crossing = next(c for c in sweep.crossings if flexjax.mode_symmetry(model)[c["mode"]] == 1)
    p0 = flexjax.Parameters.nominal(model)

    def speed(p):
        design = condition.with_model(flexjax.parametrized_model(model, p))
        return flexjax.flutter_point(design, crossing, rfa=rfa, trimmed=False).speed_m_s

    point = flexjax.flutter_point(condition, crossing, rfa=rfa, trimmed=False)
    assert bool(point.converged)
    assert abs(float(point.eigenvalue.real)) < 1e-8 * abs(complex(point.eigenvalue))
    assert float(point.speed_m_s) == pytest.approx(crossing["speed_m_s"], rel=2e-3)  # the sweep interpolates
    assert float(point.eigenvalue.imag) / (2 * np.pi) == pytest.approx(crossing["frequency_hz"], rel=2e-3)
    value, gradient = jax.jit(jax.value_and_grad(speed))(p0)
    assert float(value) == pytest.approx(float(point.speed_m_s), rel=1e-10)
    speed = jax.jit(speed)
    n = model.stiffness.scale.shape[0] // 2  # elements 0..n-1 right, n..2n-1 the image
    half = np.random.default_rng(3).uniform(0.5, 1.5, n)
    tips = np.argsort(np.abs(np.asarray(model.structure.position)[:, 1]))[-2:]
    # One direction of stiffness and tip masses together (steps of 1e-4 in each scale, 1e-2 kg).
    v = eqx.tree_at(lambda p: (p.stiffness_scale, p.mass), jax.tree_util.tree_map(jnp.zeros_like, p0),
                    (jnp.asarray(np.concatenate([half, half])), jnp.zeros_like(p0.mass).at[tips].set(100.0)))
    step = 1e-4
    shifted = lambda s: jax.tree_util.tree_map(lambda x, d: x + s * step * d, p0, v)
    fd = float(speed(shifted(1.0)) - speed(shifted(-1.0))) / (2 * step)
    ad = float(jnp.vdot(gradient.stiffness_scale, v.stiffness_scale) + jnp.vdot(gradient.mass, v.mass))
    assert abs(fd) > 1e-3 * float(value)
    assert ad == pytest.approx(fd, rel=1e-4)


def test_a_matched_sweep_flutters_where_a_fixed_altitude_sweep_does():
    """At Mach 0.5 over altitude (V = M a(h)): at the altitude found, a
    sweep over airspeed with the same aerodynamics flutters at M a(h)."""
    model = flexjax.models.goland_wing(n_modes=4)
    condition = flexjax.FlightCondition(model, 0.5, 0.0)
    rfa = flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True)
    matched = flexjax.matched_flutter_sweep(condition, np.arange(0.0, 8001.0, 2000.0), rfa=rfa, trimmed=False)
    assert np.all(np.diff(matched.airspeed) > 0)  # EAS ascending as the altitude falls
    first = matched.crossings[0]
    h = first["altitude_m"]
    V = 0.5 * float(flexjax.aero.isa(h).speed_of_sound)
    at_h = flexjax.FlightCondition(model, 0.5, h)
    fixed = flexjax.flutter_sweep(at_h, np.linspace(0.9, 1.1, 5) * V, rfa=rfa, trimmed=False)
    assert fixed.crossings[0]["mode"] == first["mode"]
    assert fixed.crossings[0]["speed_m_s"] == pytest.approx(V, rel=0.01)  # both interpolate linearly


@pytest.mark.parametrize("speeds, message", [
    ([170.0], "at least two"), ([180.0, 170.0], "ascending"), ([-10.0, 150.0], "positive"),
    ([150.0, np.nan], "positive"), ([150.0, 150.0], "ascending")])
def test_flutter_sweep_refuses_speeds_it_cannot_bracket(goland, speeds, message):
    _, condition, rfa = goland
    with pytest.raises(flexjax.InputError, match=message):
        flexjax.flutter_sweep(condition, speeds, rfa=rfa, trimmed=False)


def test_an_instability_at_the_first_speed_is_reported_not_missed(goland, sweep):
    """A sweep that starts above the flutter speed has no crossing to find:
    the modes unstable at its first speed are reported as such (with a
    warning), the flutter speed is 0 (below the sweep) and the margin 0,
    never 'no flutter'. Refining such a crossing is refused."""
    _, condition, rfa = goland
    above = sweep.speed("flutter") + 10.0
    with pytest.warns(UserWarning, match="unstable .* at the first speed"):
        result = flexjax.flutter_sweep(condition, [above, above + 5.0], rfa=rfa, trimmed=False)
    assert result.unstable_at_start
    first = next(c for c in result.crossings if c["at_start"])
    assert first["speed_m_s"] == above and first["kind"] == "flutter"
    assert result.speed("flutter") == 0.0 and result.margin(100.0) == 0.0
    with pytest.raises(flexjax.InputError, match="first speed"):
        flexjax.flutter_point(condition, first, rfa=rfa, trimmed=False)


def test_tracking_over_a_wide_speed_range_has_no_zero_over_zero(goland):
    """From almost wind-off to far beyond flutter (roots through zero
    frequency, lag roots without a modal part): every step of the tracking
    is finite and each crossing has its bracket in the sweep."""
    _, condition, rfa = goland
    speeds = np.linspace(2.0, 400.0, 25)
    with pytest.warns(UserWarning):  # the fastest roots leave the RFA's fit range
        result = flexjax.flutter_sweep(condition, speeds, rfa=rfa, trimmed=False)
    assert np.all(np.isfinite(result.eigenvalue)) and np.all(np.isfinite(result.mac))
    assert np.all((result.mac >= 0) & (result.mac <= 1))
    assert result.crossings and 150.0 < result.speed("flutter") < 185.0
    for c in result.crossings:
        low, high = c["bracket_m_s"]
        assert c["at_start"] or (low in speeds and high in speeds and low <= c["speed_m_s"] <= high)


def test_mac_of_a_root_without_modal_part_is_zero_not_nan():
    from flexjax._linear._flutter import _mac  # the tracking's criterion itself

    # A tracked root whose modal part is 1e-200 of its eigenvector (its squared norm underflows: 0/0 in
    # the plain formula), and roots without any modal part.
    shapes = np.array([[1.0, 0.0], [0.0, 1e-200]], dtype=complex)
    part = np.array([[1.0, 0.0, 0.0], [0.0, 1e-320, 0.0]], dtype=complex)
    mac = _mac(shapes, part)
    assert np.all(np.isfinite(mac))
    np.testing.assert_allclose(mac, [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(_mac(np.eye(2, dtype=complex), np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2)), 0.5)


def test_roots_beyond_the_fit_range_are_flagged(goland):
    """An RFA fitted to k <= 0.2 only: the bending-torsion flutter at 70
    rad/s and 160 m/s is at k = 0.4, which the fit never saw. The crossing is
    flagged and warned of."""
    model, condition, _ = goland
    narrow = flexjax.aero.fit_model_rfa(model, condition.aero, nodal=True,
                                        k_reduced=flexjax.aero.default_reduced_frequencies(0.2, 10))
    with pytest.warns(UserWarning, match="beyond the RFA's fit range"):
        result = flexjax.flutter_sweep(condition, [150.0, 160.0, 170.0, 180.0], rfa=narrow, trimmed=False)
    assert result.k_fit_max == pytest.approx(0.2)
    assert result.outside_fit.shape == result.eigenvalue.shape and result.outside_fit.any()
    assert all(c["outside_fit"] for c in result.crossings if 60 < 2 * np.pi * c["frequency_hz"] < 80)


def test_mode_symmetry_with_a_deck_s_round_off_and_refusing_an_asymmetric_model(goland):
    """Mirror grids that agree to 1 mm (a deck's round-off, 1e-4 of the 12 m wing)
    still classify every mode; a grid 0.3 m off its image is an error naming
    the grid, not a row of zeros."""
    model, _, _ = goland
    expected = flexjax.mode_symmetry(model)
    assert np.all(expected != 0)
    position = np.asarray(model.structure.position)
    right = position[:, 1] > 0.1
    shifted = eqx.tree_at(lambda m: m.structure.position, model,
                          jnp.asarray(position + np.where(right[:, None], [0.001, 0.0, 0.0], 0.0)))
    np.testing.assert_array_equal(flexjax.mode_symmetry(shifted), expected)
    tip = int(np.argmax(position[:, 1]))
    moved = eqx.tree_at(lambda m: m.structure.position, model, jnp.asarray(position).at[tip, 0].add(0.3))
    with pytest.raises(flexjax.ModelError, match=f"grid {int(model.structure.grid_id[tip])}"):
        flexjax.mode_symmetry(moved)


def test_flutter_point_is_refined_inside_its_bracket(goland, sweep):
    """The refinement starts inside the crossing's bracket and is converged
    only where it ends there: a bracket that holds no crossing gives a point
    that is not converged, never another crossing's speed as this one's."""
    model, condition, rfa = goland
    crossing = next(c for c in sweep.crossings if flexjax.mode_symmetry(model)[c["mode"]] == 1)
    point = flexjax.flutter_point(condition, crossing, rfa=rfa, trimmed=False)
    low, high = crossing["bracket_m_s"]
    assert bool(point.converged) and low <= float(point.speed_m_s) <= high
    elsewhere = dict(crossing, bracket_m_s=(low - 40.0, low - 30.0), speed_m_s=low - 35.0)
    assert not bool(flexjax.flutter_point(condition, elsewhere, rfa=rfa, trimmed=False).converged)
