"""Inertially coupled equations of motion: the one vector field.

Lagrange's equations for quasi-coordinates ([R] eq. 1) with the kinetic
energy of theory §3 give, for the accelerations `a = (V_dot, Omega_dot,
eta_ddot)`, one symmetric positive-definite system (theory §5):

    [ m I     -sk(c)   S    ] [V_dot    ]   [ F - Omega x p_V - Omega x S etad                      ]
    [ sk(c)    J       H    ] [Omega_dot] = [ M - V x p_V - Omega x p_Om - J_dot Omega - S etad x V ]
    [ S'       H'      M_EE ] [eta_ddot ]   [ Q - K eta - B etad + dT/deta - H_dot' Omega           ]

with `c = c0 + S eta`, `J = J(eta)`, `H = H(eta)`, momenta
`p_V = m V + Omega x c + S etad`, `p_Om = J Omega + H etad + c x V` and
`dT/deta = S'(V x Omega) + 1/2 Omega'J1 Omega + (Omega'J2 Omega) eta + Omega'H1 etad`.
These are the force, moment and elastic equations ([R] eq. 30, 32, 45) with
every coupling term, for any origin and any modes; for free-free modes with
the origin at the c.g. (`c0 = S = H0 = 0`) they reduce to the paper's form.
Gravity enters as `m g_b`, `c x g_b` and `S' g_b` (potential energy, eq. 21).

The coupling options are Modules (`FullCoupling`, `NoCoupling`,
`PhysicalCoupling`) that assemble the mass matrix and right-hand side and own
the nodal inertia loads consistent with them (theory §9); the vector field
is the same function for all of them.

`[R]` is Reschke's paper and "theory §n" a section of `docs/theory.md`.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._forcing import AbstractLoads, GeneralizedLoads
from .._geometry import cross, skew
from .._kinematics import body_to_earth, quaternion_rate
from .._linalg import solve
from .._model._model import Model
from .._model._stations import Stations
from .._model._structure import mass_blocks, mass_matrix, rigid_body_modes
from .._state import State
from ._coupling import CouplingTensors, MassElements, coupling_tensors
from ._grid_mass import GridMass
from ._inertia import inertial_nodal_loads

STANDARD_GRAVITY = 9.80665  # [m/s^2]
CouplingName = str  # "full", "none" or "physical"; checked by get_coupling with a message


class EOMSystem(eqx.Module):
    """Everything the vector field needs, derived once from a `Model`.

    `tensors` (modal form), `elements` (physical form), `rigid_modes` and
    `shapes` (generalised forces from nodal loads, [R] eq. 27), the
    inverse generalised mass `M_EE_inv` (identity for mass-normalised modes),
    and for loads recovery the grid positions, `MgR = M_gg,i Phi_R,i` per grid,
    the inverse rigid-body mass matrix `M_RR_inv`, the model's monitoring
    `stations` (or `None`), and for a general grid mass matrix its
    `grid_mass` (theory §4b; `None` for mass elements only). For the
    divergence guard of a solve: `mode_reach` the largest grid translation
    per unit of each modal coordinate [m], and `size_m` the largest distance
    of a grid from the c.g. [m].
    """

    tensors: CouplingTensors
    elements: MassElements
    rigid_modes: Float[Array, "N 6 6"]
    shapes: Float[Array, "N 6 n"]
    M_EE_inv: Float[Array, "n n"]
    grid_position: Float[Array, "N 3"]
    MgR: Float[Array, "N 6 6"]
    M_RR_inv: Float[Array, "6 6"]
    mode_reach: Float[Array, " n"]
    size_m: Float[Array, ""]
    stations: Stations | None = None
    grid_mass: GridMass | None = None

    @classmethod
    def from_model(cls, model: Model) -> "EOMSystem":
        tensors = coupling_tensors(model)
        rigid = rigid_body_modes(model.structure)
        s = model.structure
        MgR = mass_blocks(s) @ rigid  # M_gg,i Phi_R,i per grid (the lumped elements' blocks)
        general = None
        if s.coupled_mass is not None:
            n = model.n_grids
            M_gg = mass_matrix(s)
            MgR = M_gg.reshape(n, 6, n, 6)[jnp.arange(n), :, jnp.arange(n), :] @ rigid
            general = GridMass.build(M_gg, s.position, model.modes.shapes)
        return cls(
            tensors,
            MassElements.from_model(model),
            rigid,
            model.modes.shapes,
            jnp.linalg.inv(tensors.M_EE),
            model.structure.position,
            MgR,
            jnp.linalg.inv(jnp.einsum("nki,nkj->ij", rigid, MgR)),
            jnp.max(jnp.linalg.norm(model.modes.shapes[:, :3, :], axis=1), axis=0, initial=0.0),
            jnp.max(jnp.linalg.norm(s.position - s.center_of_gravity[None, :], axis=1)),
            model.stations,
            general,
        )

    @property
    def n_modes(self) -> int:
        return self.shapes.shape[2]


def _as_system(model: Model | EOMSystem) -> EOMSystem:
    return model if isinstance(model, EOMSystem) else EOMSystem.from_model(model)


def _assemble(m, c, J, S, H, M_EE) -> Float[Array, "k k"]:
    eye = jnp.eye(3, dtype=J.dtype)
    top = jnp.concatenate([m * eye, -skew(c), S], axis=1)
    mid = jnp.concatenate([skew(c), J, H], axis=1)
    bottom = jnp.concatenate([S.T, H.T, M_EE], axis=1)
    return jnp.concatenate([top, mid, bottom], axis=0)


class AbstractCoupling(eqx.Module):
    """How the inertial terms are formed, and the loads consistent with them.

    `__call__(system, V, Omega, eta, eta_dot, g_b)` returns the generalised
    mass matrix `(6+n, 6+n)` and the right-hand side `(6+n,)` holding the
    velocity-dependent inertial terms and gravity (`g_b` [m/s^2], body axes);
    external loads and structural stiffness and damping are added by the
    vector field. `inertial_loads` gives the nodal inertia minus gravity
    loads `(N, 6)` of the same equations, named `loads_method` in files.
    """

    name: eqx.AbstractClassVar[str]
    loads_method: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def __call__(self, system: EOMSystem, V, Omega, eta, eta_dot, g_b):
        ...

    @abc.abstractmethod
    def angular_terms(self, system: EOMSystem, eta, eta_dot) -> tuple[Float[Array, "3 3"], Float[Array, "3"]]:
        """`(J [kg m^2], h [kg m^2/s])`, the inertia tensor about the origin
        and the relative angular momentum as this form sees them."""

    @abc.abstractmethod
    def inertial_loads(self, system: EOMSystem, state: State, accelerations, g_b) -> Float[Array, "N 6"]:
        """Nodal inertial minus gravity loads `(N, 6)` [N, N m] at `state`
        with `accelerations = (V_dot, Omega_dot, eta_ddot)` (theory §9)."""


def _coupled_loads(coupling, system, y, accelerations, g_b):
    if system.grid_mass is not None:
        # A grid mass matrix: M times the grid accelerations, completed to the
        # generalised inertia forces of these equations (theory §9).
        mass, rhs = coupling(system, y.V, y.Omega, y.eta, y.eta_dot, g_b)
        grid_acc = system.grid_mass.accelerations(y.V, y.Omega, y.eta, y.eta_dot, *accelerations, g_b)
        return system.grid_mass.consistent_loads(grid_acc, mass @ jnp.concatenate(accelerations) - rhs)
    return inertial_nodal_loads(system, y.V, y.Omega, y.eta, y.eta_dot, *accelerations, g_b, coupled=True)


class FullCoupling(AbstractCoupling):
    """All inertial coupling terms from the modal tensors (theory §4)."""

    name: ClassVar[str] = "full"
    loads_method: ClassVar[str] = "fsm"

    def angular_terms(self, system, eta, eta_dot):
        return system.tensors.inertia_tensor(eta), system.tensors.h_term(eta, eta_dot)

    def inertial_loads(self, system, state, accelerations, g_b):
        return _coupled_loads(self, system, state, accelerations, g_b)

    def __call__(self, system, V, Omega, eta, eta_dot, g_b):
        t = system.tensors
        c = t.c0 + t.S @ eta
        # One pass over J2 serves J, dJ/dt and the centrifugal term.
        J1_eff = t.J1 + jnp.einsum("jkab,b->jka", t.J2, eta)  # J1 + J2.eta
        J = t.J0 + J1_eff @ eta
        J_dot = (2 * J1_eff - t.J1) @ eta_dot
        H = t.h_matrix(eta)
        s_etad = t.S @ eta_dot
        p_V = t.mass * V + cross(Omega, c) + s_etad
        p_Om = J @ Omega + H @ eta_dot + cross(c, V)
        rhs_V = -cross(Omega, p_V) - cross(Omega, s_etad)
        rhs_Om = (
            -cross(V, p_V) - cross(Omega, p_Om) - J_dot @ Omega - cross(s_etad, V)
        )
        # dT/deta - H_dot' Omega: centrifugal (J1, J2), Coriolis (H1, twice, by
        # the antisymmetry of H1) and the c.g.-shift term S'(V x Omega).
        centrifugal = jnp.einsum("jka,j,k->a", J1_eff - t.J1 / 2, Omega, Omega)
        coriolis = 2 * jnp.einsum("j,jab,b->a", Omega, t.H1, eta_dot)
        rhs_eta = t.S.T @ cross(V, Omega) + centrifugal + coriolis
        gravity = jnp.concatenate([t.mass * g_b, cross(c, g_b), t.S.T @ g_b])
        rhs = jnp.concatenate([rhs_V, rhs_Om, rhs_eta]) + gravity
        return _assemble(t.mass, c, J, t.S, H, t.M_EE), rhs


class NoCoupling(AbstractCoupling):
    """Classic mean axes (Waszak-Schmidt, what most tools use): the rigid body
    of the undeformed aircraft (`c = c0`, `J = J0`) and a decoupled elastic
    equation (`S = 0`, `h = 0`, no Omega terms)."""

    name: ClassVar[str] = "none"
    loads_method: ClassVar[str] = "conventional"

    def angular_terms(self, system, eta, eta_dot):
        """`J0` and no relative angular momentum: the mean axes' inertia."""
        return system.tensors.J0, jnp.zeros(3)

    def inertial_loads(self, system, state, accelerations, g_b):
        y = state
        if system.grid_mass is not None:
            # The rigid-body accelerations of the undeformed shape plus Phi eta_ddot.
            zero = jnp.zeros_like(y.eta)
            acc = system.grid_mass.accelerations(y.V, y.Omega, zero, zero, *accelerations, g_b)
            return (system.grid_mass.M_gg @ acc.reshape(-1)).reshape(-1, 6)
        return inertial_nodal_loads(system, y.V, y.Omega, y.eta, y.eta_dot, *accelerations, g_b, coupled=False)

    def __call__(self, system, V, Omega, eta, eta_dot, g_b):
        t = system.tensors
        n = t.n_modes
        p_V = t.mass * V + cross(Omega, t.c0)
        p_Om = t.J0 @ Omega + cross(t.c0, V)
        rhs = jnp.concatenate([
            -cross(Omega, p_V) + t.mass * g_b,
            -cross(V, p_V) - cross(Omega, p_Om) + cross(t.c0, g_b),
            jnp.zeros(n, dtype=V.dtype),
        ])
        zeros = jnp.zeros((3, n), dtype=V.dtype)
        return _assemble(t.mass, t.c0, t.J0, zeros, zeros, t.M_EE), rhs


