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
from dataclasses import dataclass, field
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .._design._parameters import MassItems
from .._model._aero import AeroModel
from .._model._beam import beam_stiffness
from .._model._controls import ControlSetup
from .._model._model import Model, center_at_cg
from .._model._modes import free_free_modes
from .._model._panels import ControlSurfaceSpec, SurfaceSpec, build_panels
from .._model._spline import rigid_spline
from .._model._stations import stations_from_cuts
from .._model._structure import ElementStiffness, Structure, combine_mass_elements
from ..cases._speeds import DesignSpeeds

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
)
# Mass cases: (fuel [kg], payload [kg]).
MASS_CASES = {"mtow": (88_000.0, 40_000.0), "mzfw": (6_000.0, 40_000.0), "oew": (6_000.0, 0.0)}
# Design speeds and weights of the class (A340-300-like: V_MO/M_MO 330 kt /
# 0.86, V_D/M_D 365 kt / 0.93; landing weight 76 % of take-off, maximum
# operating altitude 41,000 ft), for gust campaigns (CS 25.335, 25.341).
DESIGN_SPEEDS = DesignSpeeds(vc_eas_m_s=330 * 0.514444, mc=0.86, vd_eas_m_s=365 * 0.514444, md=0.93)
WEIGHTS_KG = {"mtow": 250_500.0, "mlw": 190_000.0, "mzfw": 168_500.0}
MAX_OPERATING_ALTITUDE_M = 12_497.0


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


# Panels per surface (span x chord): wing per side, HTP per side, VTP.
_MESHES = {"default": ((22, 8), (10, 6), (10, 6)), "coarse": ((8, 4), (4, 3), (4, 3))}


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
    wing_stiffness_scale, aero_mesh, structure_mesh="default", wing_shift_m=0.0,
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
    shape = 0.6 + 0.4 * np.sin(np.pi * np.clip(-fus_x / length, 0.05, 0.95))
    structure_mass = 62_000.0 * trib * shape / np.sum(trib * shape)
    cabin = (-fus_x >= 6) & (-fus_x <= 52)
    payload = payload_mass_kg * trib * cabin / np.sum(trib * cabin)
    for k, node in enumerate(fus):
        L = trib[k]
        b.mass(node, structure_mass[k], (0, 0, 0),
               (structure_mass[k] * radius**2,) + (structure_mass[k] * (radius**2 / 2 + L**2 / 12),) * 2)
        b.mass(node, payload[k], (0, 0, 0.4),
               (payload[k] * radius**2 / 2,) + (payload[k] * (radius**2 / 4 + L**2 / 12),) * 2)
    center_fuel = 0.2 * fuel_mass_kg
    b.mass(fus[i_wing], center_fuel, (-1.0 + wing_shift_m, 0, 0.8),
           (center_fuel * 4.0, center_fuel * 3.0, center_fuel * 6.0))
    for k in range(len(fus) - 1):
        x = -0.5 * (fus_x[k] + fus_x[k + 1])
        f = 0.3 + 0.7 * np.sin(np.pi * np.clip(x / length, 0.05, 0.95))
        b.beam(fus[k], fus[k + 1], _Z, 6.0e10 * f, 3.0e10 * f, 4.0e10 * f, 2.0e10 * f, "fuselage")

    # Wings: elastic axis swept 29 deg, dihedral 6 deg, semi-span 30 m.
    span, sweep, dihedral = 30.0, np.radians(29.0), np.radians(6.0)
    c_root, c_tip = 10.5, 2.6
    x_root = fus_x[i_wing] + wing_shift_m  # the wing box forward of its fuselage grid by wing_shift_m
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
    (ws, wc), (hs, hc), (vs, vc) = _MESHES[aero_mesh]
    ea = 0.4
    wing_le = lambda y, sign: (x_root - y * np.tan(sweep) + ea * chord(y), sign * y, -y * np.tan(dihedral))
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
            (ControlSurfaceSpec(f"elevator_{side}", 0.05, 0.95, 0.70),),
        ))
    specs.append(SurfaceSpec(
        "vtp", vtp_le(2.8), v_chord(2.8), vtp_le(v_span), v_chord(v_span), vs, vc,
        (ControlSurfaceSpec("rudder", 0.05, 0.95, 0.70),), vertical=True,
    ))
    panels = build_panels(specs).translated(shift)
    ids = np.asarray(centered.grid_id)
    family = ids // 1000
    root = lambda i: np.flatnonzero(ids == 1001 + i)
    candidates = [
        np.concatenate([np.flatnonzero(family == 2), root(i_wing)]),
        np.concatenate([np.flatnonzero(family == 3), root(i_wing)]),
        np.concatenate([np.flatnonzero(family == 5), root(i_htp)]),
        np.concatenate([np.flatnonzero(family == 6), root(i_htp)]),
        np.concatenate([np.flatnonzero(family == 7), root(i_vtp)]),
    ]
    metric = [np.array([0.0, 1, 1])] * 4 + [np.array([0.0, 0, 1])]
    group = np.asarray(panels.surface)
    load = rigid_spline(panels.load_point, centered.position, candidates, group, metric)
    control = rigid_spline(panels.control_point, centered.position, candidates, group, metric)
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
    - `aero_mesh`: `"default"` (532 panels) or `"coarse"` (100 panels, for
      tests).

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
    return _generic_transport(
        int(n_modes), float(fuel_mass_kg), float(payload_mass_kg),
        float(engine_mass_kg), float(damping_ratio), float(wing_stiffness_scale), str(aero_mesh),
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
                    damping_ratio=0.02, wing_stiffness_scale=1.0, aero_mesh="default")
    unknown = set(kwargs) - set(defaults)
    if unknown:
        raise TypeError(f"{caller}: unknown arguments {sorted(unknown)}")
    a = {**defaults, **kwargs}
    return _generic_transport(
        int(a["n_modes"]), float(a["fuel_mass_kg"]), float(a["payload_mass_kg"]), float(a["engine_mass_kg"]),
        float(a["damping_ratio"]), float(a["wing_stiffness_scale"]), str(a["aero_mesh"]),
    )


