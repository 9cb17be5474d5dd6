"""A generic four-engine long-range transport, in the spirit of the example
aircraft of [R] (section V: a large four-engine passenger aircraft; [R] is
Reschke's paper, see docs/theory.md).

Stick model: fuselage, wings, horizontal (HTP) and vertical (VTP) tail as 3D
Euler-Bernoulli beams along their elastic axes with tapered EA/EI/GJ; one
combined CONM2-style mass element per grid (structure, systems, payload, fuel)
with chordwise offsets from the elastic axis; four engine+pylon masses with
local inertias on pylon beams forward of and below the wing, the outer pair at
65 % semi-span.
"""

import functools
import pathlib
import tomllib
from dataclasses import dataclass, field
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._design._parameters import MassItems
from .._forcing import SumOfLoads
from .._model._aero import AeroModel
from .._model._beam import beam_stiffness
from .._model._controls import ControlSetup
from .._model._model import Model, center_at_cg
from .._model._modes import free_free_modes
from .._model._panels import ControlSurfaceSpec, SurfaceSpec, build_panels
from .._model._spline import RigidSpline, rigid_spline
from .._model._stations import stations_from_cuts
from .._model._structure import ElementStiffness, Structure, combine_mass_elements
from ..aero._corrections import CoefficientCorrection
from ..cases._speeds import DesignSpeeds

# Layout chosen for balance and trim (docs/transport.md): the wing
# box 6 m forward of its fuselage grid (c.g. at 24 % MAC at MTOW, 29 %
# empty), its panels 1.5 m below the elastic axis (a low wing), 0.5 deg
# incidence, 3 deg washout to the tip, 3 % parabolic camber (C_m0 about
# -0.09, as a supercritical section); the fuselage mass tilted forward by
# _FUSELAGE_TILT, the cabin payload by +-_PAYLOAD_TILT for the forward and
# aft c.g. variants.
_WING_SHIFT_M = 6.0
_WING_DZ = 1.5
_INCIDENCE_DEG, _WASHOUT_DEG, _CAMBER = 0.5, 3.0, 0.03
_PAYLOAD_TILT = 0.3
_FUSELAGE_TILT = 0.5
_Z = np.array([0.0, 0.0, 1.0])
_Y = np.array([0.0, 1.0, 0.0])

# Grid ids and names of the generic transport that the jobs built on it use.
WING_ROOT_GRID = 1009  # fuselage grid carrying the wings
ENGINE_GRIDS = (4001, 4002, 4003, 4004)  # right inner, right outer, left inner, left outer
RIGHT_OUTER_ENGINE_GRID = 4002
RIGHT_WING_STATIONS = tuple(f"wing_right_{k:02d}" for k in range(12))  # root to tip
CONTROL_SETUP = ControlSetup(
    pitch=("elevator_right", "elevator_left"),
    roll={"aileron_inboard_right": -1.0, "aileron_outboard_right": -1.0,
          "aileron_inboard_left": 1.0, "aileron_outboard_left": 1.0},
    yaw=("rudder",),
    engine_grids=ENGINE_GRIDS,
    trim=("stabiliser_right", "stabiliser_left"),
    # A340-like travel: stabiliser 14 deg nose up (trailing edge up) to 2 deg
    # nose down, elevator 30 deg up / 15 deg down, ailerons and rudder +-25/30.
    limits_deg={"stabiliser_right": (-14.0, 2.0), "stabiliser_left": (-14.0, 2.0),
                "elevator_right": (-30.0, 15.0), "elevator_left": (-30.0, 15.0),
                "aileron_inboard_right": (-25.0, 25.0), "aileron_outboard_right": (-25.0, 25.0),
                "aileron_inboard_left": (-25.0, 25.0), "aileron_outboard_left": (-25.0, 25.0),
                "rudder": (-30.0, 30.0)},
)
# The campaign data of the class live in the transport's aircraft file
# (`generic_transport.toml`, docs/aircraft.md); these names read it.
# A340-300-like: V_MO/M_MO 330 kt / 0.86, V_D/M_D 365 kt / 0.93; landing
# weight 76 % of take-off, maximum operating altitude 41,000 ft; the clean
# maximum lift coefficient at low Mach for the low design speeds
# (flexjax.cases.low_speeds, CS 25.335(c), (d)): the panels do not stall.
_AIRCRAFT_FILE = tomllib.loads(pathlib.Path(__file__).with_name("generic_transport.toml").read_text())
# Mass cases: (fuel [kg], payload [kg]), of each mass case's mid loading.
MASS_CASES = {name: (float(v["mid"]["fuel_kg"]), float(v["mid"]["payload_kg"]))
              for name, v in _AIRCRAFT_FILE["mass_cases"].items()}
