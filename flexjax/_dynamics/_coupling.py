"""Inertial coupling tensors of the deformed aircraft (theory §4, [R] eq. 16, 33).

With the mass-element translation per unit modal coordinate
`Psi_i = Phi_t,i - sk(s_i) Phi_r,i` and `rbar_i = r_i + s_i`, the element
position in body axes is `p_i(eta) = rbar_i + Psi_i eta` and

    J(eta)        = sum_i m_i (p.p I - p p') + J_i = J0 + J1.eta + eta.J2.eta
    h(eta, etad)  = sum_i m_i p_i x Psi_i etad + J_i Phi_r,i etad
                  = H0 etad + (H1.eta) etad

The tensors are built once by `einsum` over the mass elements; the simulation
only contracts them with the modal coordinates. `form="physical"` evaluates the
same quantities by explicit sums over the mass elements, for validation.

Where the printed paper differs (theory §10): its h-term keeps `h5 = sum J_i Phi_r etad` but
drops `sum m_i rbar_i x dbar_i` (mean axes); only their sum `H0` vanishes for
free-free modes, so flexjax keeps both. Its eq. (59) expansion of
`sk(rbar + dbar)^2` misses cross terms of `s_i`; flexjax uses the exact form.
"""


import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._geometry import LEVI_CIVITA, cross, parallel_axis, skew
from .._model._model import Model
from .._model._structure import mass_matrix
from ._grid_mass import grid_mass_tensors

Form = str  # "modal" or "physical"; checked with a message


class MassElements(eqx.Module):
    """Mass-element kinematic data derived from a model (theory §2).

    `mass` [kg] `(N,)`, `rbar = r + s` [m] `(N, 3)`, `psi` [m] `(N, 3, n)`,
    `phi_r` [rad] `(N, 3, n)`, `inertia` [kg m^2] `(N, 3, 3)`, `offset = s`
    [m] `(N, 3)`.
    """

    mass: Float[Array, " N"]
    rbar: Float[Array, "N 3"]
    psi: Float[Array, "N 3 n"]
    phi_r: Float[Array, "N 3 n"]
    inertia: Float[Array, "N 3 3"]
    offset: Float[Array, "N 3"]

    @classmethod
    def from_model(cls, model: Model) -> "MassElements":
        s = model.structure
        phi_t = model.modes.shapes[:, :3, :]
        phi_r = model.modes.shapes[:, 3:, :]
        psi = phi_t - skew(s.mass_offset) @ phi_r
        return cls(s.mass, s.position + s.mass_offset, psi, phi_r, s.inertia, s.mass_offset)

    def positions(self, eta: Float[Array, " n"]) -> Float[Array, "N 3"]:
        """Deformed mass-element positions `p_i(eta)` [m]."""
        return self.rbar + self.psi @ eta


class CouplingTensors(eqx.Module):
    """Dense coupling tensors of one model (theory §4).

    Units: `mass` [kg]; `c0` [kg m]; `S` [kg m]; `J0`, `J1`, `J2` [kg m^2];
    `H0`, `H1` [kg m^2]; `M_EE` [kg m^2] per unit modal coordinate squared
    (identity for mass-normalised modes); `K_EE`, `B_EE` the generalised
    stiffness and damping ([R] eq. 44).

    Shapes: `c0 (3,)`, `S (3, n)`, `J0 (3, 3)`, `J1 (3, 3, n)`,
    `J2 (3, 3, n, n)` (symmetric in its last two axes), `H0 (3, n)`,
    `H1 (3, n, n)` (antisymmetric in its last two axes), `M_EE`, `K_EE`,
    `B_EE (n, n)`.
    """

    mass: Float[Array, ""]
    c0: Float[Array, "3"]
    S: Float[Array, "3 n"]
    J0: Float[Array, "3 3"]
    J1: Float[Array, "3 3 n"]
    J2: Float[Array, "3 3 n n"]
    H0: Float[Array, "3 n"]
    H1: Float[Array, "3 n n"]
    M_EE: Float[Array, "n n"]
    K_EE: Float[Array, "n n"]
    B_EE: Float[Array, "n n"]

    @property
    def n_modes(self) -> int:
        return self.S.shape[1]

    def center_of_gravity(self, eta: Float[Array, " n"]) -> Float[Array, "3"]:
        """c.g. of the deformed aircraft [m]: `(c0 + S eta) / m`."""
        return (self.c0 + self.S @ eta) / self.mass

    def inertia_tensor(self, eta: Float[Array, " n"]) -> Float[Array, "3 3"]:
        """`J(eta) = J0 + J1.eta + eta.J2.eta` about the origin [kg m^2]."""
        return self.J0 + self.J1 @ eta + jnp.einsum("jkab,a,b->jk", self.J2, eta, eta)

    def inertia_tensor_rate(
        self, eta: Float[Array, " n"], eta_dot: Float[Array, " n"]
    ) -> Float[Array, "3 3"]:
        """`dJ/dt = J1.etad + 2 eta.J2.etad` [kg m^2/s]."""
        return self.J1 @ eta_dot + 2 * jnp.einsum("jkab,a,b->jk", self.J2, eta, eta_dot)

    def h_matrix(self, eta: Float[Array, " n"]) -> Float[Array, "3 n"]:
        """`H(eta) = H0 + H1.eta`, so that `h = H(eta) etad` [kg m^2]."""
        return self.H0 + jnp.einsum("jab,a->jb", self.H1, eta)

    def h_term(
        self, eta: Float[Array, " n"], eta_dot: Float[Array, " n"]
    ) -> Float[Array, "3"]:
        """Relative angular momentum `h` about the origin [kg m^2/s] (eq. 33)."""
        return self.h_matrix(eta) @ eta_dot

    def h_term_rate(
        self,
        eta: Float[Array, " n"],
        eta_dot: Float[Array, " n"],
        eta_ddot: Float[Array, " n"],
    ) -> Float[Array, "3"]:
        """`dh/dt = H(eta) etadd`; the `H1(etad, etad)` term vanishes by
        antisymmetry [kg m^2/s^2]."""
        return self.h_matrix(eta) @ eta_ddot


