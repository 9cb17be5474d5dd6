"""flexjax: flight loads of free-flying elastic aircraft with inertially coupled
equations of motion, compiled and differentiated with JAX.

Importing flexjax enables 64-bit floats in JAX (`jax_enable_x64`): loads work
needs float64 throughout.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import aero as aero, cases as cases, loads as loads, models as models
from ._model._beam import beam_stiffness as beam_stiffness
from ._dynamics._coupling import (
    CouplingTensors as CouplingTensors,
    MassElements as MassElements,
    coupling_tensors as coupling_tensors,
    h_term as h_term,
    h_term_rate as h_term_rate,
    inertia_tensor as inertia_tensor,
    inertia_tensor_rate as inertia_tensor_rate,
    mean_axes_residuals as mean_axes_residuals,
)
from ._dynamics._eom import (
    AbstractCoupling as AbstractCoupling,
    EOMSystem as EOMSystem,
    FullCoupling as FullCoupling,
    NoCoupling as NoCoupling,
    PhysicalCoupling as PhysicalCoupling,
    STANDARD_GRAVITY as STANDARD_GRAVITY,
    accelerations as accelerations,
    invariants as invariants,
    vector_field as vector_field,
)
from ._errors import ModelError as ModelError
from ._forcing import (
    AbstractLoads as AbstractLoads,
    BodyLoads as BodyLoads,
    GeneralizedLoads as GeneralizedLoads,
    NodalLoads as NodalLoads,
    NoLoads as NoLoads,
    SumOfLoads as SumOfLoads,
    generalized_from_nodal as generalized_from_nodal,
)
from ._model._io import load_model as load_model, save_model as save_model
from ._kinematics import (
    body_to_earth as body_to_earth,
    euler_from_quaternion as euler_from_quaternion,
    quaternion_from_euler as quaternion_from_euler,
)
from ._model._model import (
    Model as Model,
    center_at_cg as center_at_cg,
    inertia_about_cg as inertia_about_cg,
)
from ._model._modes import Modes as Modes, free_free_modes as free_free_modes
from ._dynamics._simulate import Result as Result, SimulationError as SimulationError, simulate as simulate
from ._state import State as State
from ._model._structure import (
    AbstractStiffness as AbstractStiffness,
    DenseStiffness as DenseStiffness,
    ElementStiffness as ElementStiffness,
    Structure as Structure,
    combine_mass_elements as combine_mass_elements,
    mass_matrix as mass_matrix,
    rigid_body_modes as rigid_body_modes,
)
from ._model._validate import validate_model as validate_model

__version__ = "0.1.0"
from .cases._trim import Trim as Trim, TrimError as TrimError, trim as trim, trim_solution as trim_solution
from ._batch._sweep import envelope as envelope, stack_cases as stack_cases, sweep as sweep
from ._design._parameters import MassItems as MassItems, Parameters as Parameters, parametrized_model as parametrized_model
from ._design._sensitivity import (
    FlightCondition as FlightCondition,
    LoadsProblem as LoadsProblem,
    PeakLoad as PeakLoad,
    ks_max as ks_max,
    peak_load as peak_load,
    sensitivities as sensitivities,
)