DESIGN_SPEEDS = DesignSpeeds(**_AIRCRAFT_FILE["design_speeds"])
TRANSPORT_CL_MAX = float(_AIRCRAFT_FILE["cl_max"])
WEIGHTS_KG = {k: float(v) for k, v in _AIRCRAFT_FILE["weights_kg"].items()}
MAX_OPERATING_ALTITUDE_M = float(_AIRCRAFT_FILE["max_operating_altitude_m"])


@dataclass
class _Builder:
    """Accumulates grids, mass items and beams; numpy only (preprocessing)."""

    ids: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    items: list = field(default_factory=list)  # per grid: [(m, cg, J), ...]
    structural: list = field(default_factory=list)  # (grid, m, cg, J, element) of surface structure
    sections: list = field(default_factory=list)  # (element, chord, out-of-plane EI) of surface beams
    beams: list = field(default_factory=list)  # (a, b, ref, EA, EIy, EIz, GJ, group)
    groups: list = field(default_factory=list)

    def grid(self, grid_id: int, position) -> int:
        self.ids.append(grid_id)
        self.positions.append(np.asarray(position, dtype=float))
        self.items.append([])
        return len(self.ids) - 1

    def mass(self, node: int, m: float, offset, inertia_diag, element: int | None = None) -> None:
        if m > 0:
            cg = self.positions[node] + np.asarray(offset, dtype=float)
            self.items[node].append((m, cg, np.diag(inertia_diag)))
            if element is not None:
                self.structural.append((node, m, cg, np.diag(inertia_diag), element))

    def beam(self, a, b, ref, EA, EIy, EIz, GJ, group: str) -> None:
        if group not in self.groups:
            self.groups.append(group)
        self.beams.append((a, b, ref, EA, EIy, EIz, GJ, self.groups.index(group)))

    def surface(self, root, nodes_y, xyz, chord, props, masses, ref, group, first_id):
        """A lifting surface: beam from `root` through stations `nodes_y`.

        `xyz(y)` elastic-axis point, `chord(y)` [m], `props(y)` (EA, EIy, EIz,
        GJ) at segment mid-points, `masses(y0, y1)` list of (mass, chordwise
        offset / chord, chordwise extent / chord) items of a segment; the
        first is the segment's structure (recorded in `structural`).
        """
        chain = [root]
        for k, y in enumerate(nodes_y):
            chain.append(self.grid(first_id + k, xyz(y)))
        ys = np.concatenate([[0.0], nodes_y])
        for k in range(len(ys) - 1):
            y0, y1 = ys[k], ys[k + 1]
            ym = 0.5 * (y0 + y1)
            self.beam(chain[k], chain[k + 1], ref, *props(ym), group)
            c, width = chord(ym), y1 - y0
            self.sections.append((len(self.beams) - 1, c, props(ym)[1]))
            for i, (m, dx, extent) in enumerate(masses(y0, y1)):
                # Half of each segment to each end grid; plate-like inertia.
                j = _plate_inertia(0.5 * m, extent * c, width, 0.12 * c)
                for node in (chain[k], chain[k + 1]):
                    self.mass(node, 0.5 * m, (-dx * c, 0.0, 0.0), j, len(self.beams) - 1 if i == 0 else None)
        return chain

    def build(self) -> tuple[Structure, ElementStiffness]:
        positions = np.stack(self.positions)
        index = np.array([g for g, items in enumerate(self.items) for _ in items])
        item = lambda k: np.stack([i[k] for items in self.items for i in items])
        mass, offset, inertia = combine_mass_elements(
            jnp.asarray(positions), jnp.asarray(index), *(jnp.asarray(item(k)) for k in range(3))
        )
        structure = Structure(
            jnp.asarray(self.ids, dtype=jnp.int64), jnp.asarray(positions), mass, offset, inertia
        )
        a = np.array([b[0] for b in self.beams])
        b = np.array([b[1] for b in self.beams])
        pos = np.stack(self.positions)
        cols = [jnp.asarray(np.array([bm[k] for bm in self.beams], dtype=float)) for k in range(3, 7)]
        matrices = beam_stiffness(
            jnp.asarray(pos[a]),
            jnp.asarray(pos[b]),
            jnp.asarray(np.stack([bm[2] for bm in self.beams])),
            *cols,
        )
        stiffness = ElementStiffness(
            jnp.asarray(np.stack([a, b], axis=1)),
            matrices,
            jnp.ones(len(self.beams)),
            jnp.asarray([bm[7] for bm in self.beams]),
            tuple(self.groups),
        )
        return structure, stiffness


class _Built(NamedTuple):
    model: Model
    items: MassItems
    sections: dict


def _plate_inertia(m, chord, width, thickness):
    """Diagonal inertia of a uniform plate, chord along x, span along y [kg m^2]."""
    jxx = m * (width**2 + thickness**2) / 12
    jyy = m * (chord**2 + thickness**2) / 12
    jzz = m * (chord**2 + width**2) / 12
    return (jxx, jyy, jzz)