@eqx.filter_jit
def coupling_tensors(model: Model) -> CouplingTensors:
    """Build the coupling tensors of `model` from its nodal data (theory §4).

    `K_EE = Phi' K_gg Phi` where the model has stiffness, else
    `diag(omega^2) diag(M_EE)` from the modal frequencies; the damping is
    `B_EE = 2 diag(zeta_i sqrt(M_ii K_ii))` ([R] eq. 44).
    """
    if model.structure.coupled_mass is not None:
        total, c0, S, J0, J1, J2, H0, H1, M_EE = grid_mass_tensors(
            mass_matrix(model.structure), model.structure.position, model.modes.shapes)
    else:
        total, c0, S, J0, J1, J2, H0, H1, M_EE = _element_tensors(MassElements.from_model(model))
    if model.stiffness is None:
        K_EE = jnp.diag(model.modes.omega**2 * jnp.diagonal(M_EE))
    else:
        K_EE = model.stiffness.modal(model.modes.shapes.reshape(6 * model.n_grids, model.n_modes))
    B_EE = jnp.diag(
        2 * model.modes.damping_ratio * jnp.sqrt(jnp.diagonal(M_EE) * jnp.diagonal(K_EE))
    )
    return CouplingTensors(total, c0, S, J0, J1, J2, H0, H1, M_EE, K_EE, B_EE)


def _element_tensors(e: MassElements):
    """The tensors of theory §4 by sums over the mass elements."""
    m, rbar, psi, phi_r, inertia = e.mass, e.rbar, e.psi, e.phi_r, e.inertia
    eye = jnp.eye(3, dtype=rbar.dtype)

    total = jnp.sum(m)
    c0 = m @ rbar
    S = jnp.einsum("i,ika->ka", m, psi)
    J0 = jnp.sum(parallel_axis(m, rbar) + inertia, axis=0)
    r_dot_psi = jnp.einsum("i,ik,ika->a", m, rbar, psi)
    r_psi = jnp.einsum("i,ij,ika->jka", m, rbar, psi)
    J1 = 2 * eye[:, :, None] * r_dot_psi[None, None, :] - r_psi - jnp.swapaxes(r_psi, 0, 1)
    psi_psi = jnp.einsum("i,ika,ikb->ab", m, psi, psi)
    psi_outer = jnp.einsum("i,ija,ikb->jkab", m, psi, psi)
    J2 = eye[:, :, None, None] * psi_psi[None, None] - 0.5 * (
        psi_outer + jnp.swapaxes(psi_outer, 2, 3)
    )
    H0 = jnp.einsum("i,ijk,ika->ja", m, skew(rbar), psi) + jnp.einsum(
        "ijk,ika->ja", inertia, phi_r
    )
    H1 = jnp.einsum("i,jkl,ika,ilb->jab", m, LEVI_CIVITA, psi, psi)
    M_EE = psi_psi + jnp.einsum("ika,ikl,ilb->ab", phi_r, inertia, phi_r)
    return total, c0, S, J0, J1, J2, H0, H1, M_EE


def _as_tensors(model: Model | CouplingTensors) -> CouplingTensors:
    return model if isinstance(model, CouplingTensors) else coupling_tensors(model)


def _physical(model: Model | CouplingTensors, form: Form) -> MassElements | None:
    if form == "modal":
        return None
    if form != "physical":
        raise ValueError(f"form = {form!r}: must be 'modal' or 'physical'")
    if not isinstance(model, Model):
        raise TypeError("form='physical' needs the Model (nodal data), not its tensors")
    return MassElements.from_model(model)


