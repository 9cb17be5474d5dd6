"""A CS-25 loads campaign of any aircraft: the aircraft (`Aircraft`), the
load-case matrix as data (`case_matrix`, `LoadCase`, `CaseMatrix`) under
the rules of CS 25.321-25.351 (`design_mach`, `gust_alleviation`,
`trim_load_factors`, ...), and the cases one `flexjax.sweep` flies
(`campaign_cases`)."""

from ._aircraft import Aircraft as Aircraft
from ._export import (
    critical_instants as critical_instants,
    export_critical_loads as export_critical_loads,
    record_campaign as record_campaign,
)
from ._file import load_aircraft as load_aircraft
from ._matrix import (
    KINDS as KINDS,
    PARAMETERS as PARAMETERS,
    CaseMatrix as CaseMatrix,
    LoadCase as LoadCase,
    campaign_cases as campaign_cases,
    case_matrix as case_matrix,
    output_count as output_count,
)
from ._provenance import made_from as made_from
from ._rules import (
    CAMPAIGN_GRADIENTS as CAMPAIGN_GRADIENTS,
    GUST_SPEEDS as GUST_SPEEDS,
    LATERAL_COMMANDS_DEG as LATERAL_COMMANDS_DEG,
    MANEUVER_LOAD_FACTORS as MANEUVER_LOAD_FACTORS,
    PILOT_INPUTS as PILOT_INPUTS,
    ROLL_LOAD_FACTOR as ROLL_LOAD_FACTOR,
    SPEEDS as SPEEDS,
    design_mach as design_mach,
    flies_gusts as flies_gusts,
    flies_rolls_and_yaws as flies_rolls_and_yaws,
    gust_alleviation as gust_alleviation,
    trim_load_factors as trim_load_factors,
)
