"""Equations of motion against an independent autodiff-Lagrangian reference,
the rigid-body limit, and the modal/physical/uncoupled forms."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close, make_random_model

import flexjax


def quasi_coordinate_accelerations(kinetic, V, Om, eta, etad, F, M, Q, K_EE, B_EE):
    """Lagrange's equations for quasi-coordinates ([R] eq. 1) of the kinetic
    energy `kinetic(V, Om, eta, etad)`, differentiated by jax, with modal
    stiffness `K_EE` and damping `B_EE`; the accelerations (V_dot, Omega_dot,
    eta_ddot)."""

    def momenta(V, Om, eta, etad):
        return jax.grad(kinetic, argnums=(0, 1, 3))(V, Om, eta, etad)

    vel = jnp.concatenate([V, Om, etad])
    split = lambda x: (x[:3], x[3:6], x[6:])
    mom = lambda vel, eta: jnp.concatenate(momenta(*split(vel)[:2], eta, split(vel)[2]))
    mass = jax.jacfwd(mom)(vel, eta)
    p = mom(vel, eta)
    dp_deta = jax.jacfwd(mom, argnums=1)(vel, eta) @ etad  # d/dt at zero accelerations
    p_V, p_Om = p[:3], p[3:6]
    dT_deta = jax.grad(kinetic, argnums=2)(V, Om, eta, etad)
    rhs = jnp.concatenate([
        F - jnp.cross(Om, p_V),
        M - jnp.cross(V, p_V) - jnp.cross(Om, p_Om),
        Q + dT_deta - K_EE @ eta - B_EE @ etad,
    ]) - dp_deta
    acc = jnp.linalg.solve(mass, rhs)
    return acc[:3], acc[3:6], acc[6:]


@eqx.filter_jit
def lagrangian_accelerations(model, V, Om, eta, etad, F, M, Q):
    """The reference with the kinetic energy of every mass element written
    from the nodal data; structural stiffness and damping from the model's
    modal matrices. Jitted: the reference is evaluated at several states."""
    s, md = model.structure, model.modes
    r, off, m, Ji = s.position, s.mass_offset, s.mass, s.inertia
    phi_t, phi_r = md.shapes[:, :3], md.shapes[:, 3:]

    def kinetic(V, Om, eta, etad):
        p = r + phi_t @ eta + off + jnp.cross(phi_r @ eta, off)
        Om_i = jnp.broadcast_to(Om, p.shape)
        v = V[None, :] + jnp.cross(Om_i, p) + phi_t @ etad + jnp.cross(phi_r @ etad, off)
        w = Om_i + phi_r @ etad
        return 0.5 * jnp.sum(m * jnp.sum(v * v, 1)) + 0.5 * jnp.einsum("ni,nij,nj->", w, Ji, w)

    t = flexjax.coupling_tensors(model)
    return quasi_coordinate_accelerations(kinetic, V, Om, eta, etad, F, M, Q, t.K_EE, t.B_EE)


def perturbed(model, seed):
    """Modes that are no longer free-free, origin moved off the c.g."""
    rng = np.random.default_rng(seed)
    shapes = model.modes.shapes * (1 + 0.3 * rng.normal(size=model.modes.shapes.shape))
    s = model.structure.translated(jnp.asarray(rng.normal(size=3)))
    return flexjax.Model(s, flexjax.Modes(shapes, model.modes.frequency_hz, model.modes.damping_ratio),
                         model.stiffness)


def random_state(rng, n, scale=1.0):
    return (jnp.asarray(rng.normal(size=3)) * 60, jnp.asarray(rng.normal(size=3)) * 0.5,
            jnp.asarray(rng.normal(size=n)) * scale, jnp.asarray(rng.normal(size=n)) * scale)


@pytest.mark.parametrize("variant", ["transport", "transport_perturbed", "random", "random_perturbed", "random_shapes"])
def test_accelerations_match_autodiff_lagrangian(variant, coarse):
    base = {"transport": coarse, "random": make_random_model(21, n_grids=8, n_modes=5),
            "random_shapes": make_random_model(22, n_grids=6, n_modes=4, stiffness=False)}
    model = base[variant.removesuffix("_perturbed")]
    if variant.endswith("_perturbed"):
        model = perturbed(model, 3)
    system = flexjax.EOMSystem.from_model(model)
    rng = np.random.default_rng(4)
    scale = 20.0 if variant.startswith("transport") else 2.0
    for _ in range(3):
        V, Om, eta, etad = random_state(rng, model.n_modes, scale)
        F = jnp.asarray(rng.normal(size=3)) * 1e5
        M = jnp.asarray(rng.normal(size=3)) * 1e6
        Q = jnp.asarray(rng.normal(size=model.n_modes)) * 1e3
        ref = lagrangian_accelerations(model, V, Om, eta, etad, F, M, Q)
        for coupling in ("full", "physical"):
            got = flexjax.accelerations(system, V, Om, eta, etad, force=F, moment=M,
                                        modal_force=Q, coupling=coupling)
            for a, b in zip(got, ref):
                assert float(jnp.linalg.norm(a - b) / jnp.linalg.norm(b)) < 1e-12, coupling


def test_uncoupled_form_is_classic_mean_axes(transport):
    rng = np.random.default_rng(5)
    V, Om, eta, etad = random_state(rng, transport.n_modes, 20.0)
    M = jnp.asarray(rng.normal(size=3)) * 1e6
    Q = jnp.asarray(rng.normal(size=transport.n_modes)) * 1e3
    V_dot, Om_dot, eta_ddot = flexjax.accelerations(transport, V, Om, eta, etad, moment=M,
                                                    modal_force=Q, coupling="none")
    t = flexjax.coupling_tensors(transport)
    assert_close(V_dot, -jnp.cross(Om, V), 1e-12)
    assert_close(Om_dot, jnp.linalg.solve(t.J0, M - jnp.cross(Om, t.J0 @ Om)), 1e-12)
    assert_close(eta_ddot, Q - t.K_EE @ eta - t.B_EE @ etad, 1e-12)
    # ... and differs from the coupled form when the aircraft rotates and deforms.
    _, Om_full, eta_full = flexjax.accelerations(transport, V, Om, eta, etad, moment=M, modal_force=Q)
    assert float(jnp.linalg.norm(eta_full - eta_ddot) / jnp.linalg.norm(eta_ddot)) > 1e-4


def rigid(model):
    return flexjax.Model(model.structure, model.modes.truncated(0), model.stiffness, "rigid")


def test_rigid_limit_is_euler(transport):
    model = rigid(transport)
    J0 = flexjax.inertia_about_cg(model.structure)
    rng = np.random.default_rng(6)
    for coupling in ("full", "none", "physical"):
        V, Om = jnp.asarray(rng.normal(size=3)) * 50, jnp.asarray(rng.normal(size=3))
        F, M = jnp.asarray(rng.normal(size=3)) * 1e5, jnp.asarray(rng.normal(size=3)) * 1e6
        V_dot, Om_dot, eta_ddot = flexjax.accelerations(model, V, Om, jnp.zeros(0), jnp.zeros(0),
                                                        force=F, moment=M, coupling=coupling)
        assert eta_ddot.shape == (0,)
        assert_close(Om_dot, jnp.linalg.solve(J0, M - jnp.cross(Om, J0 @ Om)), 1e-12)
        assert_close(V_dot, F / model.structure.total_mass - jnp.cross(Om, V), 1e-12)


def one_body(inertia_diag):
    s = flexjax.Structure(jnp.array([1]), jnp.zeros((1, 3)), jnp.array([1000.0]), jnp.zeros((1, 3)),
                          jnp.diag(jnp.asarray(inertia_diag))[None])
    return flexjax.Model(s, flexjax.Modes(jnp.zeros((1, 6, 0)), jnp.zeros(0), jnp.zeros(0)), None, "body")


def test_torque_free_axisymmetric_precession():
    I1, I3 = 2000.0, 5000.0
    model = one_body([I1, I1, I3])
    w1, w3 = 0.2, 1.5
    case = flexjax.cases.FreeFlight([0.0, 0, 0], [w1, 0.0, w3], jnp.zeros(0), jnp.zeros(0), 10.0, gravity=False)
    r = flexjax.simulate(model, case, integrator=flexjax.Adaptive(rtol=1e-11, atol=1e-12))
    lam = (I3 - I1) * w3 / I1
    np.testing.assert_allclose(r.Omega[:, 0], w1 * jnp.cos(lam * r.t), atol=1e-8)
    np.testing.assert_allclose(r.Omega[:, 1], w1 * jnp.sin(lam * r.t), atol=1e-8)
    np.testing.assert_allclose(r.Omega[:, 2], w3, atol=1e-10)


def test_spin_about_intermediate_axis_is_unstable():
    model = one_body([1000.0, 2000.0, 3000.0])
    def spin(axis):
        omega = np.full(3, 1e-4)
        omega[axis] = 1.0
        case = flexjax.cases.FreeFlight([0.0, 0, 0], omega, jnp.zeros(0), jnp.zeros(0), 30.0, gravity=False)
        r = flexjax.simulate(model, case, integrator=flexjax.Adaptive(rtol=1e-10, atol=1e-12))
        others = np.delete(np.asarray(r.Omega), axis, axis=1)
        return np.abs(others).max()
    assert spin(1) > 0.3  # the perturbation grows by orders of magnitude (the tumble)
    assert spin(0) < 1e-3 and spin(2) < 1e-3


@pytest.fixture(scope="module")
def undamped():
    return flexjax.models.generic_transport(aero_mesh="coarse", damping_ratio=0.0, n_modes=8)


def tumbling_elastic_case(model, t_end=10.0):
    n = model.n_modes
    # Wing tips move about 1.5 m: large but linear-elastic.
    eta0 = jnp.zeros(n).at[0].set(150.0).at[1].set(-80.0).at[3].set(40.0)
    eta_dot0 = jnp.zeros(n).at[2].set(300.0).at[4].set(-200.0)
    return flexjax.cases.FreeFlight([240.0, 5.0, -3.0], [0.3, -0.3, 0.25], eta0, eta_dot0, t_end, gravity=False)


def invariant_histories(system, result):
    inv = jax.vmap(lambda y: flexjax.invariants(system, y))(result.states)
    return inv["energy"], inv["linear_momentum"], inv["angular_momentum"]


def max_rel_drift(x):
    x = np.asarray(x).reshape(len(x), -1)
    return np.max(np.linalg.norm(x - x[0], axis=1)) / np.linalg.norm(x[0])


@pytest.mark.slow
def test_free_flight_conserves_energy_and_momenta(undamped):
    system = flexjax.EOMSystem.from_model(undamped)
    case = tumbling_elastic_case(undamped)
    assert abs(float(jnp.linalg.norm(case.Omega0)) - 0.5) < 0.05
    r = flexjax.simulate(system, case, integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    energy, linear, angular = invariant_histories(system, r)
    assert max_rel_drift(energy) < 1e-9
    assert max_rel_drift(linear) < 1e-9
    assert max_rel_drift(angular) < 1e-9
    # The elastic motion is large enough to couple: J changes visibly and the
    # relative angular momentum h is a fair part of the total.
    assert float(jnp.abs(r.J - r.J[0][None]).max() / jnp.abs(r.J[0]).max()) > 5e-4
    h_ratio = jnp.linalg.norm(r.h, axis=1).max() / jnp.linalg.norm(r.J[0] @ r.Omega[0])
    assert float(h_ratio) > 1e-4, float(h_ratio)  # 5 orders above the tolerance


@pytest.mark.slow
def test_uncoupled_form_breaks_angular_momentum_conservation(undamped):
    system = flexjax.EOMSystem.from_model(undamped)
    case = tumbling_elastic_case(undamped)
    r = flexjax.simulate(system, case, coupling="none", integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    _, _, angular = invariant_histories(system, r)
    assert max_rel_drift(angular) > 1e-4
    # Without elastic motion the uncoupled form is exact: no drift.
    rigid_case = flexjax.cases.FreeFlight(case.V0, case.Omega0, jnp.zeros(undamped.n_modes),
                                          jnp.zeros(undamped.n_modes), 10.0, gravity=False)
    r0 = flexjax.simulate(system, rigid_case, coupling="none", integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    assert max_rel_drift(invariant_histories(system, r0)[2]) < 1e-9


def test_physical_trajectory_equals_full(coarse):
    model = coarse
    system = flexjax.EOMSystem.from_model(model)
    case = tumbling_elastic_case(model, t_end=2.0)
    full = flexjax.simulate(system, case, integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    physical = flexjax.simulate(system, case, coupling="physical", integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    for k in ("V", "Omega", "eta", "eta_dot", "quaternion", "position", "J", "h"):
        a, b = getattr(physical, k), getattr(full, k)
        assert float(jnp.abs(a - b).max() / jnp.abs(b).max()) < 1e-9, k


def test_gravity_free_fall_and_energy(undamped):
    """With gravity and no loads, the c.g. falls at g in earth axes whatever the
    attitude, and total energy (with the gravity potential) is constant."""
    model = undamped
    system = flexjax.EOMSystem.from_model(model)
    n = model.n_modes
    case = flexjax.cases.FreeFlight([200.0, 0, 0], [0.1, 0.2, -0.1], jnp.zeros(n).at[0].set(20.0),
                                    jnp.zeros(n), 3.0, euler0=[0.3, 0.1, 1.0])
    r = flexjax.simulate(system, case, integrator=flexjax.Adaptive(rtol=1e-12, atol=1e-12))
    inv = jax.vmap(lambda y: flexjax.invariants(system, y, flexjax.STANDARD_GRAVITY))(r.states)
    assert max_rel_drift(inv["energy"] - inv["energy"][0] + inv["kinetic_energy"][0]) < 1e-9
    p = inv["linear_momentum"] / model.structure.total_mass
    np.testing.assert_allclose(p[:, 2] - p[0, 2], flexjax.STANDARD_GRAVITY * r.t, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p[:, :2], np.broadcast_to(p[0, :2], p[:, :2].shape), rtol=1e-9, atol=1e-8)


def test_vector_field_traced_once_for_many_initial_conditions(coarse, monkeypatch):
    """Cases that differ only in their numbers reuse one compilation: the
    vector field (wrapped here to count its traces) is traced once."""
    import flexjax._dynamics._simulate as simulate_module

    counted = eqx.debug.assert_max_traces(flexjax.vector_field, max_traces=None)
    monkeypatch.setattr(simulate_module, "vector_field", counted)
    system = flexjax.EOMSystem.from_model(coarse)
    n = coarse.n_modes
    rng = np.random.default_rng(7)

    def case():
        return flexjax.cases.FreeFlight(rng.normal(size=3) * 100, rng.normal(size=3) * 0.3,
                                        rng.normal(size=n), rng.normal(size=n), float(rng.uniform(0.5, 1.0)),
                                        gravity=True, euler0=rng.normal(size=3) * 0.2)
    flexjax.simulate(system, case(), n_out=11)
    traces = eqx.debug.get_num_traces(counted)
    assert traces >= 1
    for _ in range(5):
        flexjax.simulate(system, case(), n_out=11)
    assert eqx.debug.get_num_traces(counted) == traces


def test_failed_solve_raises_with_time_and_reason(coarse):
    model, n = coarse, coarse.n_modes
    nan_after = flexjax.BodyLoads(lambda t, y: (jnp.where(t > 0.3, jnp.nan, 0.0) * jnp.ones(3), jnp.zeros(3)))
    case = flexjax.cases.FreeFlight([200.0, 0, 0], [0.0, 0, 0], jnp.zeros(n), jnp.zeros(n), 1.0,
                                    external=nan_after)
    with pytest.raises(flexjax.SimulationError, match=r"after t = 0\.[23] s .*maximum number of solver steps"):
        flexjax.simulate(model, case, t_out=jnp.linspace(0, 1, 11), integrator=flexjax.Adaptive(max_steps=500))
    ok = flexjax.cases.FreeFlight([200.0, 0, 0], [0.0, 0, 0], jnp.ones(n), jnp.zeros(n), 1.0)
    with pytest.raises(flexjax.SimulationError, match="maximum number of solver steps"):
        flexjax.simulate(model, ok, integrator=flexjax.Adaptive(max_steps=3))


def test_fixed_step_matches_adaptive(coarse):
    model, n = coarse, coarse.n_modes
    case = flexjax.cases.FreeFlight([200.0, 0, 0], [0.1, 0.2, 0.0], jnp.ones(n) * 5, jnp.zeros(n), 1.0)
    a = flexjax.simulate(model, case, integrator=flexjax.Adaptive(rtol=1e-10, atol=1e-10), n_out=11)
    b = flexjax.simulate(model, case, integrator=flexjax.FixedStep(2e-3), n_out=11)
    np.testing.assert_allclose(b.eta, a.eta, atol=1e-6 * float(jnp.abs(a.eta).max()))
    np.testing.assert_allclose(b.Omega, a.Omega, atol=1e-9)


def test_nodal_loads_enter_as_generalized_forces(transport):
    """A nodal force at one grid gives the rigid-body force and moment about
    the origin, and the modal force Phi' P."""
    system = flexjax.EOMSystem.from_model(transport)
    k = int(transport.structure.index_of(2012)[0])
    P = jnp.zeros((transport.n_grids, 6)).at[k, 2].set(-1e5).at[k, 4].set(2e4)
    g = flexjax.generalized_from_nodal(P, system.rigid_modes, system.shapes)
    r = transport.structure.position[k]
    np.testing.assert_allclose(g.force, P[k, :3])
    np.testing.assert_allclose(g.moment, jnp.cross(r, P[k, :3]) + P[k, 3:], rtol=1e-14)
    np.testing.assert_allclose(g.modal, transport.modes.shapes[k].T @ P[k], rtol=1e-14)


