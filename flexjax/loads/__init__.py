"""Internal loads: the one path from a case to its loads (`run_case`), force
summation (coupled and conventional), mode displacement, the loads
identities and monitoring stations."""

from .._dynamics._inertia import inertial_nodal_loads as inertial_nodal_loads
from .._model._stations import COMPONENTS as COMPONENTS, Stations as Stations, stations_from_cuts as stations_from_cuts
from ._case_loads import CaseLoads as CaseLoads, case_loads as case_loads
from ._load_factor import load_factor as load_factor
from ._recovery import (
    external_nodal_loads as external_nodal_loads,
    force_summation as force_summation,
    nodal_loads as nodal_loads,
    residuals as residuals,
)