def _taper(y, span, root, tip, power):
    """`root * (c(y)/c_root)^power` for a linear chord taper; stiffness laws."""
    ratio = 1.0 + (tip / root - 1.0) * y / span
    return ratio**power


# Panels (span x chord) of the wing per side, HTP per side, VTP and the
# fuselage plate. The plate is two default wing strips (2 x 30/22 m) or one
# coarse strip per side wide and lies in the wing's root plane, so that its
# trailing vortices are the wing's (a plate with trailing vortices of its
# own sheds them into the tail and makes the neutral point mesh-dependent).
# The fine mesh (1040 panels, for benchmarks) keeps the plate strip-aligned.
_MESHES = {"default": ((22, 8), (10, 6), (10, 6), (4, 8)), "coarse": ((11, 3), (4, 2), (4, 2), (2, 3)),
           "fine": ((33, 10), (14, 8), (12, 8), (6, 10))}


def _refined(nodes, fine: bool, start=None):
    """`nodes` with the mid-points of their intervals (from `start`) added."""
    nodes = np.asarray(nodes, float)
    if not fine:
        return nodes
    edges = nodes if start is None else np.concatenate([[start], nodes])
    mid = 0.5 * (edges[1:] + edges[:-1])
    both = np.sort(np.concatenate([nodes, mid]))
    return both[::-1] if nodes[0] > nodes[-1] else both


