"""General grid mass matrices (theory §4b): the grid-mass route equals the
mass-element route on lumped masses, agrees with an autodiff Lagrangian of
`T = 1/2 u_dot' M u_dot` on a mass that couples grids, conserves energy and
momenta, and keeps the loads identities."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_eom import invariant_histories, max_rel_drift, quasi_coordinate_accelerations, random_state

import flexjax
from flexjax._geometry import skew


def as_grid_mass(model: flexjax.Model) -> flexjax.Model:
    """The same masses given as one grid mass matrix, no mass elements."""
    s = model.structure
    M = flexjax.mass_matrix(s)
    n = s.n_grids
    general = flexjax.Structure(s.grid_id, s.position, jnp.zeros(n), jnp.zeros((n, 3)), jnp.zeros((n, 3, 3)), M)
    return flexjax.Model(general, model.modes, model.stiffness, model.name, model.aero, model.stations,
                         model.control_setup)


def distributed_mass(model: flexjax.Model, fraction=0.4, kappa=0.15) -> flexjax.Model:
    """`fraction` of every beam's end masses moved to two mass points on the
    beam whose motion interpolates both end grids, along the beam axis `e`
    with other weights than across it, plus a rotation term
    (`kappa L (theta_a - theta_b) x e_z`): a mass that couples grids and
    translations of different directions and is exact for rigid-body motion
    (rigid rotations do not stretch the beam, and theta_a = theta_b), like a
    consistent mass matrix."""
    s = model.structure
    n = s.n_grids
    conn = np.asarray(model.stiffness.connectivity)
    pos = np.asarray(s.position)
    lumped = np.asarray(s.mass)
    M = np.zeros((6 * n, 6 * n))
    taken = np.zeros(n)
    for a, b in conn:
        m_e = fraction * 0.25 * (lumped[a] + lumped[b])
        taken[[a, b]] += m_e
        L = np.linalg.norm(pos[b] - pos[a])
        e = (pos[b] - pos[a]) / L
        d = -np.asarray(skew(jnp.array([0.0, 0.0, 1.0])))
        for xi in (1 / 3, 2 / 3):
            X = xi * np.eye(3) + (xi**2 - xi) * np.outer(e, e)  # axially xi^2, across xi
            N = np.zeros((3, 6 * n))
            N[:, 6 * a:6 * a + 3], N[:, 6 * b:6 * b + 3] = np.eye(3) - X, X
            N[:, 6 * a + 3:6 * a + 6], N[:, 6 * b + 3:6 * b + 6] = kappa * L * d, -kappa * L * d
            M += m_e * N.T @ N
    scale = 1 - taken / lumped
    structure = flexjax.Structure(s.grid_id, s.position, jnp.asarray(lumped * scale), s.mass_offset,
                                  s.inertia * jnp.asarray(scale)[:, None, None], jnp.asarray(M))
    structure = flexjax.center_at_cg(structure)
    modes = flexjax.free_free_modes(structure, model.K_gg(), model.n_modes)
    return flexjax.Model(structure, modes, model.stiffness, "distributed", model.aero, model.stations,
                         model.control_setup)


@eqx.filter_jit
def grid_lagrangian_accelerations(model, V, Om, eta, etad, F, M, Q):
    """Reference: the kinetic energy of theory §4b by explicit products with
    `M_gg` (no tensors): `Psi` by least squares from `M_tt Psi = (M Phi)_t`,
    `J(eta) = R(eta)' M R(eta)` with the rotations about `r + Psi eta`,
    `H(eta) = R0' M Phi + antisym(R1(eta)' M Phi)`, `c = c0 + S eta`;
    Lagrange's equations by autodiff."""
    s, md = model.structure, model.modes
    n_grids = s.n_grids
    Mg = flexjax.mass_matrix(s)
    phi = md.shapes.reshape(6 * n_grids, -1)
    t_rows = (6 * jnp.arange(n_grids)[:, None] + jnp.arange(3)[None]).reshape(-1)
    Psi = jnp.linalg.lstsq(Mg[t_rows][:, t_rows], (Mg @ phi)[t_rows], rcond=1e-12)[0].reshape(n_grids, 3, -1)
    eye = jnp.broadcast_to(jnp.eye(3), (n_grids, 3, 3))
    Tr = jnp.concatenate([eye, 0 * eye], axis=1).reshape(-1, 3)
    rot = lambda p: jnp.concatenate([-skew(p), eye], axis=1).reshape(-1, 3)
    R0 = rot(s.position)
    m = jnp.trace(Tr.T @ Mg @ Tr) / 3
    A = Tr.T @ Mg @ R0  # -sk(c0)
    c0 = jnp.array([A[1, 2], A[2, 0], A[0, 1]])
    S, M_EE = Tr.T @ Mg @ phi, phi.T @ Mg @ phi

    R1 = lambda v: rot(s.position + Psi @ v) - R0  # linear in v
    n = phi.shape[1]

    def kinetic(V, Om, eta, etad):
        R = R0 + R1(eta)
        # H(eta) = H0 + sum_a eta_a antisym_ab(R1_a' M Phi_b)
        X1 = R1(eta).T @ Mg @ phi
        X2 = jax.vmap(lambda e: R1(e).T @ (Mg @ (phi @ eta)), in_axes=1, out_axes=1)(jnp.eye(n))
        H = R0.T @ Mg @ phi + 0.5 * (X1 - X2)
        return (0.5 * m * V @ V + V @ jnp.cross(Om, c0 + S @ eta) + V @ (S @ etad) + 0.5 * Om @ (R.T @ Mg @ R) @ Om
                + Om @ H @ etad + 0.5 * etad @ M_EE @ etad)

    t = flexjax.coupling_tensors(model)
    return quasi_coordinate_accelerations(kinetic, V, Om, eta, etad, F, M, Q, t.K_EE, t.B_EE)


