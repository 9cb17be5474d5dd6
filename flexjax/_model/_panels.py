"""Aerodynamic panel model: trapezoidal lifting surfaces meshed into panels.

Body axes (x forward, y starboard, z down), SI. Each panel has four corners in
panelaero's order (1 leading edge "left", 2 trailing edge left, 3 trailing
edge right, 4 leading edge right, where "left to right" is increasing y, or
increasing height for a vertical surface), a load point at 1/4 chord and a
control point at 3/4 chord on the mid-span line (vortex/doublet lattice), a
unit normal, area and chord.

Normals point "up" (-z) on horizontal surfaces and to port (-y) on a vertical
surface built bottom to top; a normalwash along the normal gives a force
along the normal.

Control surfaces are panel sets with a hinge axis. Sign convention: a
positive deflection is a positive rotation about the hinge axis; flexjax
orients hinge axes so that positive is trailing edge down on horizontal
surfaces (hinge axis with +y component) and trailing edge to port on the
vertical tail (hinge axis pointing down, +z).
"""

from dataclasses import dataclass, field

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int


@dataclass(frozen=True)
class ControlSurfaceSpec:
    """A control surface on a lifting surface: spanwise from `eta_start` to
    `eta_end` (fractions of the surface span) and aft of `hinge_chord`
    (fraction of the local chord). `axis`: the direction of the hinge axis
    if it is not the hinge line, e.g. `(0, 1, 0)` for an all-moving
    stabiliser (with `hinge_chord = 0`), which pivots about a lateral axis
    whatever its sweep."""

    name: str
    eta_start: float
    eta_end: float
    hinge_chord: float = 0.75
    axis: tuple | None = None


@dataclass(frozen=True)
class SurfaceSpec:
    """A trapezoidal lifting surface (like a Nastran CAERO1), body axes.

    `root_le`, `tip_le`: leading-edge points [m]; `root_chord`, `tip_chord`
    [m], streamwise (along -x). `n_span`, `n_chord`: panels. `controls`:
    control surfaces on it. `vertical`: a fin (normal along -y).
    """

    name: str
    root_le: tuple
    root_chord: float
    tip_le: tuple
    tip_chord: float
    n_span: int
    n_chord: int
    controls: tuple = field(default_factory=tuple)
    vertical: bool = False


class PanelGrid(eqx.Module):
    """Panels of all lifting surfaces, body axes.

    `corners (P, 4, 3)` [m], `load_point (P, 3)` 1/4 chord [m],
    `control_point (P, 3)` 3/4 chord [m], `normal (P, 3)`, `area (P,)` [m^2],
    `chord (P,)` [m], `surface (P,)` index into `surface_names`;
    control surfaces: `control_panels (C, P)` (1 on the surface's panels),
    `hinge_point (C, 3)` [m], `hinge_axis (C, 3)` unit, names `control_names`.
    """

    corners: Float[Array, "P 4 3"]
    load_point: Float[Array, "P 3"]
    control_point: Float[Array, "P 3"]
    normal: Float[Array, "P 3"]
    area: Float[Array, " P"]
    chord: Float[Array, " P"]
    surface: Int[Array, " P"]
    control_panels: Float[Array, "C P"]
    hinge_point: Float[Array, "C 3"]
    hinge_axis: Float[Array, "C 3"]
    surface_names: tuple[str, ...] = eqx.field(static=True)
    control_names: tuple[str, ...] = eqx.field(static=True)
    downwash: Float[Array, " P"] | None = None

    def __check_init__(self):
        if self.downwash is not None and self.downwash.shape != self.area.shape:
            raise ValueError(f"aero/panels/downwash has shape {self.downwash.shape}, expected {self.area.shape}: "
                             "one value [rad] per panel")

    @property
    def n_panels(self) -> int:
        return self.area.shape[0]

    @property
    def camber_twist(self) -> Float[Array, " P"]:
        """`downwash`, zeros for flat panels [rad]."""
        return jnp.zeros_like(self.area) if self.downwash is None else self.downwash

    @property
    def n_controls(self) -> int:
        return self.hinge_axis.shape[0]

    def translated(self, shift) -> "PanelGrid":
        shift = jnp.asarray(shift)[None]
        return eqx.tree_at(
            lambda g: (g.corners, g.load_point, g.control_point, g.hinge_point),
            self,
            (self.corners + shift[None], self.load_point + shift, self.control_point + shift,
             self.hinge_point + shift),
        )


def _mesh(spec: SurfaceSpec):
    """Corner points (n_span+1, n_chord+1, 3) ordered so that the spanwise
    index runs 'left to right' (increasing y, or upwards for a fin)."""
    s = np.linspace(0.0, 1.0, spec.n_span + 1)
    c = np.linspace(0.0, 1.0, spec.n_chord + 1)
    le = np.asarray(spec.root_le, float)[None] + s[:, None] * (
        np.asarray(spec.tip_le, float) - np.asarray(spec.root_le, float)
    )[None]
    chord = spec.root_chord + s * (spec.tip_chord - spec.root_chord)
    pts = le[:, None, :] + (c[None, :, None] * chord[:, None, None]) * np.array([-1.0, 0, 0])
    span_dir = np.asarray(spec.tip_le, float) - np.asarray(spec.root_le, float)
    flip = span_dir[2] > 0 if spec.vertical else span_dir[1] < 0
    eta = s
    if flip:
        pts, eta = pts[::-1], s[::-1]
    return pts, eta


