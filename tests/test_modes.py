import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import make_random_model

import flexjax


def uniform_beam(n_el=60, L=20.0, EI=5.0e6, rho_A=30.0):
    """Free-free uniform beam along x with lumped masses; bending in x-z is the
    softest family (EI_z, EA, GJ much stiffer; small rotary inertia)."""
    x = np.linspace(0.0, L, n_el + 1)
    pos = np.stack([x, 0 * x, 0 * x], 1)
    dx = L / n_el
    mass = np.full(n_el + 1, rho_A * dx)
    mass[[0, -1]] *= 0.5
    inertia = np.einsum("n,ij->nij", mass, np.diag([1e-4, 1e-4, 1e-4]))
    s = flexjax.Structure(
        jnp.arange(n_el + 1), jnp.asarray(pos), jnp.asarray(mass),
        jnp.zeros((n_el + 1, 3)), jnp.asarray(inertia),
    )
    ones = jnp.ones(n_el)
    mats = flexjax.beam_stiffness(
        jnp.asarray(pos[:-1]), jnp.asarray(pos[1:]), jnp.tile(jnp.array([0.0, 0, 1]), (n_el, 1)),
        1e4 * EI * ones, EI * ones, 1e3 * EI * ones, 1e2 * EI * ones,
    )
    k = flexjax.ElementStiffness(
        jnp.asarray(np.stack([np.arange(n_el), np.arange(1, n_el + 1)], 1)), mats, ones,
        jnp.zeros(n_el, dtype=int), ("beam",),
    )
    return s, k, (L, EI, rho_A)


def test_free_free_uniform_beam_frequencies():
    s, k, (L, EI, rho_A) = uniform_beam()
    modes = flexjax.free_free_modes(s, k.matrix(s.n_grids), 3)
    beta_L = np.array([4.7300, 7.8532, 10.9956])
    expected_hz = beta_L**2 * np.sqrt(EI / (rho_A * L**4)) / (2 * np.pi)
    np.testing.assert_allclose(modes.frequency_hz, expected_hz, rtol=5e-3)
    # They are x-z bending modes.
    shapes = np.asarray(modes.shapes)
    assert np.all(np.abs(shapes[:, 2, :]).max(0) > 100 * np.abs(shapes[:, [0, 1], :]).max((0, 1)))


@pytest.mark.parametrize("which", ["transport", "random"])
def test_modes_are_free_free_and_mass_normalised(which, transport):
    model = transport if which == "transport" else flexjax.Model(
        flexjax.center_at_cg(make_random_model(5, n_grids=9, n_modes=6).structure),
        make_random_model(5, n_grids=9, n_modes=6).modes,
        make_random_model(5, n_grids=9, n_modes=6).stiffness,
    )
    residuals = flexjax.mean_axes_residuals(model)
    assert residuals["c0"] < 1e-10 and residuals["S"] < 1e-10 and residuals["H0"] < 1e-10
    t = flexjax.coupling_tensors(model)
    np.testing.assert_allclose(t.M_EE, np.eye(model.n_modes), atol=1e-12)
    phi = model.modes.shapes.reshape(-1, model.n_modes)
    M, K = flexjax.mass_matrix(model.structure), model.K_gg()
    omega2 = model.modes.omega**2
    # Eigen-residual relative to the stiffness forces of the mode.
    res = jnp.linalg.norm(K @ phi - M @ phi * omega2[None], axis=0) / jnp.linalg.norm(K @ phi, axis=0)
    assert float(res.max()) < 1e-9
    np.testing.assert_allclose(t.K_EE, np.diag(omega2), rtol=1e-9, atol=1e-9 * float(omega2.max()))
    R = flexjax.rigid_body_modes(model.structure).reshape(-1, 6)
    assert float(jnp.abs(R.T @ M @ phi).max()) < 1e-10 * float(jnp.abs(M).max())


def test_modes_rigid_subspace_is_deflated_not_picked():
    """However small the stiffness, the six rigid-body modes never appear among
    the elastic modes: they are removed exactly, not picked out of noise, so
    elastic frequencies far below any rigid-mode round-off scale exactly."""
    model = make_random_model(3, n_grids=8, n_modes=4)
    s, K = model.structure, model.K_gg()
    f1 = flexjax.free_free_modes(s, K, 4).frequency_hz
    f2 = flexjax.free_free_modes(s, 1e-16 * K, 4).frequency_hz
    np.testing.assert_allclose(f2, 1e-8 * f1, rtol=1e-10)