def inertia_tensor(
    model: Model | CouplingTensors, eta: Float[Array, " n"], form: Form = "modal"
) -> Float[Array, "3 3"]:
    """Inertia tensor `J(eta)` of the deformed aircraft about the body-frame
    origin [kg m^2] ([R] eq. 16).

    `form="modal"` contracts the coupling tensors (pass `CouplingTensors` to
    avoid rebuilding them); `form="physical"` sums over the mass elements.
    """
    e = _physical(model, form)
    if e is None:
        return _as_tensors(model).inertia_tensor(eta)
    p = e.positions(eta)
    return jnp.sum(parallel_axis(e.mass, p) + e.inertia, axis=0)


def inertia_tensor_rate(
    model: Model | CouplingTensors,
    eta: Float[Array, " n"],
    eta_dot: Float[Array, " n"],
    form: Form = "modal",
) -> Float[Array, "3 3"]:
    """Time derivative of `J(eta)` in the body frame [kg m^2/s]."""
    e = _physical(model, form)
    if e is None:
        return _as_tensors(model).inertia_tensor_rate(eta, eta_dot)
    p, v = e.positions(eta), e.psi @ eta_dot
    pv = jnp.einsum("i,ik,ik->", e.mass, p, v)
    outer = jnp.einsum("i,ij,ik->jk", e.mass, p, v)
    return 2 * pv * jnp.eye(3, dtype=p.dtype) - outer - outer.T


def h_term(
    model: Model | CouplingTensors,
    eta: Float[Array, " n"],
    eta_dot: Float[Array, " n"],
    form: Form = "modal",
) -> Float[Array, "3"]:
    """Angular momentum of the elastic motion about the origin, `h` [kg m^2/s]
    ([R] eq. 33, exact kinematics of theory §2)."""
    e = _physical(model, form)
    if e is None:
        return _as_tensors(model).h_term(eta, eta_dot)
    return _elastic_moment(e, e.positions(eta), eta_dot)


def h_term_rate(
    model: Model | CouplingTensors,
    eta: Float[Array, " n"],
    eta_dot: Float[Array, " n"],
    eta_ddot: Float[Array, " n"],
    form: Form = "modal",
) -> Float[Array, "3"]:
    """Body-frame time derivative of `h` [kg m^2/s^2]."""
    e = _physical(model, form)
    if e is None:
        return _as_tensors(model).h_term_rate(eta, eta_dot, eta_ddot)
    # d/dt (p x Psi etad) = Psi etad x Psi etad + p x Psi etadd; the first is zero.
    return _elastic_moment(e, e.positions(eta), eta_ddot)


def _elastic_moment(e: MassElements, p, rate) -> Float[Array, "3"]:
    """`sum_i m_i p_i x Psi_i rate + J_i Phi_r,i rate`."""
    v = e.psi @ rate
    return jnp.einsum("i,ij->j", e.mass, cross(p, v)) + jnp.einsum(
        "ijk,ika,a->j", e.inertia, e.phi_r, rate
    )


def mean_axes_residuals(model: Model) -> dict[str, float]:
    """Relative mean-axes residuals of the model's modes and origin.

    `c0` relative to `sum m |rbar|`, `S` to `sum m |Psi|`, `H0` to
    `sum m |rbar| |Psi| + |J Phi_r|` (largest over modes). All vanish for
    free-free modes with the origin at the c.g. (theory §4). For a grid mass
    matrix, `c0` relative to `m max|r|`, `S` to `sqrt(m M_aa)` and `H0` to
    `sqrt(|J0| M_aa)`.
    """
    t = coupling_tensors(model)
    if model.structure.coupled_mass is not None:
        m_aa = jnp.diagonal(t.M_EE)
        r_max = jnp.max(jnp.linalg.norm(model.structure.position, axis=1))
        return {
            "c0": float(jnp.linalg.norm(t.c0) / (t.mass * r_max)),
            "S": float(jnp.max(jnp.linalg.norm(t.S, axis=0) / jnp.sqrt(t.mass * m_aa))),
            "H0": float(jnp.max(jnp.linalg.norm(t.H0, axis=0) / jnp.sqrt(jnp.linalg.norm(t.J0, 2) * m_aa))),
        }
    e = MassElements.from_model(model)
    r_norm = jnp.linalg.norm(e.rbar, axis=1)
    psi_norm = jnp.linalg.norm(e.psi, axis=1)  # (N, n)
    jphi = jnp.linalg.norm(jnp.einsum("ijk,ika->ija", e.inertia, e.phi_r), axis=1)
    return {
        "c0": float(jnp.linalg.norm(t.c0) / (e.mass @ r_norm)),
        "S": float(jnp.max(jnp.linalg.norm(t.S, axis=0) / (e.mass @ psi_norm))),
        "H0": float(
            jnp.max(
                jnp.linalg.norm(t.H0, axis=0)
                / ((e.mass * r_norm) @ psi_norm + jnp.sum(jphi, axis=0))
            )
        ),
    }