def transport_aero_correction(model: Model, mach: float, altitude_m: float = 0.0):
    """A documented example aerodynamic database for the generic transport
    ([R] section IV): increments the panel method lacks, as polynomials in
    angle of attack and sideslip [rad] (`flexjax.aero.CoefficientCorrection`),
    the same at Mach 0.2..0.95 (up to the dive Mach number M_D = 0.93),
    about the wing-root fuselage grid:

    - drag, body axes: `Delta C_X = -(0.018 + 1.1 alpha^2)` (C_D0 and
      induced drag `K C_L^2` with `C_L ~ 5 alpha`, `K ~ 0.045`);
    - a nonlinear rolling moment `Delta C_l = -0.10 alpha beta`
      (the dihedral effect growing with incidence);
    - a side force `Delta C_Y = -0.3 beta |beta|`-like term as `-0.3 beta^2`
      is not odd in beta, so the example keeps the odd `Delta C_Y = -0.2 beta^3`.

    Illustrative numbers, not data of any aircraft.
    """
    from ..aero._corrections import CoefficientCorrection

    exponents = [[0, 0], [2, 0], [1, 1], [0, 3]]
    coefficients = np.zeros((2, 4, 6))
    coefficients[:, 0, 0] = -0.018
    coefficients[:, 1, 0] = -1.1
    coefficients[:, 2, 3] = -0.10
    coefficients[:, 3, 1] = -0.2
    reference = np.asarray(model.structure.position[model.structure.index_of(WING_ROOT_GRID)[0]])
    return CoefficientCorrection(exponents, coefficients, [0.2, 0.95], mach, model, reference, altitude_m)