class PhysicalCoupling(AbstractCoupling):
    """The same equations by explicit sums over the mass elements, for
    validation: each element obeys Newton-Euler with inertial acceleration
    `a_i = d/dt v_i + Omega x v_i`, projected on the element's virtual
    displacements `G_i = [I, -sk(p_i), Psi_i]` (translation) and
    `[0, I, Phi_r,i]` (rotation)."""

    name: ClassVar[str] = "physical"
    loads_method: ClassVar[str] = "fsm"

    def angular_terms(self, system, eta, eta_dot):
        return system.tensors.inertia_tensor(eta), system.tensors.h_term(eta, eta_dot)

    def inertial_loads(self, system, state, accelerations, g_b):
        # The same equations as "full", so the same (coupled) loads.
        return _coupled_loads(self, system, state, accelerations, g_b)

    def __call__(self, system, V, Omega, eta, eta_dot, g_b):
        if system.grid_mass is not None:
            # A grid mass matrix has no elements to sum over: its tensors are
            # the definition (theory §4b), so this is the modal form.
            return FullCoupling()(system, V, Omega, eta, eta_dot, g_b)
        e = system.elements
        n = system.n_modes
        p = e.positions(eta)
        u = e.psi @ eta_dot
        Om = jnp.broadcast_to(Omega, p.shape)  # at every element
        v = V[None, :] + cross(Om, p) + u
        w = Om + e.phi_r @ eta_dot
        # Element acceleration with all generalised accelerations zero.
        a0 = cross(Om, u) + cross(Om, v)
        N = p.shape[0]
        eye = jnp.broadcast_to(jnp.eye(3, dtype=p.dtype), (N, 3, 3))
        G_t = jnp.concatenate([eye, -skew(p), e.psi], axis=2)  # (N, 3, 6+n)
        G_r = jnp.concatenate([jnp.zeros_like(eye), eye, e.phi_r], axis=2)
        mass = jnp.einsum("i,ika,ikb->ab", e.mass, G_t, G_t) + jnp.einsum(
            "ika,ikl,ilb->ab", G_r, e.inertia, G_r
        )
        # Local inertias are not rotated (theory §2): their gyroscopic moment
        # Omega x J_i w_i acts in the moment equation only.
        gyro = jnp.sum(cross(Om, jnp.einsum("ikl,il->ik", e.inertia, w)), axis=0)
        rhs = jnp.einsum("i,ika,ik->a", e.mass, G_t, g_b[None, :] - a0)
        rhs = rhs - jnp.concatenate([jnp.zeros(3), gyro, jnp.zeros(n)])
        return mass, rhs