@functools.lru_cache(maxsize=8)
def _generic_transport(
    n_modes, fuel_mass_kg, payload_mass_kg, engine_mass_kg, damping_ratio,
    wing_stiffness_scale, aero_mesh, structure_mesh="default", cg="mid",
):
    b = _Builder()
    fine = {"default": False, "fine": True}[structure_mesh]
    # Aircraft frame for construction: origin at the nose, body axes; the model
    # is moved to its c.g. at the end.
    fus_x = _refined(-np.array([0, 4, 8, 12, 16, 20, 24, 27, 30, 33, 36, 40, 44, 48, 52, 55, 58, 61, 63.0]), fine)
    length, radius = 63.0, 2.82
    fus = [b.grid(1001 + k, (x, 0.0, 0.0)) for k, x in enumerate(fus_x)]
    i_wing, i_vtp, i_htp = (16, 30, 32) if fine else (8, 15, 16)  # fuselage grids carrying the surfaces

    # Fuselage: structure + systems 62 t (landing gear included), cabin payload.
    trib = np.gradient(-fus_x) * 1.0
    trib[[0, -1]] = [2.0, 1.0]
    # Systems, cockpit, galleys and the nose gear make the fuselage heavier in
    # front: a linear tilt of the distribution puts its c.g. about 2 m
    # forward of mid-length, so that the empty aircraft balances near 25 % MAC.
    shape = (0.6 + 0.4 * np.sin(np.pi * np.clip(-fus_x / length, 0.05, 0.95))) * (
        1 - _FUSELAGE_TILT * (-fus_x - length / 2) / (length / 2))
    structure_mass = 62_000.0 * trib * shape / np.sum(trib * shape)
    cabin_m = (7.0, 54.0)  # from the nose
    cabin = (-fus_x >= cabin_m[0]) & (-fus_x <= cabin_m[1])
    # Cabin loading: uniform, or tilted towards the front or the back (the
    # forward and aft c.g. variants of a mass case).
    tilt = {"mid": 0.0, "forward": 1.0, "aft": -1.0}[cg] * _PAYLOAD_TILT * (-fus_x - np.mean(cabin_m)) / (
        -0.5 * (cabin_m[1] - cabin_m[0]))
    payload = payload_mass_kg * trib * cabin * (1 + tilt) / np.sum(trib * cabin * (1 + tilt))
    for k, node in enumerate(fus):
        L = trib[k]
        b.mass(node, structure_mass[k], (0, 0, 0),
               (structure_mass[k] * radius**2,) + (structure_mass[k] * (radius**2 / 2 + L**2 / 12),) * 2)
        b.mass(node, payload[k], (0, 0, 0.4),
               (payload[k] * radius**2 / 2,) + (payload[k] * (radius**2 / 4 + L**2 / 12),) * 2)
    center_fuel = 0.2 * fuel_mass_kg
    b.mass(fus[i_wing], center_fuel, (-1.0 + _WING_SHIFT_M, 0, 0.8),
           (center_fuel * 4.0, center_fuel * 3.0, center_fuel * 6.0))
    for k in range(len(fus) - 1):
        x = -0.5 * (fus_x[k] + fus_x[k + 1])
        f = 0.3 + 0.7 * np.sin(np.pi * np.clip(x / length, 0.05, 0.95))
        b.beam(fus[k], fus[k + 1], _Z, 6.0e10 * f, 3.0e10 * f, 4.0e10 * f, 2.0e10 * f, "fuselage")

    # Wings: elastic axis swept 29 deg, dihedral 6 deg, semi-span 30 m.
    span, sweep, dihedral = 30.0, np.radians(29.0), np.radians(6.0)
    c_root, c_tip = 10.5, 2.6
    x_root = fus_x[i_wing] + _WING_SHIFT_M  # the wing box forward of its fuselage grid by _WING_SHIFT_M
    y_nodes = _refined([3.0, 5.5, 8.0, 10.5, 13.0, 15.5, 17.5, 19.5, 22.0, 24.5, 27.0, 30.0], fine, 0.0)
    # Spanwise mass laws, normalised over the segments so totals are exact.
    ys = np.concatenate([[0.0], y_nodes])
    ym, dy = 0.5 * (ys[1:] + ys[:-1]), np.diff(ys)
    c_rel = 1 + (c_tip / c_root - 1) * ym / span
    structure_seg = 15_000.0 * c_rel**1.5 * dy / np.sum(c_rel**1.5 * dy)  # per side
    fuel_law = c_rel**2 * dy * (ym <= 0.85 * span)
    fuel_seg = 0.4 * fuel_mass_kg * fuel_law / np.sum(fuel_law)  # per side
    s = wing_stiffness_scale

    def wing_props(y):
        t = lambda p: _taper(y, span, c_root, c_tip, p)
        return 2.0e10 * t(2.0), s * 7.0e9 * t(3.5), 8.0e10 * t(3.0), s * 6.0e9 * t(3.5)

    def wing_masses(y0, y1):
        k = int(np.argmin(np.abs(ys[:-1] - y0)))
        # (mass, c.g. aft of elastic axis / chord, chordwise extent / chord)
        return [(structure_seg[k], 0.05, 1.0), (fuel_seg[k], 0.02, 0.5)]

    chord = lambda y: c_root + (c_tip - c_root) * y / span
    wings = {}
    for side, sign, first_id in (("right", 1.0, 2001), ("left", -1.0, 3001)):
        xyz = lambda y, sign=sign: (x_root - y * np.tan(sweep), sign * y, -y * np.tan(dihedral))
        wings[side] = b.surface(
            fus[i_wing], y_nodes, xyz, chord, wing_props, wing_masses, _Z, f"wing_{side}", first_id
        )

    # Engines on pylons, forward of and below the wing; inner 35 %, outer 65 %.
    engines = (("inner", 10.5, (4.2, 0.0, 1.9)), ("outer", 19.5, (3.6, 0.0, 1.6)))
    engine_id = 4001
    for side in ("right", "left"):
        for label, y, offset in engines:
            wing_node = wings[side][1 + int(np.argmin(np.abs(y_nodes - y)))]
            node = b.grid(engine_id, b.positions[wing_node] + np.asarray(offset))
            engine_id += 1
            m = engine_mass_kg
            b.mass(node, m, (0.3, 0, 0), (0.12 * m, 0.45 * m, 0.45 * m))
            b.beam(wing_node, node, _Y, 5.0e9, 2.0e8, 3.0e8, 1.5e8, f"pylon_{side}_{label}")

    # Horizontal tail: semi-span 9.5 m, 4 t, sweep 35 deg, dihedral 6 deg.
    h_span, h_root, h_tip = 9.5, 5.2, 1.8

    def htp_props(y):
        t = lambda p: _taper(y, h_span, h_root, h_tip, p)
        return 5.0e9 * t(2.0), 1.5e9 * t(3.5), 1.0e10 * t(3.0), 1.0e9 * t(3.5)

    htp_masses = lambda y0, y1: [(2000.0 * (y1 - y0) / h_span, 0.05, 1.0)]
    for side, sign, first_id in (("right", 1.0, 5001), ("left", -1.0, 6001)):
        xyz = lambda y, sign=sign: (fus_x[i_htp] - y * np.tan(np.radians(35)), sign * y, -y * np.tan(np.radians(6)))
        b.surface(
            fus[i_htp], _refined([2.5, 5.0, 7.5, 9.5], fine, 0.0), xyz,
            lambda y: h_root + (h_tip - h_root) * y / h_span, htp_props, htp_masses, _Z,
            f"htp_{side}", first_id,
        )

    # Vertical tail: height 10 m above the fuselage axis, 2.5 t, sweep 40 deg.
    v_span, v_root, v_tip = 10.0, 7.0, 2.6

    def vtp_props(z):
        t = lambda p: _taper(z, v_span, v_root, v_tip, p)
        return 5.0e9 * t(2.0), 2.0e9 * t(3.5), 1.2e10 * t(3.0), 1.2e9 * t(3.5)

    vtp_masses = lambda z0, z1: [(2500.0 * (z1 - z0) / v_span, 0.05, 1.0)]
    b.surface(
        fus[i_vtp], _refined([2.8, 5.2, 7.6, 10.0], fine, 0.0),
        lambda z: (fus_x[i_vtp] - z * np.tan(np.radians(40)), 0.0, -z),
        lambda z: v_root + (v_tip - v_root) * z / v_span, vtp_props, vtp_masses, _Y, "vtp", 7001,
    )

    structure, stiffness = b.build()
    centered = center_at_cg(structure)
    shift = centered.position[0] - structure.position[0]
    K_gg = stiffness.matrix(centered.n_grids)
    modes = free_free_modes(centered, K_gg, n_modes, damping_ratio=damping_ratio)

    # Lifting surfaces around the elastic axes (at 40 % chord), same frame.
    (ws, wc), (hs, hc), (vs, vc), (fs, fc) = _MESHES[aero_mesh]
    ea = 0.4
    # A low wing: the wing's panels 1.5 m below its elastic axis (the box
    # under the fuselage), so that its wake passes below the HTP.
    wing_le = lambda y, sign: (x_root - y * np.tan(sweep) + ea * chord(y), sign * y, _WING_DZ - y * np.tan(dihedral))
    h_sweep, h_dih = np.radians(35), np.radians(6)
    h_chord = lambda y: h_root + (h_tip - h_root) * y / h_span
    htp_le = lambda y, sign: (fus_x[i_htp] - y * np.tan(h_sweep) + ea * h_chord(y), sign * y, -y * np.tan(h_dih))
    v_chord = lambda z: v_root + (v_tip - v_root) * z / v_span
    vtp_le = lambda z: (fus_x[i_vtp] - z * np.tan(np.radians(40)) + ea * v_chord(z), 0.0, -z)
    specs = []
    for side, sign in (("right", 1.0), ("left", -1.0)):
        specs.append(SurfaceSpec(
            f"wing_{side}", wing_le(0.0, sign), chord(0.0), wing_le(span, sign), chord(span), ws, wc,
            (ControlSurfaceSpec(f"aileron_inboard_{side}", 0.60, 0.76, 0.75),
             ControlSurfaceSpec(f"aileron_outboard_{side}", 0.78, 0.97, 0.75)),
        ))
    for side, sign in (("right", 1.0), ("left", -1.0)):
        specs.append(SurfaceSpec(
            f"htp_{side}", htp_le(0.0, sign), h_chord(0.0), htp_le(h_span, sign), h_chord(h_span), hs, hc,
            (ControlSurfaceSpec(f"elevator_{side}", 0.05, 0.95, 0.70),
             ControlSurfaceSpec(f"stabiliser_{side}", 0.0, 1.0, 0.0, axis=(0.0, 1.0, 0.0))),
        ))
    specs.append(SurfaceSpec(
        "vtp", vtp_le(2.8), v_chord(2.8), vtp_le(v_span), v_chord(v_span), vs, vc,
        (ControlSurfaceSpec("rudder", 0.05, 0.95, 0.70),), vertical=True,
    ))
    # The fuselage as a flat plate from 3 m behind the nose to the wing's
    # root leading edge, 5.45 m wide (the fuselage 5.64 m), in the wing's
    # root plane: by slender-body theory its lift per angle of attack is that
    # of the nose, pi/2 (2 r)^2 q, the destabilising fuselage moment.
    x_le_root = wing_le(0.0, 1.0)[0]
    half = 2 * span / 22
    specs.append(SurfaceSpec("fuselage", (-3.0, -half, _WING_DZ), -3.0 - x_le_root, (-3.0, half, _WING_DZ),
                             -3.0 - x_le_root, fs, fc))
    panels = build_panels(specs)
    # Wing incidence, washout and camber as a static normalwash (positive
    # like angle of attack): i_w - washout * |y| / s - dz_c/dx of a
    # parabolic camber line z_c = 4 f c xi (1 - xi) at the control points.
    pp, on_wing = np.asarray(panels.control_point), np.asarray(panels.surface) <= 1
    y_abs = np.abs(pp[:, 1])
    xi = (wing_le(y_abs, 1.0)[0] - pp[:, 0]) / chord(y_abs)
    w0 = np.radians(_INCIDENCE_DEG - _WASHOUT_DEG * y_abs / span) - 4 * _CAMBER * (1 - 2 * xi)
    panels = eqx.tree_at(lambda g: g.downwash, panels, jnp.asarray(np.where(on_wing, w0, 0.0)),
                         is_leaf=lambda x: x is None)
    panels = panels.translated(shift)
    ids = np.asarray(centered.grid_id)
    family = ids // 1000
    root = lambda i: np.flatnonzero(ids == 1001 + i)
    candidates = [
        np.concatenate([np.flatnonzero(family == 2), root(i_wing)]),
        np.concatenate([np.flatnonzero(family == 3), root(i_wing)]),
        np.concatenate([np.flatnonzero(family == 5), root(i_htp)]),
        np.concatenate([np.flatnonzero(family == 6), root(i_htp)]),
        np.concatenate([np.flatnonzero(family == 7), root(i_vtp)]),
        np.flatnonzero(family == 1),
    ]
    metric = [np.array([0.0, 1, 1])] * 4 + [np.array([0.0, 0, 1]), np.array([1.0, 0, 0])]
    group = np.asarray(panels.surface)
    load = rigid_spline(panels.load_point, centered.position, candidates, group, metric)
    # Each panel hangs on one grid, as a Nastran spline carries a box (the
    # fuselage plate's long panels would otherwise straddle two grids).
    control = RigidSpline(load.grid, panels.control_point - centered.position[load.grid])
    area = float(np.sum(np.asarray(panels.area)[group <= 1]))
    aero = AeroModel(panels, load, control, area_m2=area, chord_m=area / (2 * span), span_m=2 * span)
    # Monitoring stations: every wing element (12 per side), each pylon, every
    # fuselage element, HTP and VTP roots; body axes; "outboard" = away from
    # the fuselage grid at the wing root.
    group_of = np.asarray(stiffness.group)
    names = stiffness.group_names
    elements = lambda g: list(np.flatnonzero(group_of == names.index(g)))
    conn = np.asarray(stiffness.connectivity)
    cuts = []
    for side in ("right", "left"):
        cuts += [(f"wing_{side}_{k:02d}", e) for k, e in enumerate(elements(f"wing_{side}"))]
    for side in ("right", "left"):
        for label_ in ("inner", "outer"):
            cuts.append((f"pylon_{side}_{label_}", elements(f"pylon_{side}_{label_}")[0]))
    cuts += [(f"fuselage_{k:02d}", e) for k, e in enumerate(elements("fuselage"))]
    cuts += [("htp_right_root", elements("htp_right")[0]), ("htp_left_root", elements("htp_left")[0]),
             ("vtp_root", elements("vtp")[0])]
    stations = stations_from_cuts(centered.n_grids, conn, np.asarray(centered.position), cuts,
                                  root=int(root(i_wing)[0]))
    model = Model(centered, modes, stiffness, name="generic_transport", aero=aero, stations=stations,
                  control_setup=CONTROL_SETUP)
    grid, m, cg, J, element = (np.array([item[k] for item in b.structural]) for k in range(5))
    items = MassItems(jnp.asarray(grid), jnp.asarray(m), jnp.asarray(cg + np.asarray(shift)), jnp.asarray(J),
                      jnp.asarray(element))
    element, chord_m, EI = (np.array([sec[k] for sec in b.sections]) for k in range(3))
    return _Built(model, items, {"element": element, "chord_m": chord_m, "EI_Nm2": EI})