def build_panels(specs: list[SurfaceSpec]) -> PanelGrid:
    """Mesh the surfaces into a `PanelGrid` (uniform spacing)."""
    corners, surf = [], []
    hinge_points, hinge_axes, control_names = [], [], []
    masks = []
    offset = 0
    for k, spec in enumerate(specs):
        pts, eta = _mesh(spec)
        ns, nc = spec.n_span, spec.n_chord
        quad = np.stack(
            [pts[:-1, :-1], pts[:-1, 1:], pts[1:, 1:], pts[1:, :-1]], axis=2
        ).reshape(ns * nc, 4, 3)  # corners 1 (LE left), 2 (TE left), 3 (TE right), 4 (LE right)
        eta_mid = np.repeat(0.5 * (eta[:-1] + eta[1:]), nc)
        x_mid = np.tile((np.arange(nc) + 0.5) / nc, ns)
        corners.append(quad)
        surf.append(np.full(ns * nc, k))
        for cs in spec.controls:
            on = (eta_mid >= cs.eta_start) & (eta_mid <= cs.eta_end) & (x_mid >= cs.hinge_chord)
            mask = np.zeros(sum(len(c) for c in corners))
            mask[offset + np.flatnonzero(on)] = 1.0
            masks.append(mask)
            # Hinge line at hinge_chord between the spanwise limits.
            span = np.asarray(spec.tip_le, float) - np.asarray(spec.root_le, float)
            le = lambda e: np.asarray(spec.root_le, float) + e * span
            ch = lambda e: spec.root_chord + e * (spec.tip_chord - spec.root_chord)
            a = le(cs.eta_start) - np.array([cs.hinge_chord * ch(cs.eta_start), 0, 0])
            b = le(cs.eta_end) - np.array([cs.hinge_chord * ch(cs.eta_end), 0, 0])
            axis = b - a if cs.axis is None else np.asarray(cs.axis, float)
            axis = axis / np.linalg.norm(axis)
            # Positive = trailing edge down (horizontal) or to port (fin).
            if (spec.vertical and axis[2] < 0) or (not spec.vertical and axis[1] < 0):
                axis = -axis
            hinge_points.append(0.5 * (a + b))
            hinge_axes.append(axis)
            control_names.append(cs.name)
        offset += ns * nc
    corners = np.concatenate(corners)
    n = corners.shape[0]
    masks = np.stack([np.pad(m, (0, n - m.size)) for m in masks]) if masks else np.zeros((0, n))
    return panels_from_corners(corners, np.concatenate(surf), tuple(s.name for s in specs), masks,
                               np.array(hinge_points).reshape(-1, 3), np.array(hinge_axes).reshape(-1, 3),
                               tuple(control_names))


def panels_from_corners(corners, surface, surface_names, control_panels, hinge_point, hinge_axis, control_names,
                        downwash=None) -> PanelGrid:
    """A `PanelGrid` from its quadrilaterals `corners (P, 4, 3)` [m] in the
    order of the module docs, with load points, control points, normals,
    areas and chords derived as the vortex lattice places them."""
    corners = np.asarray(corners, float)
    p1, p2, p3, p4 = (corners[:, i] for i in range(4))
    l_m = 0.5 * ((p2 - p1) + (p3 - p4))
    b_m = 0.5 * ((p4 - p1) + (p3 - p2))
    l1, b1 = p2 - p1, p4 - p1
    # panelaero's normal in its own axes (x aft, z up) is l1 x b1; the body
    # frame is that frame turned 180 deg about y, so the same formula holds.
    normal = np.cross(l1, b1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return PanelGrid(
        corners=jnp.asarray(corners),
        load_point=jnp.asarray(p1 + 0.25 * l_m + 0.5 * b1),
        control_point=jnp.asarray(p1 + 0.75 * l_m + 0.5 * b1),
        normal=jnp.asarray(normal),
        area=jnp.asarray(np.linalg.norm(np.cross(l_m, b_m), axis=1)),
        chord=jnp.asarray(np.linalg.norm(l_m, axis=1)),
        surface=jnp.asarray(np.asarray(surface, np.int64)),
        control_panels=jnp.asarray(np.asarray(control_panels, float).reshape(-1, corners.shape[0])),
        hinge_point=jnp.asarray(np.asarray(hinge_point, float).reshape(-1, 3)),
        hinge_axis=jnp.asarray(np.asarray(hinge_axis, float).reshape(-1, 3)),
        surface_names=tuple(surface_names),
        control_names=tuple(control_names),
        downwash=None if downwash is None else jnp.asarray(np.asarray(downwash, float)),
    )