COUPLINGS: dict[str, type[AbstractCoupling]] = {
    c.name: c for c in (FullCoupling, NoCoupling, PhysicalCoupling)
}


def get_coupling(coupling: CouplingName | AbstractCoupling) -> AbstractCoupling:
    """The coupling Module for a name: "full", "none" or "physical"."""
    if isinstance(coupling, AbstractCoupling):
        return coupling
    try:
        return COUPLINGS[coupling]()
    except (KeyError, TypeError):
        raise ValueError(
            f"coupling = {coupling!r}: must be one of {sorted(COUPLINGS)}"
        ) from None


def _solve_accelerations(coupling, system, V, Omega, eta, eta_dot, g_b, loads: GeneralizedLoads):
    mass, rhs = coupling(system, V, Omega, eta, eta_dot, g_b)
    t = system.tensors
    structural = t.K_EE @ eta + t.B_EE @ eta_dot
    r_rigid = rhs[:6] + jnp.concatenate([loads.force, loads.moment])
    r_elastic = rhs[6:] + loads.modal - structural
    if loads.added_mass is None:
        inverse = system.M_EE_inv
    else:
        mass, inverse = mass + loads.added_mass, loads.elastic_inverse
        if inverse is None:
            acc = solve(mass, jnp.concatenate([r_rigid, r_elastic]))
            return acc[:3], acc[3:6], acc[6:]
    # The elastic block of the generalised mass is M_EE in every form, constant (and so is that of
    # the unsteady added mass): eliminate it with its inverse, made once, and solve the 6x6 Schur
    # complement.
    C, D = mass[:6, 6:], mass[6:, :6]
    C_inv = C @ inverse
    schur = mass[:6, :6] - C_inv @ D
    a_rigid = solve(schur, r_rigid - C_inv @ r_elastic)
    a_elastic = inverse @ (r_elastic - D @ a_rigid)
    return a_rigid[:3], a_rigid[3:], a_elastic