@pytest.fixture(scope="module")
def distributed(own_aircraft):
    return distributed_mass(own_aircraft)


def test_grid_mass_route_equals_mass_elements(own_aircraft):
    """Block-diagonal masses as a grid mass matrix: every tensor, the totals
    and the accelerations as by the mass elements, to 1e-12."""
    general = as_grid_mass(own_aircraft)
    a, b = flexjax.coupling_tensors(own_aircraft), flexjax.coupling_tensors(general)
    for name in ("mass", "c0", "S", "J0", "J1", "J2", "H0", "H1", "M_EE", "K_EE"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        scale = np.abs(x).max() if name not in ("c0", "S", "H0") else np.abs(np.asarray(a.J0)).max() ** 0.5
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12 * max(scale, 1.0), err_msg=name)
    np.testing.assert_allclose(general.structure.total_mass, own_aircraft.structure.total_mass, rtol=1e-14)
    J = np.asarray(flexjax.inertia_about_cg(own_aircraft.structure))
    np.testing.assert_allclose(flexjax.inertia_about_cg(general.structure), J, rtol=0, atol=1e-12 * np.abs(J).max())
    rng = np.random.default_rng(0)
    sa, sb = flexjax.EOMSystem.from_model(own_aircraft), flexjax.EOMSystem.from_model(general)
    V, Om, eta, etad = random_state(rng, own_aircraft.n_modes, 2.0)
    for coupling in ("full", "physical", "none"):
        x = flexjax.accelerations(sa, V, Om, eta, etad, coupling=coupling)
        y = flexjax.accelerations(sb, V, Om, eta, etad, coupling=coupling)
        for p, q in zip(x, y):
            np.testing.assert_allclose(q, p, rtol=1e-10, atol=1e-12 * float(jnp.abs(p).max()))


