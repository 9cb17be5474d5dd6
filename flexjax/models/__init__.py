"""Embedded aircraft models, and what the example jobs need of them."""

from ._example_deck import ExampleDeck as ExampleDeck, write_example_deck as write_example_deck
from ._goland import (
    GOLAND as GOLAND,
    GOLAND_ALTITUDE_M as GOLAND_ALTITUDE_M,
    GOLAND_FLUTTER_FREQUENCY_RAD_S as GOLAND_FLUTTER_FREQUENCY_RAD_S,
    GOLAND_FLUTTER_SPEED_3D_M_S as GOLAND_FLUTTER_SPEED_3D_M_S,
    GOLAND_FLUTTER_SPEED_M_S as GOLAND_FLUTTER_SPEED_M_S,
    goland_wing as goland_wing,
)
from ._grid_deck import write_grillage_deck as write_grillage_deck
from ._transport import (
    CONTROL_SETUP as CONTROL_SETUP,
    DESIGN_SPEEDS as DESIGN_SPEEDS,
    ENGINE_GRIDS as ENGINE_GRIDS,
    MASS_CASES as MASS_CASES,
    MAX_OPERATING_ALTITUDE_M as MAX_OPERATING_ALTITUDE_M,
    RIGHT_OUTER_ENGINE_GRID as RIGHT_OUTER_ENGINE_GRID,
    RIGHT_WING_STATIONS as RIGHT_WING_STATIONS,
    TRANSPORT_CL_MAX as TRANSPORT_CL_MAX,
    TRANSPORT_LIFT_SLOPE as TRANSPORT_LIFT_SLOPE,
    WEIGHTS_KG as WEIGHTS_KG,
    WING_ROOT_GRID as WING_ROOT_GRID,
    generic_transport as generic_transport,
    transport_aero_correction as transport_aero_correction,
    transport_sections as transport_sections,
    transport_structural_masses as transport_structural_masses,
)
from ._transport_jobs import (
    transport_aircraft as transport_aircraft,
    transport_mass_case as transport_mass_case,
    transport_wing_sizing as transport_wing_sizing,
    transport_wing_sizing_problem as transport_wing_sizing_problem,
    wing_elements as wing_elements,
)
