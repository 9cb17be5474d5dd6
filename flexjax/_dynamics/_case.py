"""The interface every load case implements."""

import abc

import equinox as eqx

from ._eom import EOMSystem
from .._forcing import AbstractLoads
from .._state import State


class AbstractCase(eqx.Module):
    """A load case: initial state, duration, gravity and external loads.

    Arrays in a case are pytree leaves, so cases of one kind differing only in
    their numbers share one compilation (and can be stacked for `vmap`).
    """

    @abc.abstractmethod
    def initial_state(self, system: EOMSystem) -> State:
        """State at t = 0."""

    @property
    @abc.abstractmethod
    def t_end(self):
        """Duration [s]."""

    @property
    @abc.abstractmethod
    def gravity(self):
        """Gravitational acceleration [m/s^2] (0 for none)."""

    @property
    @abc.abstractmethod
    def loads(self) -> AbstractLoads:
        """External load model."""

    @property
    def name(self) -> str:
        return type(self).__name__
