"""Discrete 1-cosine gusts of CS/FAR 25.341(a), evaluated analytically.

The gust velocity at penetration distance `s` is
`U(s) = U_ds / 2 (1 - cos(pi s / H))` for `0 <= s <= 2 H`, zero elsewhere,
with gradient `H` (9 to 107 m) and design velocity
`U_ds = U_ref F_g (H / 107)^(1/6)` (EAS; converted to true airspeed here).
`U_ref` falls linearly from 17.07 m/s EAS at sea level to 13.41 m/s at
4572 m and to 6.36 m/s at 18288 m (values at V_C). `F_g` is the flight
profile alleviation factor, 1 at and above the maximum operating altitude.
"""

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import InputError
from ._atmosphere import isa

GRADIENT_RANGE_M = (9.0, 107.0)  # CS/FAR 25.341(a)(2): gust gradients H from 9 to 107 m


def reference_gust_velocity_eas(altitude_m) -> Float[Array, "*h"]:
    """`U_ref` of CS 25.341(a)(5) at V_C [m/s EAS], elementwise in `altitude_m`."""
    h = jnp.asarray(altitude_m, dtype=float)
    return jnp.interp(h, jnp.array([0.0, 4572.0, 18288.0]), jnp.array([17.07, 13.41, 6.36]))


def flight_profile_alleviation(
    mtow_kg: float, mlw_kg: float, mzfw_kg: float, max_operating_altitude_m: float, altitude_m
) -> Float[Array, ""]:
    """`F_g` of CS 25.341(a)(6): `0.5 (F_gz + F_gm)` at sea level, rising
    linearly to 1 at the maximum operating altitude `Z_mo`."""
    r1, r2 = mlw_kg / mtow_kg, mzfw_kg / mtow_kg
    f_gm = np.sqrt(r2 * np.tan(np.pi * r1 / 4))
    f_gz = 1 - max_operating_altitude_m / 76200.0
    f0 = 0.5 * (f_gz + f_gm)
    h = jnp.asarray(altitude_m, dtype=float)
    return jnp.clip(f0 + (1 - f0) * h / max_operating_altitude_m, f0, 1.0)


def design_gust_velocity(gradient_m, altitude_m, alleviation=1.0) -> Float[Array, ""]:
    """`U_ds = U_ref F_g (H/107)^(1/6)` as true airspeed [m/s]."""
    h_gust = jnp.asarray(gradient_m, dtype=float)
    u_eas = reference_gust_velocity_eas(altitude_m) * alleviation * (h_gust / 107.0) ** (1 / 6)
    return u_eas * jnp.sqrt(isa(0.0).density / isa(altitude_m).density)


class AbstractGust(eqx.Module):
    """A wind field felt at points of body x: `profile(t, x)` gives the wind
    speed along the unit `direction` (body axes) [m/s] and its rate
    [m/s^2] at each point, `wind(t, x)` the vectors. The aerodynamics
    evaluate it at the panels' control points."""

    direction: eqx.AbstractVar[Float[Array, "3"]]

    @abc.abstractmethod
    def profile(self, t, x: Float[Array, " P"]) -> tuple[Float[Array, " P"], Float[Array, " P"]]:
        """Wind speed along `direction` [m/s] and its rate [m/s^2] at points of body x."""

    def wind(self, t, x: Float[Array, " P"]) -> tuple[Float[Array, "P 3"], Float[Array, "P 3"]]:
        """Wind velocity [m/s] and its time derivative [m/s^2] at points of
        body x, body axes."""
        u, du = self.profile(t, x)
        direction = self.direction[None, :]
        return u[:, None] * direction, du[:, None] * direction


class PanelGust(AbstractGust):
    """A given wind speed `u (P,)` [m/s] and rate `du (P,)` [m/s^2] along
    `direction` at each panel, the same at all times: the gust input a
    linearisation perturbs (`flexjax.linearize`)."""

    u: Float[Array, " P"]
    du: Float[Array, " P"]
    direction: Float[Array, "3"]

    def profile(self, t, x: Float[Array, " P"]) -> tuple[Float[Array, " P"], Float[Array, " P"]]:
        return self.u, self.du


class OneMinusCosineGust(AbstractGust):
    """A 1-cos gust field fixed in the air, met by the aircraft flying at
    `airspeed` [m/s].

    **Arguments:**

    - `gradient_m`: gust gradient H [m], half the gust length.
    - `velocity`: design gust velocity U_ds, true airspeed [m/s].
    - `direction`: unit wind direction in body axes, e.g. `(0, 0, -1)` for a
      vertical gust blowing up, `(0, -1, 0)` for a lateral gust from starboard.
    - `x_front`: body x [m] of the point that meets the gust at t = 0
      (usually the most forward panel); a point at body x meets it
      `(x_front - x) / airspeed` later: each panel's penetration delay.
    - `airspeed`: [m/s].
    """

    gradient_m: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    velocity: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    direction: Float[Array, "3"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    x_front: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    airspeed: Float[Array, ""] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))

    def __check_init__(self):
        # Values are checked when concrete (not under jit/vmap tracing).
        try:
            h = float(self.gradient_m)
        except Exception:
            return
        if not GRADIENT_RANGE_M[0] <= h <= GRADIENT_RANGE_M[1]:
            raise InputError(
                f"OneMinusCosineGust.gradient_m = {h}: CS/FAR 25.341(a) gust gradients H "
                "are 9 to 107 m"
            )
        if abs(float(jnp.linalg.norm(self.direction)) - 1.0) > 1e-9:
            raise InputError("OneMinusCosineGust.direction must be a unit vector (body axes)")
        if not float(self.airspeed) > 0:
            raise InputError(f"OneMinusCosineGust.airspeed = {float(self.airspeed)}: must be > 0 m/s")
        for name in ("velocity", "x_front"):
            if not np.isfinite(float(getattr(self, name))):
                raise InputError(f"OneMinusCosineGust.{name} = {float(getattr(self, name))}: must be finite")

    def penetration(self, t, x: Float[Array, " P"]) -> Float[Array, " P"]:
        """Distance [m] each point at body x has travelled into the gust."""
        return self.airspeed * t - (self.x_front - x)

    def profile(self, t, x: Float[Array, " P"]) -> tuple[Float[Array, " P"], Float[Array, " P"]]:
        s = self.penetration(t, x)
        inside = (s >= 0) & (s <= 2 * self.gradient_m)
        arg = jnp.pi * s / self.gradient_m
        u = jnp.where(inside, 0.5 * self.velocity * (1 - jnp.cos(arg)), 0.0)
        du = jnp.where(
            inside, 0.5 * self.velocity * jnp.sin(arg) * jnp.pi / self.gradient_m * self.airspeed, 0.0
        )
        return u, du