def accelerations(
    model: Model | EOMSystem,
    V: Float[Array, "3"],
    Omega: Float[Array, "3"],
    eta: Float[Array, " n"],
    eta_dot: Float[Array, " n"],
    *,
    force: Float[Array, "3"] | None = None,
    moment: Float[Array, "3"] | None = None,
    modal_force: Float[Array, " n"] | None = None,
    coupling: CouplingName | AbstractCoupling = "full",
) -> tuple[Float[Array, "3"], Float[Array, "3"], Float[Array, " n"]]:
    """Accelerations `(V_dot [m/s^2], Omega_dot [rad/s^2], eta_ddot)` in body axes.

    `force` [N] and `moment` about the body-frame origin [N m] in body axes and
    the modal force `Q_E` are external loads; gravity is not included. Pass an
    `EOMSystem` instead of the `Model` to avoid rebuilding the tensors.
    """
    system = _as_system(model)
    n = system.n_modes
    dtype = jnp.result_type(float)
    loads = GeneralizedLoads(
        jnp.zeros(3, dtype) if force is None else jnp.asarray(force, dtype),
        jnp.zeros(3, dtype) if moment is None else jnp.asarray(moment, dtype),
        jnp.zeros(n, dtype) if modal_force is None else jnp.asarray(modal_force, dtype),
    )
    return eqx.filter_jit(_solve_accelerations)(
        get_coupling(coupling), system, jnp.asarray(V, dtype), jnp.asarray(Omega, dtype),
        jnp.asarray(eta, dtype), jnp.asarray(eta_dot, dtype), jnp.zeros(3, dtype), loads,
    )


