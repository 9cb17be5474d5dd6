"""flexjax: flight loads of free-flying elastic aircraft with inertially coupled
equations of motion, compiled and differentiated with JAX.

The pipeline, one layer per folder, each importing only from those before
it at module level (`tests/test_layers.py` holds the order): utilities
(errors, safe writes, geometry, kinematics, devices, the state, external
loads) -> model (`Model`, `ControlSetup`, HDF5 format) -> Nastran in and
out (`flexjax.nastran`) -> aerodynamics (`flexjax.aero`) -> dynamics
(coupling tensors, the one vector field, the integrators, `simulate`) ->
cases (`FlightCondition`, `trim`, `flexjax.cases`) -> flight control
(`flexjax.control`) -> loads (`run_case`, `flexjax.loads`) -> batch
(`sweep`, `envelope`, `SweepFile`) -> linear tools (linearisation,
turbulence, flutter) -> design (`LoadsProblem`, `sensitivities`, wing
sizing) -> campaign (`flexjax.campaign`) -> embedded models
(`flexjax.models`) -> this namespace -> the applications, which stand on
it (`flexjax.cli`, `flexjax.plots`). The theory
is in `docs/theory.md`; docstrings cite its sections as "theory §n" and
Reschke's paper, *Flight Loads Analysis with Inertially Coupled Equations of
Motion* (its references list), as "[R]".

Importing flexjax enables 64-bit floats in JAX (`jax_enable_x64`, a global
JAX setting): loads work needs float64 throughout, and mixing float32 arrays
made before the import with flexjax's is not supported.
"""

import jax as _jax

from ._version import __version__ as __version__

_jax.config.update("jax_enable_x64", True)

from . import (
    aero as aero,
    campaign as campaign,
    cases as cases,
    control as control,
    loads as loads,
    models as models,
    nastran as nastran,
)
from ._batch._envelope import envelope as envelope
from ._batch._file import SweepFile as SweepFile
from ._batch._sweep import sweep as sweep, sweep_progress as sweep_progress
from ._design._parameters import (
    MassItems as MassItems,
    Parameters as Parameters,
    parametrized_model as parametrized_model,
)
from ._design._sensitivity import (
    LoadsProblem as LoadsProblem,
    PeakLoad as PeakLoad,
    ks_max as ks_max,
    peak_load as peak_load,
    sensitivities as sensitivities,
)
from ._design._sizing import (
    SizingResult as SizingResult,
    WingSizing as WingSizing,
    size_wing as size_wing,
    wing_sizing as wing_sizing,
)
from ._devices import use_cpu_cores as use_cpu_cores
from ._dynamics._coupling import (
    CouplingTensors as CouplingTensors,
    coupling_tensors as coupling_tensors,
    h_term as h_term,
    h_term_rate as h_term_rate,
    inertia_tensor as inertia_tensor,
    inertia_tensor_rate as inertia_tensor_rate,
    mean_axes_residuals as mean_axes_residuals,
)
from ._dynamics._eom import (
    STANDARD_GRAVITY as STANDARD_GRAVITY,
    AbstractCoupling as AbstractCoupling,
    EOMSystem as EOMSystem,
    FullCoupling as FullCoupling,
    NoCoupling as NoCoupling,
    PhysicalCoupling as PhysicalCoupling,
    VectorFieldArgs as VectorFieldArgs,
    accelerations as accelerations,
    get_coupling as get_coupling,
    invariants as invariants,
    vector_field as vector_field,
)
from ._dynamics._integrator import (
    AbstractIntegrator as AbstractIntegrator,
    Adaptive as Adaptive,
    FixedStep as FixedStep,
)
from ._dynamics._simulate import (
    Result as Result,
    SimulationError as SimulationError,
    case_inputs as case_inputs,
    simulate as simulate,
)
from ._errors import (
    FileConflictError as FileConflictError,
    FlexjaxError as FlexjaxError,
    InputError as InputError,
    ModelError as ModelError,
    SweepMismatchError as SweepMismatchError,
)
from ._forcing import (
    AbstractFixedLoads as AbstractFixedLoads,
    AbstractLoads as AbstractLoads,
    AbstractStatelessLoads as AbstractStatelessLoads,
    BodyLoads as BodyLoads,
    GeneralizedLoads as GeneralizedLoads,
    NodalLoads as NodalLoads,
    NoLoads as NoLoads,
    SumOfLoads as SumOfLoads,
    generalized_from_nodal as generalized_from_nodal,
)
from ._kinematics import (
    body_to_earth as body_to_earth,
    euler_from_quaternion as euler_from_quaternion,
    quaternion_from_euler as quaternion_from_euler,
)
from ._linear._flutter import (
    Flutter as Flutter,
    FlutterPoint as FlutterPoint,
    flutter_point as flutter_point,
    flutter_sweep as flutter_sweep,
    matched_flutter_sweep as matched_flutter_sweep,
    mode_symmetry as mode_symmetry,
    straight_flight as straight_flight,
)
from ._linear._linearize import (
    StateSpace as StateSpace,
    flight_modes as flight_modes,
    linearize as linearize,
    linearize_many as linearize_many,
)
from ._linear._turbulence import (
    Turbulence as Turbulence,
    continuous_turbulence as continuous_turbulence,
    design_turbulence_intensity as design_turbulence_intensity,
    turbulence_a_bar as turbulence_a_bar,
    turbulence_sweep as turbulence_sweep,
)
from ._model._beam import beam_stiffness as beam_stiffness
from ._model._controls import ControlSetup as ControlSetup
from ._model._io import load_model as load_model, save_model as save_model
from ._model._model import Model as Model, center_at_cg as center_at_cg, inertia_about_cg as inertia_about_cg
from ._model._modes import Modes as Modes, free_free_modes as free_free_modes
from ._model._structure import (
    AbstractStiffness as AbstractStiffness,
    DenseStiffness as DenseStiffness,
    ElementStiffness as ElementStiffness,
    SparseStiffness as SparseStiffness,
    Structure as Structure,
    combine_mass_elements as combine_mass_elements,
    mass_matrix as mass_matrix,
    rigid_body_modes as rigid_body_modes,
)
from ._model._validate import validate_model as validate_model
from ._state import State as State
from .cases._condition import FlightCondition as FlightCondition
from .cases._trim import Trim as Trim, TrimError as TrimError, trim as trim, trim_solution as trim_solution
from .loads._case_loads import CaseResult as CaseResult, run_case as run_case
from .nastran._read import read_nastran as read_nastran
from .nastran._write import write_nastran as write_nastran