def generic_transport(
    *,
    n_modes: int = 40,
    fuel_mass_kg: float = 88_000.0,
    payload_mass_kg: float = 40_000.0,
    engine_mass_kg: float = 6_000.0,
    damping_ratio: float = 0.02,
    wing_stiffness_scale: float = 1.0,
    aero_mesh: str = "default",
    cg: str = "mid",
) -> Model:
    """A generic four-engine long-range transport, about 250 t.

    **Arguments:**

    - `n_modes`: elastic free-free modes to keep (default 40).
    - `fuel_mass_kg`: total fuel [kg]; 20 % in the centre tank, 40 % in each
      wing up to 85 % semi-span, spanwise as chord squared (box volume).
    - `payload_mass_kg`: cabin and cargo payload [kg], uniform over the cabin.
    - `engine_mass_kg`: each engine with nacelle and pylon [kg].
    - `damping_ratio`: modal damping ratio of every elastic mode.
    - `wing_stiffness_scale`: factor on wing bending and torsion stiffness.
    - `aero_mesh`: `"default"` (564 panels), `"coarse"` (96 panels, for
      tests) or `"fine"` (1040 panels, for benchmarks).
    - `cg`: `"mid"` (uniform cabin loading), `"forward"` or `"aft"` (the
      payload tilted towards the front or the back: the c.g. variants of a
      mass case, about -+5 % MAC at MTOW).

    **What was chosen and why.** Dimensions of a long-range four-engine
    aircraft of the class of [R] (A340-300-like): fuselage 63 m, span 60 m,
    wing elastic axis swept 29 deg with 6 deg dihedral, chord 10.5 m to 2.6 m.
    Masses: fuselage structure and systems 62 t, wing structure 15 t per side,
    engines 4 x 6 t, HTP 4 t, VTP 2.5 t, payload 40 t and fuel 88 t give
    MTOW-like 250 t. Wing out-of-plane EI 7e9 N m^2 at the root (in-plane
    8e10, torsion GJ 6e9), out-of-plane and torsion tapering as chord^3.5
    (thickness x chord^2.5 of a box), so that the first symmetric wing
    bending mode lies near 1.3 Hz; engines sit on stiff pylon
    beams 4.2/3.6 m forward of and 1.9/1.6 m below the wing elastic axis at
    35 % and 65 % semi-span, so pylon loads carry the lateral inertia loads
    [R] discusses. Structural masses are placed 5 % chord aft of the
    elastic axis, fuel 2 %, so that bending and torsion couple as on a real
    wing. The origin is moved to the c.g.; grid ids: fuselage 1001..,
    right wing 2001.., left wing 3001.., engines 4001..4004 (right inner,
    right outer, left inner, left outer), HTP 5001../6001.., VTP 7001...

    Aerodynamics: wings, HTP and VTP as trapezoidal panel surfaces around the
    elastic axes (40 % chord; the wing carried through the fuselage, no
    fuselage panels), inboard ailerons at 60-76 % and outboard ailerons at
    78-97 % semi-span aft of 75 % chord, elevators and rudder aft of 70 %
    chord; rigid-arm splines to the stick model (`flexjax.aero`).

    Controls (`model.control_setup`): both elevators trim and pitch, the four
    ailerons roll (right trailing edge up for a roll to starboard), the
    rudder yaws; thrust at the four engine grids.

    Monitoring stations (`flexjax.loads`): `wing_<side>_00`..`_11` at the
    inboard grid of each wing element (root to tip), `pylon_<side>_<inner|
    outer>` at the pylon's wing grid, `fuselage_00`..`_17` (nose to tail),
    `htp_<side>_root`, `vtp_root`; loads in body axes, summed over the side
    away from the wing-root fuselage grid.

    The model is built once per distinct set of arguments and cached.
    `transport_structural_masses` gives the structural mass of each surface
    element, for sizing.
    """
    if cg not in ("mid", "forward", "aft"):
        raise ValueError(f"generic_transport: cg = {cg!r}; give 'mid', 'forward' or 'aft'")
    return _generic_transport(
        int(n_modes), float(fuel_mass_kg), float(payload_mass_kg),
        float(engine_mass_kg), float(damping_ratio), float(wing_stiffness_scale), str(aero_mesh), "default", cg,
    ).model