def test_the_sign_of_an_antisymmetric_shape_does_not_follow_round_off():
    """An antisymmetric mode of a symmetric aircraft has two largest entries
    of opposite sign (the wing tips); whichever round-off makes larger (it
    changes with XLA's thread count), the first of them decides the sign."""
    from flexjax._model._modes import _sign

    for tip in (1.0 + 1e-13, 1.0 - 1e-13):
        phi = jnp.array([[0.2, 0.0], [-tip, 3.0], [0.5, 0.0], [1.0, -2.0]])
        np.testing.assert_array_equal(_sign(phi), [-1.0, 1.0])


def test_modal_derivatives_match_finite_differences():
    # Frequencies separated by >= 19 %: central differences with h = 1e-4 then
    # have truncation error ~ (h / gap)^2 ~ 1e-7 and round-off ~ 1e-11.
    model = make_random_model(3, n_grids=8, n_modes=3)
    k = model.stiffness
    s = model.structure

    def solve(scale, mass):
        st = flexjax.Structure(s.grid_id, s.position, mass, s.mass_offset, s.inertia)
        return flexjax.free_free_modes(st, k.with_scale(scale).matrix(s.n_grids), 3)

    def observable(scale, mass):
        md = solve(scale, mass)
        # Sign-independent quantities of the shapes plus frequencies.
        return jnp.concatenate([md.frequency_hz, jnp.sum(md.shapes**2, axis=(0, 1)), md.shapes[2, :, 0]])

    p0 = k.scale
    m0 = s.mass
    dp = jnp.asarray(np.random.default_rng(0).normal(size=p0.shape))
    dm = jnp.asarray(np.random.default_rng(1).normal(size=m0.shape)) * m0 * 0.1
    _, jvp = jax.jvp(observable, (p0, m0), (dp, dm))
    h = 1e-4
    fd = (observable(p0 + h * dp, m0 + h * dm) - observable(p0 - h * dp, m0 - h * dm)) / (2 * h)
    np.testing.assert_allclose(jvp, fd, rtol=1e-5, atol=1e-8 * float(jnp.abs(fd).max()))
    # Reverse mode agrees with forward mode.
    g = jax.grad(lambda p: observable(p, m0)[0])(p0)
    np.testing.assert_allclose(g @ dp, jax.jvp(lambda p: observable(p, m0)[0], (p0,), (dp,))[1], rtol=1e-10)


def test_n_modes_out_of_range_is_an_error():
    s, k, _ = uniform_beam(n_el=4)
    with pytest.raises(ValueError, match="n_modes"):
        flexjax.free_free_modes(s, k.matrix(s.n_grids), 30)


