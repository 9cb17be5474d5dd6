"""Mean aerodynamic chord, c.g. position and static margin of a model.

The reference a loads or flight engineer states a c.g. in: per cent of the
wing's mean aerodynamic chord (MAC),

    MAC = sum c_s^2 w_s / sum c_s w_s,    x_LE,MAC = sum x_LE,s c_s w_s / sum c_s w_s,

over the wing's spanwise strips `s` (chord `c_s`, width `w_s` across the
span, leading edge `x_LE,s`), taken from the panels. The neutral point is
where the pitching moment does not change with the angle of attack: rigid
aircraft, controls fixed, quasi-steady panel aerodynamics at the given Mach
number, `x_NP = -(dM_y/d alpha) / (dF_z/d alpha)` about the body origin
(the c.g. for models flexjax builds or imports). Static margin
`(x_cg - x_NP) / MAC` (x forward: positive is stable). With `extra_loads`
(an aerodynamic database, e.g. `transport_aero_correction`) its derivatives
with respect to alpha at zero incidence are added, as the trim sees them.
"""

import jax.numpy as jnp
import numpy as np

from .._model._model import Model
from .._state import State
from ._atmosphere import isa
from ._forces import AeroSystem


def wing_panels(model: Model, surfaces=None) -> np.ndarray:
    """Rows of the wing's panels: the surfaces named in `surfaces`, by default
    those whose name contains "wing", else the largest horizontal surface."""
    p = model.aero.panels
    names = p.surface_names
    if surfaces is None:
        surfaces = [n for n in names if "wing" in n.lower()]
    if not surfaces:
        horizontal = np.abs(np.asarray(p.normal)[:, 2]) > 0.5
        area = [float(np.asarray(p.area)[(np.asarray(p.surface) == k) & horizontal].sum()) for k in range(len(names))]
        surfaces = [names[int(np.argmax(area))]]
    unknown = [s for s in surfaces if s not in names]
    if unknown:
        raise ValueError(f"no surface {unknown[0]!r}; the model has {names}")
    return np.flatnonzero(np.isin(np.asarray(p.surface), [names.index(s) for s in surfaces]))


def mean_aerodynamic_chord(model: Model, surfaces=None) -> tuple[float, float]:
    """`(MAC [m], x of its leading edge [m, body axes])` of the wing panels."""
    p = model.aero.panels
    rows = wing_panels(model, surfaces)
    corners = np.asarray(p.corners)[rows]
    # A strip: the panels between the same two spanwise edges (same y of corners 1 and 4).
    key = np.round(np.stack([corners[:, 0, 1], corners[:, 3, 1], corners[:, 0, 2], corners[:, 3, 2]], 1), 6)
    _, strip = np.unique(key, axis=0, return_inverse=True)
    strip = strip.reshape(-1)
    n = strip.max() + 1
    chord = np.bincount(strip, np.asarray(p.chord)[rows], n)
    width = np.abs(corners[:, 3, 1] - corners[:, 0, 1])
    width = np.bincount(strip, width, n) / np.bincount(strip, minlength=n)
    x_le = np.full(n, -np.inf)
    np.maximum.at(x_le, strip, corners[:, [0, 3], 0].mean(axis=1))
    weight = chord * width
    return float(np.sum(chord * weight) / np.sum(weight)), float(np.sum(x_le * weight) / np.sum(weight))


def longitudinal_stability(model: Model, mach: float = 0.0, surfaces=None, *, extra_loads=None,
                           altitude_m: float = 0.0) -> dict:
    """MAC, c.g. and neutral point in per cent of the MAC, and the static
    margin (see module docs): `{mac_m, x_le_mac_m, cg_percent_mac,
    neutral_point_percent_mac, static_margin_percent_mac}`. `extra_loads`
    (a stateless load model, e.g. a coefficient database) adds its own
    alpha derivatives, at `altitude_m` (its density)."""
    mac, x_le = mean_aerodynamic_chord(model, surfaces)
    s = AeroSystem.from_model(model, mach)
    w_alpha = -np.asarray(s.normal)[:, 2]  # normalwash per unit angle of attack
    air = isa(altitude_m)
    airspeed = max(float(mach), 0.1) * float(air.speed_of_sound)  # the ratio below needs a non-zero q
    dF = 0.5 * float(air.density) * airspeed**2 * np.asarray(s.GQ)[:6] @ w_alpha
    if extra_loads is not None:
        dF = dF + _alpha_derivative(model, extra_loads, airspeed)
    x_np = -dF[4] / dF[2]
    x_cg = float(model.structure.center_of_gravity[0])
    percent = lambda x: 100.0 * (x_le - x) / mac
    return {"mac_m": mac, "x_le_mac_m": x_le, "cg_percent_mac": percent(x_cg),
            "neutral_point_percent_mac": percent(x_np), "static_margin_percent_mac": 100.0 * (x_cg - x_np) / mac}


def _alpha_derivative(model: Model, loads, airspeed: float, step: float = 1e-4) -> np.ndarray:
    """`d(force, moment)/d alpha (6,)` of a stateless load model at zero
    incidence, by central differences (exact for its polynomial terms up to
    second order)."""
    from .._dynamics._eom import EOMSystem

    system = EOMSystem.from_model(model)
    n = model.n_modes

    def at(alpha):
        V = airspeed * jnp.array([np.cos(alpha), 0.0, np.sin(alpha)])
        state = State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), V, jnp.zeros(3), jnp.zeros(n), jnp.zeros(n))
        g = loads(0.0, state, system)
        return np.concatenate([np.asarray(g.force), np.asarray(g.moment)])

    return (at(step) - at(-step)) / (2 * step)
