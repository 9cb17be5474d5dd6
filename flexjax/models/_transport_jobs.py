"""What the example jobs need of the generic transport: its mass cases and
the set-up of its wing sizing problem."""

import functools
import pathlib

import numpy as np

from .._design._sensitivity import LoadsProblem
from .._design._sizing import YOUNGS_MODULUS_PA, WingSizing, wing_sizing
from .._dynamics._integrator import FixedStep
from .._model._model import Model
from ..aero._model_rfa import fit_model_rfa
from ..campaign._aircraft import Aircraft
from ..campaign._file import BUILTIN_CORRECTIONS, BUILTIN_MODELS, load_aircraft
from ..cases._condition import FlightCondition
from ..cases._maneuvers import gust_encounter
from ._transport import (
    MASS_CASES,
    RIGHT_WING_STATIONS,
    generic_transport,
    transport_aero_correction,
    transport_sections,
    transport_structural_masses,
)


def transport_mass_case(name: str, **kwargs) -> Model:
    """The generic transport in mass case `name` ("mtow", "mzfw", "oew":
    fuel and payload of `MASS_CASES`); `kwargs` as `generic_transport`."""
    if name not in MASS_CASES:
        raise ValueError(f"mass case {name!r}: choose from {sorted(MASS_CASES)}")
    fuel, payload = MASS_CASES[name]
    return generic_transport(fuel_mass_kg=fuel, payload_mass_kg=payload, **kwargs)


TRANSPORT_AIRCRAFT_FILE = pathlib.Path(__file__).with_name("generic_transport.toml")


def transport_aircraft(*, n_modes: int = 20, aero_mesh: str = "default") -> Aircraft:
    """The generic transport as a campaign's `flexjax.campaign.Aircraft`,
    from its aircraft file (`TRANSPORT_AIRCRAFT_FILE`): its mass cases
    (`MASS_CASES`; with payload in three c.g. variants, "mid", "forward",
    "aft", without payload one loading), design speeds, weights, C_L,max
    and lift slope, the campaign's four altitudes, the right wing's
    stations and its aerodynamic database (`transport_aero_correction`).
    Models are built when first flown."""
    return load_aircraft(TRANSPORT_AIRCRAFT_FILE, n_modes=n_modes, aero_mesh=aero_mesh)


def _builtin_transport(*, fuel_kg: float, payload_kg: float, cg: str = "mid", n_modes: int = 20,
                       aero_mesh: str = "default"):
    """The aircraft file's `builtin = "generic_transport"`: a function that builds that mass case."""
    return functools.partial(generic_transport, fuel_mass_kg=float(fuel_kg), payload_mass_kg=float(payload_kg),
                             cg=cg, n_modes=int(n_modes), aero_mesh=aero_mesh)


BUILTIN_MODELS["generic_transport"] = _builtin_transport
BUILTIN_CORRECTIONS["generic_transport"] = transport_aero_correction


def wing_elements(model: Model, side: str) -> np.ndarray:
    """Indices of the transport's elements of stiffness group `wing_<side>`, root to tip."""
    names = model.stiffness.group_names
    return np.flatnonzero(np.asarray(model.stiffness.group) == names.index(f"wing_{side}"))


def transport_wing_sizing(problem: LoadsProblem, sections: dict, *, allowable_Pa: float,
                          youngs_modulus_Pa: float = YOUNGS_MODULUS_PA, rho: float = 200.0,
                          bounds=(0.25, 4.0)) -> WingSizing:
    """`WingSizing` of the generic transport's wing: 12 segments (one per
    wing element, right and left together), constraints at the stations
    `wing_right_00..11`. `sections` from `transport_sections` (same model
    arguments as the problem's model)."""
    model = problem.model
    right, left = wing_elements(model, "right"), wing_elements(model, "left")
    element_segment = -np.ones(model.stiffness.n_elements, int)
    element_segment[right] = np.arange(right.size)
    element_segment[left] = np.arange(left.size)
    row = {int(e): i for i, e in enumerate(sections["element"])}
    chord = np.array([sections["chord_m"][row[int(e)]] for e in right])
    EI = np.array([sections["EI_Nm2"][row[int(e)]] for e in right])
    # Out-of-plane bending axis: in the wing plane, normal to the element.
    conn, pos = np.asarray(model.stiffness.connectivity), np.asarray(model.structure.position)
    span = pos[conn[right, 1]] - pos[conn[right, 0]]
    span /= np.linalg.norm(span, axis=1, keepdims=True)
    normal = np.array([0.0, 0.0, 1.0]) - span[:, 2:3] * span
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    edges = np.append(pos[conn[right, 0], 1], pos[conn[right[-1], 1], 1])
    return wing_sizing(problem, element_segment, RIGHT_WING_STATIONS[:right.size], chord, EI,
                       np.cross(normal, span), edges, allowable_Pa=allowable_Pa,
                       youngs_modulus_Pa=youngs_modulus_Pa, rho=rho, bounds=bounds)


def transport_wing_sizing_problem(*, aero_mesh: str = "default", n_modes: int = 20, mach: float = 0.6,
                                  altitude_m: float = 0.0, gradients=(30.0, 60.0, 107.0), duration: float = 1.5,
                                  allowable_Pa: float = 130e6, dt: float = 5e-3, n_out: int = 76,
                                  quasi_steady: bool = False) -> WingSizing:
    """The wing sizing example: the generic transport at MTOW, 1 g flexible
    trim at `mach` and `altitude_m`, vertical 1-cos gusts up and down of each
    gradient [m] (CS 25.341(a) design velocity), the drag correction, loads
    by the coupled force summation; the allowable bending stress
    `allowable_Pa` (130 MPa: about the nominal root stress of this model's
    box under these gusts, so that the inboard wing is critical and the
    outboard wing has margin to give). Unsteady aerodynamics (a nodal RFA
    with input states, whose grid rows hold for every design) unless
    `quasi_steady`."""
    kw = dict(aero_mesh=aero_mesh, n_modes=n_modes)
    model = generic_transport(**kw)
    condition = FlightCondition(model, mach, altitude_m,
                                extra_loads=transport_aero_correction(model, mach, altitude_m))
    rfa = None if quasi_steady else fit_model_rfa(model, condition.aero, nodal=True)

    def gusts(trim):
        return [gust_encounter(trim, gradient_m=float(H), negative=negative, duration=duration, label="gust", rfa=rfa)
                for H in gradients for negative in (False, True)]

    problem = LoadsProblem([condition], gusts, items=transport_structural_masses(**kw),
                           integrator=FixedStep(dt), n_out=n_out)
    return transport_wing_sizing(problem, transport_sections(**kw), allowable_Pa=allowable_Pa)
