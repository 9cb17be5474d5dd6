"""Euler-Bernoulli 3D beam elements, for building stick models.

Local axes: `e1` from node a to node b; `e3` is the part of a reference vector
normal to `e1` (for a lifting surface: the surface normal, so that `EI_y`, about
`e2 = e3 x e1`, is out-of-plane bending); `e2` completes the right-handed set.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._geometry import cross


def beam_axes(
    a: Float[Array, "E 3"], b: Float[Array, "E 3"], reference: Float[Array, "E 3"]
) -> Float[Array, "E 3 3"]:
    """Rows `e1, e2, e3` of the local element axes in body axes."""
    e1 = b - a
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    e3 = reference - jnp.sum(reference * e1, axis=-1, keepdims=True) * e1
    e3 = e3 / jnp.linalg.norm(e3, axis=-1, keepdims=True)
    e2 = cross(e3, e1)
    return jnp.stack([e1, e2, e3], axis=-2)


def beam_stiffness_local(
    length: Float[Array, " E"],
    EA: Float[Array, " E"],
    EI_y: Float[Array, " E"],
    EI_z: Float[Array, " E"],
    GJ: Float[Array, " E"],
) -> Float[Array, "E 12 12"]:
    """Local 12x12 stiffness of uniform Euler-Bernoulli beams.

    `EA` [N], `EI_y`, `EI_z` [N m^2] (bending about local y: displacement along
    local z), `GJ` [N m^2]. DOFs per node: u v w rx ry rz (local).
    """
    L = length
    zeros = jnp.zeros(L.shape + (12, 12), dtype=L.dtype)

    def put(k, i, j, v):
        k = k.at[..., i, j].add(v)
        return k if i == j else k.at[..., j, i].add(v)

    k = zeros
    for i, j, sign in ((0, 0, 1), (6, 6, 1), (0, 6, -1)):
        k = put(k, i, j, sign * EA / L)
    for i, j, sign in ((3, 3, 1), (9, 9, 1), (3, 9, -1)):
        k = put(k, i, j, sign * GJ / L)
    # Bending in the local x-y plane (v, rz): rz = +dv/dx.
    # Bending in the local x-z plane (w, ry): ry = -dw/dx, hence the sign flips.
    for (v1, r1, v2, r2), EI, s in (((1, 5, 7, 11), EI_z, 1.0), ((2, 4, 8, 10), EI_y, -1.0)):
        c = EI / L**3
        entries = (
            (v1, v1, 12.0),
            (v1, r1, s * 6 * L),
            (v1, v2, -12.0),
            (v1, r2, s * 6 * L),
            (r1, r1, 4 * L**2),
            (r1, v2, -s * 6 * L),
            (r1, r2, 2 * L**2),
            (v2, v2, 12.0),
            (v2, r2, -s * 6 * L),
            (r2, r2, 4 * L**2),
        )
        for i, j, v in entries:
            k = put(k, i, j, c * v)
    return k


@eqx.filter_jit
def beam_stiffness(
    a: Float[Array, "E 3"],
    b: Float[Array, "E 3"],
    reference: Float[Array, "E 3"],
    EA: Float[Array, " E"],
    EI_y: Float[Array, " E"],
    EI_z: Float[Array, " E"],
    GJ: Float[Array, " E"],
) -> Float[Array, "E 12 12"]:
    """12x12 beam stiffness in body axes for elements from `a` to `b` [m]."""
    axes = beam_axes(a, b, reference)
    length = jnp.linalg.norm(b - a, axis=-1)
    k_local = beam_stiffness_local(length, EA, EI_y, EI_z, GJ)
    eye4 = jnp.eye(4, dtype=axes.dtype)
    t = jnp.einsum("pq,eij->epiqj", eye4, axes).reshape(-1, 12, 12)
    return jnp.einsum("eki,ekl,elj->eij", t, k_local, t)