def transport_structural_masses(**kwargs) -> MassItems:
    """The structural masses of the lifting surfaces of
    `generic_transport(**kwargs)` (same arguments) as `MassItems`, each
    tagged with its beam element (half of each element's structure at each
    end grid, 5 % chord aft of the elastic axis, in the model's c.g. frame).
    They are already in the model's lumped masses; design parameters scale
    them (`flexjax.parametrized_model`). The wing structure is 15 t per side.
    """
    return _built("transport_structural_masses", kwargs).items


def transport_sections(**kwargs) -> dict:
    """Beam sections of the lifting surfaces of `generic_transport(**kwargs)`:
    `element (K,)` beam element index, `chord_m (K,)` at the element's
    mid-span, `EI_Nm2 (K,)` its out-of-plane bending stiffness. The box depth
    is 12 % of the chord (the thickness used for the mass inertias)."""
    return dict(_built("transport_sections", kwargs).sections)


def _built(caller: str, kwargs: dict) -> _Built:
    defaults = dict(n_modes=40, fuel_mass_kg=88_000.0, payload_mass_kg=40_000.0, engine_mass_kg=6_000.0,
                    damping_ratio=0.02, wing_stiffness_scale=1.0, aero_mesh="default", cg="mid")
    unknown = set(kwargs) - set(defaults)
    if unknown:
        raise TypeError(f"{caller}: unknown arguments {sorted(unknown)}")
    a = {**defaults, **kwargs}
    return _generic_transport(
        int(a["n_modes"]), float(a["fuel_mass_kg"]), float(a["payload_mass_kg"]), float(a["engine_mass_kg"]),
        float(a["damping_ratio"]), float(a["wing_stiffness_scale"]), str(a["aero_mesh"]), "default", str(a["cg"]),
    )


