"""The 1-cos gust's closed-form panel sums (`flexjax.aero.GustSums`, issue
13): against the panel-wise sums they replace, and the load models that
use them inside the integrator against the same models evaluated panel by
panel, with quasi-steady and unsteady aerodynamics."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import flexjax
from flexjax import aero


def test_closed_form_sums_equal_the_panel_wise_sums():
    """Random points and columns, times from before the gust reaches the
    first point to after it has left the last: both sums to round-off
    (the cumulative sums' error is about the machine epsilon times the
    sum of the columns' magnitudes)."""
    rng = np.random.default_rng(3)
    x = jnp.asarray(rng.uniform(-25.0, 35.0, 400))
    c = jnp.asarray(rng.normal(size=(400, 5)))
    H, V = 9.0, 210.0
    gust = aero.OneMinusCosineGust(H, 11.0, (0.0, 0.0, -1.0), 36.0, V)
    sums = aero.GustSums.of(gust, x, c)
    scale = np.abs(np.asarray(c)).sum(axis=0)
    for t in np.linspace(-0.01, (61.0 + 2 * H) / V + 0.01, 53):
        u, du = gust.profile(t, x)
        s, ds = sums(t)
        np.testing.assert_allclose(s, u @ c, rtol=0, atol=1e-13 * 11.0 * scale.max())
        np.testing.assert_allclose(ds, du @ c, rtol=0, atol=1e-13 * 11.0 * np.pi / H * V * scale.max())
    # Outside the encounter both vanish.
    assert float(jnp.abs(sums(-0.05)[0]).max()) == 0.0


@pytest.mark.parametrize("states", [None, "inputs"])
def test_load_models_in_the_integrator_equal_the_panel_wise_ones(coarse_trim, states):
    """`for_integration` (what `simulate` flies) gives the loads, the added
    mass and the lag states' rates of the panel-wise evaluation of the
    same 1-cos gust case (aerodynamics and the example database), to
    round-off, at times across the encounter, on a perturbed state; and
    the generalised loads still equal the projection of the nodal ones."""
    condition = coarse_trim.condition
    rfa = None if states is None else aero.fit_model_rfa(condition.model, condition.aero, nodal=True)
    case = flexjax.cases.gust_encounter(coarse_trim, gradient_m=20.0, rfa=rfa, lateral=False)
    eom = condition.eom
    panel_wise = case.loads
    closed = panel_wise.for_integration(eom)
    assert any(getattr(p, "gust_sums", None) is not None for p in closed.parts)
    y = case.initial_state(eom)
    lags = panel_wise.initial_state(eom)
    key = jax.random.PRNGKey(0)
    eta = y.eta + 1e-3 * jax.random.normal(key, y.eta.shape)
    y = eqx.tree_at(lambda s: (s.eta, s.eta_dot, s.aero), y,
                    (eta, 1e-2 * jnp.ones_like(eta), None if lags is None else 1e-3 * jnp.ones_like(lags)),
                    is_leaf=lambda x: x is None)
    n = eom.shapes.shape[2]
    acc = (jnp.array([0.3, 0.0, -1.0]), jnp.array([0.0, 0.1, 0.0]), 0.5 * jnp.ones(n))
    t_gust = 2 * 20.0 / float(jnp.linalg.norm(y.V))
    for t in (0.05, 0.3 * t_gust + 0.05, 0.7 * t_gust + 0.05):
        (a, rate_a), (b, rate_b) = panel_wise.loads_and_rate(t, y, eom), closed.loads_and_rate(t, y, eom)
        fa = np.concatenate([a.force, a.moment, a.modal])
        fb = np.concatenate([b.force, b.moment, b.modal])
        np.testing.assert_allclose(fb, fa, rtol=0, atol=1e-10 * np.abs(fa).max())
        if lags is not None:
            np.testing.assert_allclose(b.added_mass, a.added_mass, rtol=0, atol=1e-12 * np.abs(a.added_mass).max())
            ra, rb = np.asarray(rate_a(acc)), np.asarray(rate_b(acc))
            np.testing.assert_allclose(rb, ra, rtol=0, atol=1e-10 * np.abs(ra).max())
        # The loads identity: generalised = rigid and modal projection of the nodal loads.
        nodal = panel_wise.nodal(t, y, eom, acc)
        g = flexjax.generalized_from_nodal(nodal, eom.rigid_modes, eom.shapes)
        total = np.concatenate([b.force, b.moment, b.modal])
        if b.added_mass is not None:
            total = total - np.asarray(b.added_mass) @ np.concatenate(acc)
        projected = np.concatenate([g.force, g.moment, g.modal])
        np.testing.assert_allclose(total, projected, rtol=0, atol=1e-9 * np.abs(projected).max())
