import jax.numpy as jnp
import numpy as np
from conftest import make_random_model

import flexjax


def test_mass_matrix_kinetic_energy_matches_element_sum():
    """M_gg (seed II.B) gives the kinetic energy of each element from its c.g.
    velocity d' - s x phi' ... written out independently."""
    model = make_random_model(3)
    s = model.structure
    rng = np.random.default_rng(0)
    u = rng.normal(size=(s.n_grids, 6))
    t_matrix = 0.5 * u.ravel() @ flexjax.mass_matrix(s) @ u.ravel()
    v_cg = u[:, :3] + np.cross(u[:, 3:], np.asarray(s.mass_offset))
    t_elements = 0.5 * np.sum(np.asarray(s.mass) * np.sum(v_cg**2, axis=1)) + 0.5 * np.einsum(
        "ni,nij,nj->", u[:, 3:], np.asarray(s.inertia), u[:, 3:]
    )
    np.testing.assert_allclose(t_matrix, t_elements, rtol=1e-13)


def test_combined_mass_elements_keep_mass_moments():
    rng = np.random.default_rng(1)
    grids = jnp.asarray(rng.normal(size=(3, 3)))
    index = jnp.array([0, 0, 1, 2, 2, 2])
    m = jnp.asarray(rng.uniform(1, 10, 6))
    cg = jnp.asarray(rng.normal(size=(6, 3)))
    a = rng.normal(size=(6, 3, 3))
    inertia = jnp.asarray(np.einsum("kij,klj->kil", a, a) + np.eye(3))
    mass, offset, j = flexjax.combine_mass_elements(grids, index, m, cg, inertia)
    for g in range(3):
        sel = np.asarray(index) == g
        np.testing.assert_allclose(mass[g], m[sel].sum(), rtol=1e-14)
        np.testing.assert_allclose(
            mass[g] * (grids[g] + offset[g]), (m[sel, None] * cg[sel]).sum(0), rtol=1e-13
        )
        # Second moment about the grid: combined == sum of parts.
        def about_grid(mm, c, jj):
            d = c - grids[g]
            return jj + mm * (d @ d * np.eye(3) - np.outer(d, d))
        parts = sum(about_grid(m[k], cg[k], inertia[k]) for k in np.flatnonzero(sel))
        np.testing.assert_allclose(
            about_grid(mass[g], grids[g] + offset[g], j[g]), parts, rtol=1e-12
        )


def test_rigid_body_modes_carry_no_strain_energy(transport):
    K = transport.K_gg()
    R = flexjax.rigid_body_modes(transport.structure).reshape(-1, 6)
    # Relative to the strain energy of unit nodal displacements.
    ratio = jnp.abs(R.T @ K @ R).max() / (jnp.abs(K).max() * transport.n_grids)
    assert ratio < 1e-12


def test_element_assembly_is_linear_in_scale(transport):
    k = transport.stiffness
    n = transport.n_grids
    rng = np.random.default_rng(2)
    p = jnp.asarray(rng.uniform(0.5, 2.0, k.n_elements))
    K = k.with_scale(p).matrix(n)
    expected = sum(p[e] * k.with_scale(jnp.eye(k.n_elements)[e]).matrix(n) for e in range(3))
    rest = k.with_scale(p.at[:3].set(0.0)).matrix(n)
    np.testing.assert_allclose(K, expected + rest, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-6 * jnp.abs(K).max())


def test_beam_element_static_tip_deflection():
    """Cantilever of beam elements under tip load: w = P L^3 / (3 EI), exact
    for Euler-Bernoulli elements; out-of-plane along local z."""
    n_el, L, EI, P = 5, 10.0, 2.0e6, 100.0
    x = np.linspace(0, L, n_el + 1)
    pos = np.stack([x, 0 * x, 0 * x], 1)
    ones = jnp.ones(n_el)
    mats = flexjax.beam_stiffness(
        jnp.asarray(pos[:-1]), jnp.asarray(pos[1:]), jnp.tile(jnp.array([0.0, 0, 1]), (n_el, 1)),
        1e9 * ones, EI * ones, 10 * EI * ones, 1e6 * ones,
    )
    k = flexjax.ElementStiffness(
        jnp.asarray(np.stack([np.arange(n_el), np.arange(1, n_el + 1)], 1)), mats, ones,
        jnp.zeros(n_el, dtype=int), ("beam",),
    ).matrix(n_el + 1)
    free = np.arange(6, 6 * (n_el + 1))
    f = np.zeros(6 * (n_el + 1))
    f[-4] = P  # tip T3
    u = np.linalg.solve(np.asarray(k)[np.ix_(free, free)], f[free])
    np.testing.assert_allclose(u[-4], P * L**3 / (3 * EI), rtol=1e-10)
    np.testing.assert_allclose(u[-2], -P * L**2 / (2 * EI), rtol=1e-10)  # R2 = -dw/dx
