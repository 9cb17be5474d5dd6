import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import make_random_model

import flexjax


def models(transport):
    return {
        "transport": transport,
        "random_free_free_off_cg": make_random_model(11, n_grids=9, n_modes=5),
        "random_arbitrary_shapes": make_random_model(12, n_grids=6, n_modes=4, stiffness=False),
    }


def rel(a, b):
    return float(jnp.linalg.norm(a - b) / jnp.linalg.norm(b))


@pytest.mark.parametrize("name", ["transport", "random_free_free_off_cg", "random_arbitrary_shapes"])
def test_modal_equals_physical(name, transport):
    model = models(transport)[name]
    tensors = flexjax.coupling_tensors(model)
    rng = np.random.default_rng(0)
    scale = 30.0 if name == "transport" else 3.0
    for _ in range(3):
        eta, eta_dot, eta_ddot = (jnp.asarray(rng.normal(scale=scale, size=model.n_modes)) for _ in range(3))
        pairs = [
            (flexjax.inertia_tensor(tensors, eta), flexjax.inertia_tensor(model, eta, form="physical")),
            (flexjax.inertia_tensor_rate(tensors, eta, eta_dot),
             flexjax.inertia_tensor_rate(model, eta, eta_dot, form="physical")),
            (flexjax.h_term(tensors, eta, eta_dot), flexjax.h_term(model, eta, eta_dot, form="physical")),
            (flexjax.h_term_rate(tensors, eta, eta_dot, eta_ddot),
             flexjax.h_term_rate(model, eta, eta_dot, eta_ddot, form="physical")),
        ]
        for modal, physical in pairs:
            assert rel(modal, physical) < 1e-12
    # The Model form builds the tensors itself and agrees.
    np.testing.assert_allclose(flexjax.inertia_tensor(model, eta), pairs[0][1], rtol=1e-12)


@pytest.mark.parametrize("name", ["random_free_free_off_cg", "random_arbitrary_shapes"])
def test_rates_are_time_derivatives(name, transport):
    """dJ/dt and dh/dt equal autodiff time derivatives of the physical sums."""
    model = models(transport)[name]
    rng = np.random.default_rng(1)
    eta, eta_dot, eta_ddot = (jnp.asarray(rng.normal(size=model.n_modes)) for _ in range(3))
    _, dJ = jax.jvp(lambda e: flexjax.inertia_tensor(model, e, form="physical"), (eta,), (eta_dot,))
    assert rel(flexjax.inertia_tensor_rate(model, eta, eta_dot), dJ) < 1e-12
    _, dh = jax.jvp(
        lambda e, ed: flexjax.h_term(model, e, ed, form="physical"), (eta, eta_dot), (eta_dot, eta_ddot)
    )
    assert rel(flexjax.h_term_rate(model, eta, eta_dot, eta_ddot), dh) < 1e-12


@pytest.mark.parametrize("name", ["transport", "random_free_free_off_cg", "random_arbitrary_shapes"])
def test_kinetic_energy_from_tensors_equals_element_sum(name, transport):
    """T = 1/2 m V.V + V.(Om x c) + V.S etad + 1/2 Om'J Om + Om'h + 1/2 etad'M etad
    (theory §3) against the kinetic energy of every mass element."""
    model = models(transport)[name]
    t = flexjax.coupling_tensors(model)
    rng = np.random.default_rng(2)
    V, Om = jnp.asarray(rng.normal(size=3)) * 50, jnp.asarray(rng.normal(size=3))
    eta, eta_dot = (jnp.asarray(rng.normal(scale=5.0, size=model.n_modes)) for _ in range(2))
    s = model.structure
    phi_t, phi_r = model.modes.shapes[:, :3], model.modes.shapes[:, 3:]
    # Element c.g. in the deformed state, with the linearised rotation of the offset.
    p = s.position + phi_t @ eta + s.mass_offset + jnp.cross(phi_r @ eta, s.mass_offset)
    Om_i = jnp.broadcast_to(Om, p.shape)
    v = V[None] + jnp.cross(Om_i, p) + phi_t @ eta_dot + jnp.cross(phi_r @ eta_dot, s.mass_offset)
    w = Om_i + phi_r @ eta_dot
    T_elements = 0.5 * jnp.sum(s.mass * jnp.sum(v * v, 1)) + 0.5 * jnp.einsum("ni,nij,nj->", w, s.inertia, w)
    c = t.c0 + t.S @ eta
    T_tensors = (
        0.5 * t.mass * V @ V + V @ jnp.cross(Om, c) + V @ (t.S @ eta_dot)
        + 0.5 * Om @ t.inertia_tensor(eta) @ Om + Om @ t.h_term(eta, eta_dot)
        + 0.5 * eta_dot @ t.M_EE @ eta_dot
    )
    np.testing.assert_allclose(T_tensors, T_elements, rtol=1e-12)


def test_tensor_symmetries(transport):
    t = flexjax.coupling_tensors(transport)
    np.testing.assert_allclose(t.J2, jnp.swapaxes(t.J2, 2, 3), atol=1e-12 * float(jnp.abs(t.J2).max()))
    np.testing.assert_allclose(t.J2, jnp.swapaxes(t.J2, 0, 1), atol=1e-12 * float(jnp.abs(t.J2).max()))
    np.testing.assert_allclose(t.H1, -jnp.swapaxes(t.H1, 1, 2), atol=1e-12 * float(jnp.abs(t.H1).max()))
    np.testing.assert_allclose(
        t.J0, flexjax.inertia_about_cg(transport.structure), rtol=1e-12, atol=1e-12 * float(t.J0.max())
    )
    assert t.J2.shape == (3, 3, transport.n_modes, transport.n_modes)


def test_modes_only_model_uses_frequencies_for_stiffness():
    model = make_random_model(4, stiffness=False)
    t = flexjax.coupling_tensors(model)
    w = model.modes.omega
    m = jnp.diagonal(t.M_EE)
    np.testing.assert_allclose(jnp.diagonal(t.K_EE), w**2 * m, rtol=1e-14)
    np.testing.assert_allclose(jnp.diagonal(t.B_EE), 2 * model.modes.damping_ratio * w * m, rtol=1e-14)


def test_physical_form_needs_the_model(transport):
    t = flexjax.coupling_tensors(transport)
    eta = jnp.zeros(transport.n_modes)
    with pytest.raises(TypeError, match="physical"):
        flexjax.inertia_tensor(t, eta, form="physical")
    with pytest.raises(ValueError, match="form"):
        flexjax.inertia_tensor(transport, eta, form="grid")