# Drag polar of the example database at Mach 0.2, 0.55, 0.83, 0.95: C_D0
# (with the drag rise beyond M_C), the lift line C_L = C_L0 + a alpha of the
# model's own panels (camber and incidence included, rigid) and K.
_POLAR_MACH = np.array([0.2, 0.55, 0.83, 0.95])
_CD0 = np.array([0.016, 0.016, 0.0165, 0.030])
_CL0 = np.array([0.213, 0.238, 0.300, 0.378])
_CL_ALPHA = np.array([5.02, 5.49, 6.63, 7.88])
_K_INDUCED = 0.045  # 1 / (pi A e), A = 9.2, e = 0.77
TRANSPORT_LIFT_SLOPE = float(_CL_ALPHA[0])  # [1/rad] the panels' rigid lift slope at Mach 0.2
# The destabilising pitching moment the lattice lacks (nacelles and pylons
# ahead of the wing, the tail's dynamic pressure ratio, viscous wing-body
# effects), per radian: it brings the stick-fixed neutral point from the
# panels' 61-64 % to 41-44 % MAC: static margins of 13-18 % MAC at the
# nominal c.g. of every mass case (docs/transport.md).
_CM_ALPHA = np.array([1.1, 1.2, 1.6, 1.85])
# Where the profile drag acts: wing (by local chord), fuselage, nacelles, HTP, VTP.
_DRAG_SHARES = {"wing": 0.45, "fuselage": 0.33, "engines": 0.10, "htp": 0.07, "vtp": 0.05}


