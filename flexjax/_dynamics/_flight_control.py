"""The interface of a flight control system flown inside the vector field."""

import abc

import equinox as eqx
from jaxtyping import Array, Float, PyTree

from .._state import State
from ._eom import EOMSystem

PILOT = ("stick_pitch", "stick_roll", "pedal")
"""The pilot's inputs a flight control system is flown by (`flown_by`), in
this order: stick in pitch and roll, pedal, each as a fraction of full
travel."""


class AbstractFlightControl(eqx.Module):
    """A flight control system (EFCS) with its actuators, part of the one
    vector field: its states live in `State.control`.

    The surface deflections are states (actuator positions), so the
    aerodynamics read them, and their rates, from the state alone; the
    controller's states advance with the accelerations the equations of
    motion have just solved for (`Sensors.load_factor`). A case flies a
    controller through its `flight_control` (e.g. `roll_maneuver(trim,
    flight_control=control_laws(trim))`); without one it schedules its
    deflections as before.
    """

    @abc.abstractmethod
    def initial_state(self) -> PyTree:
        """`State.control` at t = 0, in equilibrium with the trim."""

    @abc.abstractmethod
    def deflection(self, t, state: State) -> Float[Array, " C"]:
        """Control surface deflections [rad], every surface of the model's
        `control_names`: the actuators' positions."""

    @abc.abstractmethod
    def deflection_rate(self, t, state: State, system: EOMSystem) -> Float[Array, " C"]:
        """Their rates [rad/s], from the state alone."""

    @abc.abstractmethod
    def state_rate(self, t, state: State, system: EOMSystem, accelerations, gravity_b) -> PyTree:
        """Time derivative of `State.control`; `accelerations = (V_dot,
        Omega_dot, eta_ddot)`, `gravity_b (3,)` [m/s^2] body axes."""

    @abc.abstractmethod
    def commands(self, t, state: State, system: EOMSystem) -> dict[str, Float[Array, ""]]:
        """The laws' named commands at this state (what results record)."""