def test_coupled_mass_against_autodiff_lagrangian(distributed):
    model = distributed
    # The mass couples grids and, through them, translations of different directions.
    Mc = np.asarray(model.structure.coupled_mass).reshape(model.n_grids, 6, model.n_grids, 6)
    assert np.abs(Mc[0, :3, 1, :3] - np.trace(Mc[0, :3, 1, :3]) / 3 * np.eye(3)).max() > 1e-3 * np.abs(Mc).max()
    system = flexjax.EOMSystem.from_model(model)
    rng = np.random.default_rng(1)
    for _ in range(3):
        V, Om, eta, etad = random_state(rng, model.n_modes, 2.0)
        F, M = jnp.asarray(rng.normal(size=3)) * 1e4, jnp.asarray(rng.normal(size=3)) * 1e4
        Q = jnp.asarray(rng.normal(size=model.n_modes)) * 1e2
        ref = grid_lagrangian_accelerations(model, V, Om, eta, etad, F, M, Q)
        for coupling in ("full", "physical"):
            got = flexjax.accelerations(system, V, Om, eta, etad, force=F, moment=M, modal_force=Q, coupling=coupling)
            for a, b in zip(got, ref):
                assert float(jnp.linalg.norm(a - b) / jnp.linalg.norm(b)) < 1e-11, coupling


def test_coupled_mass_free_flight_conserves_energy_and_momenta(distributed):
    model = eqx.tree_at(lambda m: m.modes.damping_ratio, distributed, jnp.zeros(distributed.n_modes))
    system = flexjax.EOMSystem.from_model(model)
    n = model.n_modes
    case = flexjax.cases.FreeFlight([120.0, 3.0, -2.0], [0.4, -0.3, 0.5], jnp.zeros(n).at[0].set(2.0),
                                    jnp.zeros(n).at[1].set(5.0), 3.0, gravity=False)
    r = flexjax.simulate(system, case, integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    energy, linear, angular = invariant_histories(system, r)
    assert max_rel_drift(energy) < 1e-9 and max_rel_drift(linear) < 1e-9 and max_rel_drift(angular) < 1e-9


def test_coupled_mass_loads_identities_and_file(distributed, tmp_path):
    """Force summation with a grid mass matrix: `Phi_E' L = K eta + B etad`,
    `Phi_R' L = 0` under nodal loads and gravity; the model file keeps the
    matrix; a non-symmetric one is refused."""
    model = distributed
    system = flexjax.EOMSystem.from_model(model)
    rng = np.random.default_rng(2)
    nodal = jnp.asarray(rng.normal(size=(model.n_grids, 6))) * 1e3
    n = model.n_modes
    case = flexjax.cases.FreeFlight([100.0, 0.0, 0.0], [0.2, 0.1, -0.1], jnp.zeros(n), jnp.zeros(n), 1.0)
    forcing = flexjax.NodalLoads(lambda t, y: nodal * jnp.cos(3.0 * t))
    r = flexjax.simulate(system, case, forcing=forcing, integrator=flexjax.Adaptive(rtol=1e-10, atol=1e-10))
    ext = flexjax.loads.external_nodal_loads(forcing, system, r)
    L = flexjax.loads.nodal_loads(system, r, ext)
    res = flexjax.loads.residuals(system, r, L)
    assert float(res["elastic"].max()) < 1e-10 and float(res["rigid"].max()) < 1e-10
    flexjax.save_model(model, tmp_path / "m.h5")
    again = flexjax.load_model(tmp_path / "m.h5")
    np.testing.assert_array_equal(again.structure.coupled_mass, model.structure.coupled_mass)
    bad = model.structure.coupled_mass.at[3, 40].add(1.0)
    with pytest.raises(flexjax.ModelError, match=r"structure/coupled_mass\[3, 40\] .* must be symmetric"):
        flexjax.validate_model(eqx.tree_at(lambda m: m.structure.coupled_mass, model, bad))


def test_coupled_mass_trims_and_flies(distributed):
    trim = flexjax.trim(flexjax.FlightCondition(distributed, 0.4, 1000.0))
    assert trim.residual < 1e-8
    run = flexjax.run_case(flexjax.cases.roll_maneuver(trim, aileron_deg=10.0, duration=1.0), n_out=21)
    assert float(run.residual_elastic.max()) < 1e-8 and float(run.residual_rigid.max()) < 1e-8
    assert jax.numpy.isfinite(run.station_loads).all()
