"""Aerodynamics: panels, influence coefficients (panelaero), splines, gusts."""

from .._model._aero import AeroModel as AeroModel, AICTable as AICTable
from .._model._panels import (
    ControlSurfaceSpec as ControlSurfaceSpec,
    PanelGrid as PanelGrid,
    SurfaceSpec as SurfaceSpec,
    build_panels as build_panels,
)
from .._model._spline import RigidSpline as RigidSpline, rigid_spline as rigid_spline
from ._aic import aerogrid as aerogrid, dlm_aic as dlm_aic, vlm_aic as vlm_aic, with_aic as with_aic
from ._atmosphere import ALTITUDE_RANGE_M as ALTITUDE_RANGE_M, Atmosphere as Atmosphere, isa as isa
from ._chord import mean_aerodynamic_chord as mean_aerodynamic_chord
from ._corrections import CoefficientCorrection as CoefficientCorrection
from ._forces import (
    AeroSystem as AeroSystem,
    QuasiSteadyAerodynamics as QuasiSteadyAerodynamics,
    Thrust as Thrust,
    UnsteadyAerodynamics as UnsteadyAerodynamics,
)
from ._gust import (
    GRADIENT_RANGE_M as GRADIENT_RANGE_M,
    AbstractGust as AbstractGust,
    OneMinusCosineGust as OneMinusCosineGust,
    PanelGust as PanelGust,
    VonKarmanGust as VonKarmanGust,
    design_gust_velocity as design_gust_velocity,
    flight_profile_alleviation as flight_profile_alleviation,
    reference_gust_velocity_eas as reference_gust_velocity_eas,
    von_karman_psd as von_karman_psd,
)
from ._gust_sums import GustSums as GustSums
from ._model_rfa import (
    fit_model_rfa as fit_model_rfa,
    input_basis as input_basis,
    nodal_pressure_matrix as nodal_pressure_matrix,
    project_nodal_rfa as project_nodal_rfa,
)
from ._patterns import motion_patterns as motion_patterns
from ._rfa import (
    GeneralisedRFA as GeneralisedRFA,
    RationalApproximation as RationalApproximation,
    default_poles as default_poles,
    default_reduced_frequencies as default_reduced_frequencies,
    fit_minimum_state as fit_minimum_state,
    fit_rfa as fit_rfa,
)
from ._rfa_io import load_rfa as load_rfa, save_rfa as save_rfa