def test_result_saves_to_hdf5(coarse, tmp_path):
    import h5py
    n = coarse.n_modes
    case = flexjax.cases.FreeFlight([200.0, 0, 0], [0.1, 0, 0], jnp.ones(n), jnp.zeros(n), 0.5)
    run = flexjax.run_case(coarse, case, n_out=6, name="roll")
    r = run.result
    run.save(tmp_path / "out.h5")
    with h5py.File(tmp_path / "out.h5") as f:
        g = f["cases/roll"]
        assert g.attrs["coupling"] == "full" and g.attrs["loads_method"] == "fsm"
        np.testing.assert_array_equal(g["time"][()], r.t)
        np.testing.assert_array_equal(g["states/eta_ddot"][()], r.eta_ddot)
        np.testing.assert_array_equal(g["coupling/J"][()], r.J)
        assert g["states/euler"].shape == (6, 3)


def test_quaternion_and_euler_round_trip():
    rng = np.random.default_rng(8)
    for _ in range(5):
        e = jnp.asarray(rng.uniform([-3, -1.4, -3], [3, 1.4, 3]))
        q = flexjax.quaternion_from_euler(e)
        np.testing.assert_allclose(flexjax.euler_from_quaternion(q), e, atol=1e-12)
        R = flexjax.body_to_earth(q)
        phi, th, psi = e
        # T_be of seed eq. (6); body_to_earth is its transpose.
        Rx = jnp.array([[1, 0, 0], [0, jnp.cos(phi), jnp.sin(phi)], [0, -jnp.sin(phi), jnp.cos(phi)]])
        Ry = jnp.array([[jnp.cos(th), 0, -jnp.sin(th)], [0, 1, 0], [jnp.sin(th), 0, jnp.cos(th)]])
        Rz = jnp.array([[jnp.cos(psi), jnp.sin(psi), 0], [-jnp.sin(psi), jnp.cos(psi), 0], [0, 0, 1]])
        np.testing.assert_allclose(R, (Rx @ Ry @ Rz).T, atol=1e-12)
