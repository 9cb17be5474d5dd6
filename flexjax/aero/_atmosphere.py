"""International Standard Atmosphere (ICAO), troposphere and lower stratosphere."""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

R_AIR = 287.05287  # [J/(kg K)]
GAMMA = 1.4
G0 = 9.80665  # [m/s^2]
RHO0 = 1.225  # [kg/m^3]
ALTITUDE_RANGE_M = (-500.0, 20_000.0)  # where flexjax uses this model (troposphere and lower stratosphere)


class Atmosphere(eqx.Module):
    """Air at one altitude: `density` [kg/m^3], `pressure` [Pa],
    `temperature` [K], `speed_of_sound` [m/s]."""

    density: Float[Array, ""]
    pressure: Float[Array, ""]
    temperature: Float[Array, ""]
    speed_of_sound: Float[Array, ""]


def isa(altitude_m) -> Atmosphere:
    """ISA at geopotential altitude [m] within `ALTITUDE_RANGE_M` (callers check the range)."""
    h = jnp.asarray(altitude_m, dtype=float)
    t_trop = 288.15 - 0.0065 * h
    p_trop = 101325.0 * (t_trop / 288.15) ** (G0 / (0.0065 * R_AIR))
    p_strat = 22632.06 * jnp.exp(-G0 / (R_AIR * 216.65) * (h - 11000.0))
    trop = h <= 11000.0
    t = jnp.where(trop, t_trop, 216.65)
    p = jnp.where(trop, p_trop, p_strat)
    return Atmosphere(p / (R_AIR * t), p, t, jnp.sqrt(GAMMA * R_AIR * t))
