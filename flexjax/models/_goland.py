"""The Goland wing: the classic flutter benchmark, as a flexjax model.

A uniform cantilever wing (Goland, "The flutter of a uniform cantilever
wing", J. Appl. Mech. 12(4), 1945; the properties as tabulated in Hodges
and Pierce, *Introduction to Structural Dynamics and Aeroelasticity*, and
used by many later studies):

    semi-span 6.096 m (20 ft), chord 1.8288 m (6 ft), rectangular, unswept
    elastic axis at 33 % chord, c.g. at 43 % chord
    mass 35.71 kg/m, pitch inertia about the elastic axis 8.64 kg m^2/m
    EI = 9.77e6 N m^2 (bending), GJ = 0.987e6 N m^2 (torsion)

Its published flutter points are in incompressible flow: Goland's strip
theory 137.2 m/s at 70.7 rad/s at sea level (rho = 1.225 kg/m^3); with
three-dimensional potential flow (the finite wing's tip relief) about
166 m/s at rho = 1.02 kg/m^3 (ISA 1867 m; the unsteady vortex-lattice
reference of SHARPy's Goland flutter test, ImperialCollegeLondon/sharpy,
tests/linear/goland_wing). Wind-off:
first bending 49.6 rad/s, first torsion 87.1 rad/s, second bending 280 rad/s.

flexjax flies free aircraft, so the root is a heavy body (1e7 kg, inertias
1e8 kg m^2): its free-free elastic modes are the cantilever's to about the
mass ratio, 2e-5. The wing has its mirror image on the other side of the
body, as the wind-tunnel wall (the symmetry plane of a doublet-lattice
model) would: the symmetric modes are the cantilever's in the wall's
presence. A root engine grid and a tip flap give the model the
`ControlSetup` a flight condition needs; neither acts in a flutter sweep.
"""

import jax.numpy as jnp
import numpy as np

from .._model._aero import AeroModel
from .._model._beam import beam_stiffness
from .._model._controls import ControlSetup
from .._model._model import Model
from .._model._modes import free_free_modes
from .._model._panels import ControlSurfaceSpec, SurfaceSpec, build_panels
from .._model._spline import rigid_spline
from .._model._stations import stations_from_cuts
from .._model._structure import ElementStiffness, Structure

GOLAND = dict(semispan_m=6.096, chord_m=1.8288, elastic_axis=0.33, cg=0.43, mass_kg_m=35.71,
              pitch_inertia_ea_kg_m=8.64, EI_Nm2=9.77e6, GJ_Nm2=0.987e6)
GOLAND_ALTITUDE_M = 1867.0  # ISA density 1.020 kg/m^3, that of the three-dimensional flutter point
GOLAND_FLUTTER_SPEED_M_S = 137.2  # Goland (1945), strip theory, at sea level (1.225 kg/m^3)
GOLAND_FLUTTER_FREQUENCY_RAD_S = 70.7
GOLAND_FLUTTER_SPEED_3D_M_S = 166.0  # unsteady vortex lattice (SHARPy), the same wing and density


def goland_wing(*, n_elements: int = 12, n_span: int = 12, n_chord: int = 6, n_modes: int = 8) -> Model:
    """The Goland wing and its mirror image on a heavy root body (module
    docs): `n_elements` beam elements along each elastic axis, `n_span x
    n_chord` panels per wing, `n_modes` elastic modes (symmetric and
    antisymmetric pairs of the cantilever's). The image stands for the
    wall (the symmetry plane) at the root of the cantilever. Body axes: x
    forward (leading edges at x = 0), y along the span, z down."""
    p = GOLAND
    c, s = p["chord_m"], p["semispan_m"]
    x_ea = -p["elastic_axis"] * c
    offset = -(p["cg"] - p["elastic_axis"]) * c  # c.g. aft of the elastic axis [m]
    half = np.linspace(0.0, s, n_elements + 1)[1:]
    y = np.concatenate([[0.0], half, -half])  # the root body, the right wing, its mirror image
    position = np.stack([np.full_like(y, x_ea), y, np.zeros_like(y)], axis=1)
    right = np.arange(1, n_elements + 1)
    left = right + n_elements
    conn = np.concatenate([np.stack([np.r_[0, right[:-1]], right], axis=1),
                           np.stack([np.r_[0, left[:-1]], left], axis=1)])
    length = np.linalg.norm(position[conn[:, 1]] - position[conn[:, 0]], axis=1)
    share = np.zeros_like(y)  # each grid carries half of each element it ends
    np.add.at(share, conn[:, 0], length / 2)
    np.add.at(share, conn[:, 1], length / 2)
    mass = p["mass_kg_m"] * share
    inertia = np.zeros((y.size, 3, 3))
    inertia[:, 1, 1] = (p["pitch_inertia_ea_kg_m"] - p["mass_kg_m"] * offset**2) * share  # about the c.g.
    mass[0], inertia[0] = 1e7, 1e8 * np.eye(3)  # the root body: a clamp by inertia
    mass_offset = np.zeros((y.size, 3))
    mass_offset[1:, 0] = offset
    ids = np.arange(1, y.size + 1)
    structure = Structure(jnp.asarray(ids), jnp.asarray(position), jnp.asarray(mass), jnp.asarray(mass_offset),
                          jnp.asarray(inertia))
    e = conn.shape[0]
    matrices = beam_stiffness(jnp.asarray(position[conn[:, 0]]), jnp.asarray(position[conn[:, 1]]),
                              jnp.tile(jnp.array([0.0, 0.0, 1.0]), (e, 1)), jnp.full(e, 1e10),
                              jnp.full(e, p["EI_Nm2"]), jnp.full(e, 1e3 * p["EI_Nm2"]), jnp.full(e, p["GJ_Nm2"]))
    stiffness = ElementStiffness(jnp.asarray(conn), matrices, jnp.ones(e), jnp.zeros(e, dtype=int), ("wing",))
    modes = free_free_modes(structure, stiffness.matrix(y.size), n_modes, damping_ratio=0.0)  # as published: undamped
    specs = [SurfaceSpec("wing_right", (0.0, 0.0, 0.0), c, (0.0, s, 0.0), c, n_span, n_chord,
                         (ControlSurfaceSpec("flap", 0.75, 1.0, 0.8),)),
             SurfaceSpec("wing_left", (0.0, -s, 0.0), c, (0.0, 0.0, 0.0), c, n_span, n_chord)]
    panels = build_panels(specs)
    candidates, metric = [np.r_[0, right], np.r_[0, left]], [np.array([0.0, 1.0, 1.0])] * 2
    group = np.asarray(panels.surface)
    spline = lambda points: rigid_spline(points, structure.position, candidates, group, metric)
    aero = AeroModel(panels, spline(panels.load_point), spline(panels.control_point), area_m2=2 * c * s,
                     chord_m=c, span_m=2 * s)
    stations = stations_from_cuts(y.size, conn, position, [("wing_root_right", 0), ("wing_root_left", n_elements)],
                                  root=0)
    setup = ControlSetup(pitch={"flap": 1.0}, engine_grids=[int(ids[0])])
    return Model(structure, modes, stiffness, "goland_wing", aero=aero, stations=stations, control_setup=setup)
