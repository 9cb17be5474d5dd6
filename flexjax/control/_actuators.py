"""Actuators: first-order servos with position and rate limits, smooth.

A control surface follows its command through a first-order servo,

    delta_dot = clip( omega_a (clip(delta_c, lo, hi) - delta), -R, R ),

bandwidth `omega_a` [rad/s], rate limit `R` [rad/s], deflection limits
`lo, hi` [rad]. Hard clips make the vector field non-differentiable where a
limit is met, and an adaptive solver then hunts for the corner with tiny
steps. Both clips are therefore the smooth `smooth_clip`: equal to the
linear servo to within `width exp(-d / width)` at a distance `d` from a
limit, never beyond the limit (the rate and, from inside its range, the
position are respected exactly), and infinitely differentiable, so diffrax
integrates it with ordinary steps and gradients through a saturating
maneuver exist.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


def smooth_clip(x, lower, upper, width):
    """`x` limited to `(lower, upper)` with corners rounded over `width`:
    `lower + w softplus((x - lower)/w) - w softplus((x - upper)/w)`. It is
    increasing, never beyond the limits (it reaches them, in floating point,
    only far past a corner) and differs from `x` by less than `w exp(-d/w)`
    at distance `d` from both."""
    y = lower + width * jax.nn.softplus((x - lower) / width) - width * jax.nn.softplus((x - upper) / width)
    return jnp.clip(y, lower, upper)  # the round-off of the sum, not a corner


class Actuators(eqx.Module):
    """First-order servos of the `C` control surfaces (module docs).

    **Arguments** (arrays of shape `(C,)`, in the order of the model's
    `control_names`):

    - `bandwidth_rad_s`: servo bandwidth `omega_a` [rad/s] (time constant
      `1 / omega_a`).
    - `rate_limit_rad_s`: rate limit [rad/s].
    - `lower_rad`, `upper_rad`: deflection limits [rad].
    - `smoothing`: the corner width as a fraction of each limit (default
      0.02: 2 % of the rate limit, 2 % of the half range).
    """

    bandwidth_rad_s: Float[Array, " C"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    rate_limit_rad_s: Float[Array, " C"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    lower_rad: Float[Array, " C"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    upper_rad: Float[Array, " C"] = eqx.field(converter=lambda x: jnp.asarray(x, dtype=float))
    smoothing: float = eqx.field(static=True, default=0.02)

    def __check_init__(self):
        shapes = {a.shape for a in (self.bandwidth_rad_s, self.rate_limit_rad_s, self.lower_rad, self.upper_rad)}
        if len(shapes) != 1 or self.lower_rad.ndim != 1:
            raise ValueError(f"Actuators: bandwidth_rad_s, rate_limit_rad_s, lower_rad and upper_rad must be (C,) "
                             f"arrays of one shape, got {sorted(shapes)}")
        try:
            values = [np.asarray(a) for a in (self.bandwidth_rad_s, self.rate_limit_rad_s,
                                              self.upper_rad - self.lower_rad)]
        except Exception:  # traced: checked where concrete
            return
        for name, v in zip(("bandwidth_rad_s", "rate_limit_rad_s", "upper_rad - lower_rad"), values):
            if not np.all(np.isfinite(v) & (v > 0)):
                raise ValueError(f"Actuators.{name} = {v}: must be finite and > 0 for every surface")

    def target(self, command: Float[Array, " C"]) -> Float[Array, " C"]:
        """The command within the deflection limits [rad]."""
        half = 0.5 * (self.upper_rad - self.lower_rad)
        return smooth_clip(command, self.lower_rad, self.upper_rad, self.smoothing * half)

    def rate(self, position: Float[Array, " C"], command: Float[Array, " C"]) -> Float[Array, " C"]:
        """Deflection rates [rad/s] of the surfaces at `position` [rad]
        commanded to `command` [rad]."""
        demand = self.bandwidth_rad_s * (self.target(command) - position)
        return smooth_clip(demand, -self.rate_limit_rad_s, self.rate_limit_rad_s,
                           self.smoothing * self.rate_limit_rad_s)