def test_generic_transport_is_a_large_four_engine_transport(transport):
    s = transport.structure
    ids = np.asarray(s.grid_id)
    # The documented mass budget: fuselage 62 t, wings 2 x 15 t, engines
    # 4 x 6 t, HTP 4 t, VTP 2.5 t, payload 40 t and fuel 88 t.
    np.testing.assert_allclose(float(s.total_mass), 62e3 + 2 * 15e3 + 4 * 6e3 + 4e3 + 2.5e3 + 40e3 + 88e3, rtol=1e-12)
    np.testing.assert_allclose(s.center_of_gravity, 0.0, atol=1e-9)
    assert transport.n_modes >= 30
    # First symmetric wing bending: lowest mode with both wing tips moving
    # vertically in phase and dominating the shape.
    shapes = np.asarray(transport.modes.shapes)
    tip_r, tip_l = s.index_of([2012, 3012])
    wing = s.index_of(ids[(ids // 1000 == 2) | (ids // 1000 == 3)])
    sym = [
        a for a in range(transport.n_modes)
        if shapes[tip_r, 2, a] * shapes[tip_l, 2, a] > 0
        and wing[np.argmax(np.abs(shapes[wing, 2, a]))] in (tip_r, tip_l)
    ]
    assert 1.0 <= float(transport.modes.frequency_hz[sym[0]]) <= 1.5
    # Four engines with local inertia, forward of and below the wing, the outer
    # pair near 65 % semi-span.
    engines = s.index_of([4001, 4002, 4003, 4004])
    pos = np.asarray(s.position)
    semi_span = pos[tip_r, 1]
    np.testing.assert_allclose(np.abs(pos[engines, 1]) / semi_span, [0.35, 0.65, 0.35, 0.65], atol=0.02)
    pylon_roots = s.index_of([2004, 2008, 3004, 3008])
    assert np.all(pos[engines, 0] > pos[pylon_roots, 0] + 2.0)
    assert np.all(pos[engines, 2] > pos[pylon_roots, 2] + 1.0)
    assert np.all(np.linalg.eigvalsh(np.asarray(s.inertia[engines]))[:, 0] > 100.0)
    # Symmetric about the x-z plane.
    right = s.index_of(ids[(ids // 1000) == 2])
    left = s.index_of(ids[(ids // 1000) == 3])
    np.testing.assert_allclose(pos[left], pos[right] * np.array([1, -1, 1]), atol=1e-12)


def test_generic_transport_parameters_change_the_model():
    light = flexjax.models.generic_transport(fuel_mass_kg=10_000.0, n_modes=10)
    heavy = flexjax.models.generic_transport(n_modes=10)
    np.testing.assert_allclose(heavy.structure.total_mass - light.structure.total_mass, 78_000.0, rtol=1e-12)
    assert light.modes.frequency_hz[0] > heavy.modes.frequency_hz[0]
    stiff = flexjax.models.generic_transport(wing_stiffness_scale=2.0, n_modes=10)
    assert stiff.modes.frequency_hz[0] > heavy.modes.frequency_hz[0]


def condensed_reference_frequencies(K, M, n):
    """Dense reference: static condensation of the massless subspace of `M`
    (scipy), then `scipy.linalg.eigh` of the pencil; the six rigid-body zeros
    dropped."""
    import scipy.linalg

    w, U = scipy.linalg.eigh(M)
    heavy = w > 1e-12 * w.max()
    Ua, Ub = U[:, heavy], U[:, ~heavy]
    Kaa, Kab, Kbb = Ua.T @ K @ Ua, Ua.T @ K @ Ub, Ub.T @ K @ Ub
    Kc = Kaa - Kab @ scipy.linalg.solve(Kbb, Kab.T, assume_a="pos")
    lam = scipy.linalg.eigh(0.5 * (Kc + Kc.T), np.diag(w[heavy]), eigvals_only=True)
    return np.sqrt(lam[6:6 + n]) / (2 * np.pi)


def test_point_masses_without_inertia_and_massless_grids():
    """Real decks: CONM2 without inertia (rotations massless), a grid with no
    mass at all, an offset point mass (one massless rotation). The modes are
    those of the statically condensed problem, mass-normalised, no NaN."""
    s, k, _ = uniform_beam(n_el=12)
    n = s.n_grids
    mass = np.asarray(s.mass).copy()
    mass[5] = 0.0
    offset = np.zeros((n, 3))
    offset[8] = [0.0, 0.3, 0.1]
    st = flexjax.Structure(s.grid_id, s.position, jnp.asarray(mass), jnp.asarray(offset), jnp.zeros((n, 3, 3)))
    K = np.asarray(k.matrix(n))
    modes = flexjax.free_free_modes(st, jnp.asarray(K), 8)
    M = np.asarray(flexjax.mass_matrix(st))
    np.testing.assert_allclose(modes.frequency_hz, condensed_reference_frequencies(K, M, 8), rtol=1e-8)
    phi = np.asarray(modes.shapes).reshape(6 * n, 8)
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(8), atol=1e-10)
    omega2 = np.asarray(modes.omega) ** 2
    res = np.linalg.norm(K @ phi - M @ phi * omega2, axis=0) / np.linalg.norm(K @ phi, axis=0)
    assert res.max() < 1e-8
    flexjax.validate_model(flexjax.Model(st, modes, k))


def test_failed_eigen_solutions_name_the_grids():
    s, k, _ = uniform_beam(n_el=4)
    K = np.asarray(k.matrix(s.n_grids)).copy()
    K[6 * 2 + 4, :] = K[:, 6 * 2 + 4] = 0.0  # grid 2, R2 unconnected
    with pytest.raises(flexjax.ModelError, match="no stiffness at grid 2 R2"):
        flexjax.free_free_modes(s, jnp.asarray(K), 3)
    point = flexjax.Structure(s.grid_id, s.position, s.mass, s.mass_offset, jnp.zeros_like(s.inertia))
    # 5 point masses: 15 DOFs with mass, 9 elastic modes at most.
    with pytest.raises(flexjax.ModelError, match="only 15 DOFs with mass .* at most 9 elastic modes"):
        flexjax.free_free_modes(point, k.matrix(s.n_grids), 10)


def test_a_sparse_stiffness_gives_the_dense_methods_modes(transport):
    """`free_free_modes` of a `scipy.sparse` stiffness (shift-invert Lanczos,
    the rigid-body modes deflated as in the dense method) gives the dense
    method's modes on the transport, to the round-off of either solver."""
    n = transport.n_grids
    K = transport.stiffness.to_scipy(n)
    dense = flexjax.free_free_modes(transport.structure, transport.K_gg(), 20)
    sparse = flexjax.free_free_modes(transport.structure, K, 20)
    np.testing.assert_allclose(sparse.frequency_hz, dense.frequency_hz, rtol=1e-10)
    scale = np.abs(np.asarray(dense.shapes)).max()
    np.testing.assert_allclose(sparse.shapes, dense.shapes, rtol=0, atol=1e-8 * scale)
    phi = np.asarray(sparse.shapes).reshape(6 * n, 20)
    M = np.asarray(flexjax.mass_matrix(transport.structure))
    R = np.asarray(flexjax.rigid_body_modes(transport.structure)).reshape(6 * n, 6)
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(20), atol=1e-10)
    assert np.abs(R.T @ M @ phi).max() < 1e-10 * np.abs(R.T @ M @ R).max()


def test_a_sparse_stiffness_with_massless_dofs_and_a_mechanism():
    """Point masses without inertia and a massless grid (the sparse solver's
    massless DOFs have infinite eigenvalues, far from its shift): the
    statically condensed reference; a rigid roll without mass and an
    unconnected DOF are named."""
    import scipy.sparse

    s, k, _ = uniform_beam(n_el=12)
    n = s.n_grids
    mass = np.asarray(s.mass).copy()
    mass[5] = 0.0
    offset = np.zeros((n, 3))
    offset[8] = [0.0, 0.3, 0.1]  # else a roll about the beam has no mass
    st = flexjax.Structure(s.grid_id, s.position, jnp.asarray(mass), jnp.asarray(offset), jnp.zeros((n, 3, 3)))
    K = np.array(k.matrix(n))
    modes = flexjax.free_free_modes(st, scipy.sparse.csc_array(K), 8)
    M = np.asarray(flexjax.mass_matrix(st))
    np.testing.assert_allclose(modes.frequency_hz, condensed_reference_frequencies(K, M, 8), rtol=1e-8)
    phi = np.asarray(modes.shapes).reshape(6 * n, 8)
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(8), atol=1e-10)
    line = flexjax.Structure(s.grid_id, s.position, jnp.asarray(mass), s.mass_offset, jnp.zeros((n, 3, 3)))
    with pytest.raises(flexjax.ModelError, match="rigid motion has no mass"):
        flexjax.free_free_modes(line, scipy.sparse.csc_array(K), 3)
    K[6 * 2 + 4, :] = K[:, 6 * 2 + 4] = 0.0
    with pytest.raises(flexjax.ModelError, match="no stiffness at grid 2 R2"):
        flexjax.free_free_modes(st, scipy.sparse.csc_array(K), 3)


def test_each_stiffness_gives_the_assembled_generalised_stiffness(transport):
    """`modal(phi)` of the element, dense and sparse stiffness equals
    `phi' K_gg phi` of the assembled matrix; the sparse one differentiates
    in its entries as `d(phi_k' K phi_k) / dK_rc = phi_rk phi_ck`."""
    n = transport.n_grids
    K = np.asarray(transport.K_gg())
    phi = np.asarray(transport.modes.shapes).reshape(6 * n, -1)[:, :6]
    expected = phi.T @ K @ phi
    sparse = flexjax.SparseStiffness.from_scipy(transport.stiffness.to_scipy(n))
    for stiffness in (transport.stiffness, flexjax.DenseStiffness(jnp.asarray(K)), sparse):
        np.testing.assert_allclose(stiffness.modal(jnp.asarray(phi)), expected, rtol=0,
                                   atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(sparse.matrix(n), K, rtol=0, atol=1e-12 * np.abs(K).max())
    grad = jax.grad(lambda v: jnp.trace(eqx.tree_at(lambda s: s.values, sparse, v).modal(jnp.asarray(phi))))(
        sparse.values)
    rows, cols = np.asarray(sparse.rows), np.asarray(sparse.columns)
    np.testing.assert_allclose(grad, np.sum(phi[rows] * phi[cols], axis=1), rtol=1e-12, atol=1e-15)
