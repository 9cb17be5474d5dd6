"""The interface every load case implements."""

import abc
import dataclasses

import equinox as eqx
from jaxtyping import Array, Float

from .._forcing import AbstractLoads
from .._model._model import Model
from .._state import State
from ._eom import EOMSystem
from ._flight_control import AbstractFlightControl


class AbstractCase(eqx.Module):
    """A load case: initial state, duration, gravity and external loads.

    Arrays in a case are pytree leaves, so cases of one kind differing only in
    their numbers share one compilation (and can be stacked for `vmap`).
    A case flown from a trim knows its own `EOMSystem` (`system`), so that it
    cannot be flown on another model by mistake; a free flight does not.
    Each quantity below is a field or a property of the case.
    """

    t_end: eqx.AbstractVar[Float[Array, ""]]
    """Duration [s]."""
    gravity: eqx.AbstractVar[Float[Array, ""]]
    """Gravitational acceleration [m/s^2] (0 for none)."""
    loads: eqx.AbstractVar[AbstractLoads]
    """External load model (aerodynamics, thrust, given loads)."""
    system: eqx.AbstractVar[EOMSystem | None]
    """The `EOMSystem` the case belongs to, or `None` if it flies on any."""
    name: eqx.AbstractVar[str]
    """A label for files and messages."""
    flight_control: eqx.AbstractVar[AbstractFlightControl | None]
    """The flight control system flown (`flexjax.control.AbstractFlightControl`),
    or `None`: controls, if any, are scheduled."""
    control_names: eqx.AbstractVar[tuple[str, ...]]
    """The control surfaces the case deflects (the columns of
    `control_history`'s deflections), `()` for none."""

    @abc.abstractmethod
    def control_history(self, ts: Float[Array, " T"], states: State, system: EOMSystem):
        """`(deflections (T, C) [rad], commands {name: (T,)})` along a solved
        state history at the times `ts` [s]: the scheduled or flown
        deflections and, for a case flown by a flight control, its laws'
        commands and the pilot's inputs (else `None`); `(None, None)` for a
        case that moves no control."""

    @abc.abstractmethod
    def initial_state(self, system: EOMSystem) -> State:
        """State at t = 0."""

    @abc.abstractmethod
    def event_durations_s(self) -> tuple[float, ...]:
        """The durations [s] of what the case does (a gust's length over the
        airspeed, the ramps of a control schedule), `()` for none: the
        output times must resolve the shortest (`n_out`, see
        `flexjax/_dynamics/_resolution.py`). Concrete numbers only."""


def unlabelled(case):
    """The case with an empty label. Labels are static (they name files and
    messages), so without this cases that differ only in their labels would
    each compile their own function."""
    if getattr(case, "label", "") == "":
        return case
    return dataclasses.replace(case, label="")


def lean(case, trims: dict | None = None):
    """The case without its condition's `Model`. The compiled computation
    uses only the condition's systems; the model itself (mode shapes, panels,
    cached DLM matrices) would otherwise be carried, and stacked once per
    case where cases come from several mass cases. `trims`: a dict that
    keeps each trim made lean, for the many cases of a sweep that share
    one."""
    trim = getattr(case, "trim", None)
    if trim is None or trim.condition.model is None:
        return case
    trims = {} if trims is None else trims
    light = trims.get(id(trim))
    if light is None:
        # Kept beside its lean copy, so that its id is not reused while the dict lives.
        light = trims[id(trim)] = (trim, eqx.tree_at(lambda t: t.condition.model, trim, None))
    return dataclasses.replace(case, trim=light[1])  # as `unlabelled`: no flattening of the case


def case_system(model: Model | EOMSystem | None, case: AbstractCase) -> EOMSystem:
    """The `EOMSystem` to fly `case` on: its own, or the one of `model` (a
    `Model` or an `EOMSystem`) for a case without one.

    **Raises:** `ValueError` if neither is given, or if `model` is not the
    model the case was trimmed for (different grids or modes).
    """
    own = case.system
    if own is None:
        if model is None:
            raise ValueError(f"{case.name}: this case carries no model; pass the Model or its EOMSystem")
        return model if isinstance(model, EOMSystem) else EOMSystem.from_model(model)
    if model is None or model is own:
        return own
    shapes = model.shapes if isinstance(model, EOMSystem) else model.modes.shapes
    if shapes.shape != own.shapes.shape or not bool((shapes == own.shapes).all()):
        raise ValueError(
            f"{case.name}: the case was trimmed on a model with modes of shape {own.shapes.shape}, which is not "
            f"the model given (modes {shapes.shape} or different shapes); fly it on its own condition "
            "(pass None, or the condition's model)"
        )
    return own
