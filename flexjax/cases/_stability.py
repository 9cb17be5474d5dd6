"""Neutral point and static margin of a model. The neutral point is where
the pitching moment does not change with the angle of attack: rigid
aircraft, controls fixed, quasi-steady panel aerodynamics at the given Mach
number, `x_NP = -(dM_y/d alpha) / (dF_z/d alpha)` about the body origin
(the c.g. for models flexjax builds or imports). Static margin `(x_cg -
x_NP) / MAC` (x forward: positive is stable; MAC from
`flexjax.aero.mean_aerodynamic_chord`). With `extra_loads` (an aerodynamic
database, e.g. `transport_aero_correction`) its derivatives with respect to
alpha at zero incidence are added, as the trim sees them.
"""

import jax.numpy as jnp
import numpy as np

from .._dynamics._eom import EOMSystem
from .._model._model import Model
from .._state import State
from ..aero._atmosphere import isa
from ..aero._chord import mean_aerodynamic_chord
from ..aero._forces import AeroSystem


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
    system = EOMSystem.from_model(model)
    n = model.n_modes

    def at(alpha):
        V = airspeed * jnp.array([np.cos(alpha), 0.0, np.sin(alpha)])
        state = State(jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), V, jnp.zeros(3), jnp.zeros(n), jnp.zeros(n))
        g = loads(0.0, state, system)
        return np.concatenate([np.asarray(g.force), np.asarray(g.moment)])

    return (at(step) - at(-step)) / (2 * step)