class VectorFieldArgs(eqx.Module):
    """Arguments of `vector_field`: all arrays, so that one compilation serves
    every case of a model; `coupling` and the load model's structure are static."""

    system: EOMSystem
    coupling: AbstractCoupling
    loads: AbstractLoads
    gravity: Float[Array, ""]  # [m/s^2]; 0 for no gravity
    flight_control: eqx.Module | None = None  # an `AbstractFlightControl` (_flight_control.py), or None


def vector_field(t, y: State, args: VectorFieldArgs) -> State:
    """Time derivative of the `State` ([R] eq. 5, 30, 32, 45; theory §5)."""
    R = body_to_earth(y.quaternion)
    g_b = R.T @ jnp.stack([jnp.zeros_like(args.gravity), jnp.zeros_like(args.gravity), args.gravity])
    loads, aero_rate = args.loads.loads_and_rate(t, y, args.system)
    V_dot, Omega_dot, eta_ddot = _solve_accelerations(
        args.coupling, args.system, y.V, y.Omega, y.eta, y.eta_dot, g_b, loads
    )
    if args.flight_control is None:
        control = jax.tree_util.tree_map(jnp.zeros_like, y.control)
    else:  # the sensors see the accelerations just solved for
        control = args.flight_control.state_rate(t, y, args.system, (V_dot, Omega_dot, eta_ddot), g_b)
    return State(
        position=R @ y.V,
        quaternion=quaternion_rate(y.quaternion, y.Omega),
        V=V_dot,
        Omega=Omega_dot,
        eta=y.eta_dot,
        eta_dot=eta_ddot,
        aero=aero_rate((V_dot, Omega_dot, eta_ddot)),
        control=control,
    )


def invariants(system: EOMSystem, y: State, gravity: float | Float[Array, ""] = 0.0) -> dict:
    """Energy [J], inertial linear momentum [kg m/s] and inertial angular
    momentum about the c.g. [kg m^2/s] (earth axes) of a state (theory §5,
    "Invariants"). The energy includes strain energy and the gravity potential.
    """
    t = system.tensors
    V, Om, eta, etad = y.V, y.Omega, y.eta, y.eta_dot
    c = t.c0 + t.S @ eta
    J = t.inertia_tensor(eta)
    h = t.h_term(eta, etad)
    p_V = t.mass * V + cross(Om, c) + t.S @ etad
    p_Om = J @ Om + h + cross(c, V)
    kinetic = (
        0.5 * t.mass * V @ V + V @ cross(Om, c) + V @ (t.S @ etad)
        + 0.5 * Om @ J @ Om + Om @ h + 0.5 * etad @ t.M_EE @ etad
    )
    R = body_to_earth(y.quaternion)
    potential = 0.5 * eta @ t.K_EE @ eta - gravity * (t.mass * y.position[2] + (R @ c)[2])
    return {
        "energy": kinetic + potential,
        "kinetic_energy": kinetic,
        "linear_momentum": R @ p_V,
        "angular_momentum": R @ (p_Om - cross(c / t.mass, p_V)),
    }


