"""Loads recovery (force summation, mode displacement) and monitoring stations."""

from ._recovery import (
    external_nodal_loads as external_nodal_loads,
    force_summation as force_summation,
    inertial_nodal_loads as inertial_nodal_loads,
    nodal_loads as nodal_loads,
    residuals as residuals,
)
from .._model._stations import COMPONENTS as COMPONENTS, Stations as Stations, stations_from_cuts as stations_from_cuts