def transport_aero_correction(model: Model, mach: float, altitude_m: float = 0.0):
    """A documented example aerodynamic database for the generic transport
    ([R] section IV): increments the panel method lacks, as polynomials in
    angle of attack and sideslip [rad] (`flexjax.aero.CoefficientCorrection`),
    tabulated at Mach 0.2, 0.55, 0.83 and 0.95 (beyond the dive Mach number
    M_D = 0.93):

    - profile drag `Delta C_X = -C_D0` (0.016, rising to 0.030 at Mach
      0.95), spread where it acts: 45 % over the wing grids by local chord,
      33 % over the fuselage grids, 10 % at the engines, 7 % HTP, 5 % VTP;
    - induced drag `Delta C_X = -K (C_L0 + a alpha)^2`, `K = 0.045`, with
      the lift line of the model's own panels (`C_L0` 0.21-0.38 from camber
      and incidence, `a` 5.0-7.9 per rad), over the wing grids by local chord;
    - a destabilising pitching moment `Delta C_m = +C_m,alpha alpha`,
      `C_m,alpha` 1.1 to 1.85 per rad with Mach (what the lattice lacks:
      nacelles and pylons, the tail's dynamic pressure ratio, viscous
      wing-body effects; it puts the stick-fixed neutral point at 41-44 %
      MAC instead of the panels' 61-64 %), a nonlinear rolling moment `Delta C_l = -0.10 alpha
      beta` (the dihedral effect growing with incidence) and a side force
      `Delta C_Y = -0.2 beta^3`, about the wing-root fuselage grid. Their
      angles are those of the relative wind: in a gust case they see the
      gust (`CoefficientCorrection.in_gust`).

    Returns the sum of the three (`flexjax.SumOfLoads`), for
    `FlightCondition(extra_loads=...)`. Illustrative numbers, not data of
    any aircraft (an L/D of about 16 at cruise, MTOW).
    """

    s = model.structure
    ids, pos = np.asarray(s.grid_id), np.asarray(s.position)
    family = ids // 1000
    reference = pos[s.index_of(WING_ROOT_GRID)[0]]
    wing = np.isin(family, (2, 3))
    chord = 10.5 + (2.6 - 10.5) * np.abs(pos[:, 1]) / 30.0
    shares = np.zeros(len(ids))
    for name, rows in {"wing": wing, "fuselage": family == 1, "engines": family == 4,
                       "htp": np.isin(family, (5, 6)), "vtp": family == 7}.items():
        w = np.where(rows, chord if name == "wing" else 1.0, 0.0)
        shares += _DRAG_SHARES[name] * w / w.sum()
    on = np.flatnonzero(shares > 0)
    n_m = len(_POLAR_MACH)
    profile = np.zeros((n_m, 1, 6))
    profile[:, 0, 0] = -_CD0
    induced = np.zeros((n_m, 3, 6))
    induced[:, :, 0] = -_K_INDUCED * np.stack([_CL0**2, 2 * _CL0 * _CL_ALPHA, _CL_ALPHA**2], axis=1)
    lateral = np.zeros((n_m, 3, 6))
    lateral[:, 0, 3] = -0.10
    lateral[:, 1, 1] = -0.2
    lateral[:, 2, 4] = _CM_ALPHA
    wing_rows = np.flatnonzero(wing)
    return SumOfLoads((
        CoefficientCorrection([[0, 0]], profile, _POLAR_MACH, mach, model, reference, altitude_m,
                              distribution=(ids[on], shares[on])),
        CoefficientCorrection([[0, 0], [1, 0], [2, 0]], induced, _POLAR_MACH, mach, model, reference, altitude_m,
                              distribution=(ids[wing_rows], chord[wing_rows])),
        CoefficientCorrection([[1, 1], [0, 3], [1, 0]], lateral, _POLAR_MACH, mach, model, reference, altitude_m),
    ))
