"""Linearisation of the one vector field about a trim (theory §11).

The vector field is a JAX function of the state and of the case's inputs,
so its Jacobians at a trim are exact (`jax.jacfwd`, no finite differences):

    x_dot = A x + B u,     y = C x + D u

about the trimmed state `x0` and zero input increments. The states are the
flexjax `State` flattened (position, quaternion, V, Omega, eta, eta_dot,
the aerodynamic lag states of an RFA and, in the closed loop, the flight
control's states: its actuators, filters and integrators, whose inputs are
then the pilot's instead of the deflections). The inputs are, in this order, the
control deflection increments `delta (C,)` [rad] over the trim, their rates
`delta_dot (C,)` [rad/s], the gust velocity at each panel's control point
`w (P,)` [m/s] along `gust_direction`, and its rate `w_dot (P,)` [m/s^2]:
rates are inputs of their own because unsteady aerodynamics (and the
apparent-mass terms) respond to them. The outputs are the station loads by
the force summation of the coupling flown (S x 6) [N, N m] and the load
factors n_x, n_y, n_z at the c.g.; any state is `x` itself.

The gust keeps its penetration along the aircraft: a gust that reaches the
reference point (the foremost control point) with velocity `W(t)` reaches
panel `p` at `W(t - tau_p)`, `tau_p = (x_ref - x_p) / U`. In the frequency
domain the delays are exact (`gust_frequency_response`); in the time domain
`gust_response` feeds each panel its own profile of a gust object.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree
from jaxtyping import Array, ArrayLike, Complex, Float

from .._batch._engine import Stacked, map_items
from .._dynamics._case import lean
from .._dynamics._eom import get_coupling, vector_field
from .._dynamics._integrator import AbstractIntegrator, Adaptive
from .._dynamics._simulate import prepare
from .._kinematics import body_to_earth
from .._model._stations import COMPONENTS
from ..aero._gust import PanelGust
from ..aero._model_rfa import project_nodal_rfa
from ..cases._maneuvers import ControlSchedule, Maneuver
from ..cases._trim import Trim
from ..loads._load_factor import COMPONENTS as LOAD_FACTORS, load_factor


class StateSpace(eqx.Module):
    """A linear model `x_dot = A x + B u`, `y = C x + D u` about a trim (see
    module docs for the states, inputs and outputs).

    `x0 (X,)` the trimmed state, `y0 (Y,)` the outputs at the trim,
    `gust_delay_s (P,)` each panel's gust delay behind the reference point
    [s], `gust_direction (3,)` (body axes), `panel_x (P,)` the control points'
    x [m]; names of the states, inputs and outputs (static).
    """

    A: Float[Array, "X X"]
    B: Float[Array, "X U"]
    C: Float[Array, "Y X"]
    D: Float[Array, "Y U"]
    x0: Float[Array, " X"]
    y0: Float[Array, " Y"]
    gust_delay_s: Float[Array, " P"]
    gust_direction: Float[Array, "3"]
    panel_x: Float[Array, " P"]
    n_controls: int = eqx.field(static=True)
    state_names: tuple[str, ...] = eqx.field(static=True)
    output_names: tuple[str, ...] = eqx.field(static=True)

    @property
    def n_panels(self) -> int:
        return self.gust_delay_s.shape[0]

    @property
    def airspeed(self) -> float:
        """The trim's airspeed |V| [m/s]."""
        rows = [self.state_names.index(f"V[{i}]") for i in range(3)]
        return float(np.linalg.norm(np.asarray(self.x0)[rows]))

    def _columns(self, what: str) -> slice:
        c, p = self.n_controls, self.n_panels
        return {"delta": slice(0, c), "delta_dot": slice(c, 2 * c), "w": slice(2 * c, 2 * c + p),
                "w_dot": slice(2 * c + p, 2 * c + 2 * p)}[what]

    def entry(self, i: int) -> "StateSpace":
        """Entry `i` of a batch from `linearize_many`."""
        return jax.tree_util.tree_map(lambda a: a[i], self)

    def eigenvalues(self) -> Complex[Array, " X"]:
        """Eigenvalues of `A` [1/s]."""
        return jnp.linalg.eigvals(self.A)

    def gust_frequency_response(self, omega: Float[ArrayLike, " W"]) -> Complex[Array, "W Y"]:
        """Outputs per unit gust velocity [per m/s] at circular frequencies
        `omega` [rad/s]: `gust_transfer(i omega)`."""
        return self.gust_transfer(_laplace(omega))

    def gust_transfer(self, s: Complex[ArrayLike, " W"]) -> Complex[Array, "W Y"]:
        """The transfer functions of the outputs per unit gust velocity at
        the reference point, at complex frequencies `s` [1/s], the gust
        reaching panel `p` with its delay `tau_p` (exact, no Pade):
        `H = C (s I - A)^-1 b(s) + d(s)`, `b = (B_w + s B_w_dot) e^(-s tau)`
        and `d` alike."""
        w, wd = self._columns("w"), self._columns("w_dot")
        B, D = self.B.astype(complex), self.D.astype(complex)

        def one(s):
            delay = jnp.exp(-s * self.gust_delay_s.astype(complex))
            return self._response(s, (B[:, w] + s * B[:, wd]) @ delay, (D[:, w] + s * D[:, wd]) @ delay)

        return _over_frequencies(one, jnp.asarray(s, dtype=complex))

    def control_frequency_response(self, omega: Float[ArrayLike, " W"]) -> Complex[Array, "W Y C"]:
        """Outputs per unit deflection [per rad] of each control surface at
        circular frequencies `omega` [rad/s] (inputs `delta` and their rates)."""
        c, cd = self._columns("delta"), self._columns("delta_dot")
        B, D = self.B.astype(complex), self.D.astype(complex)
        return _over_frequencies(lambda s: self._response(s, B[:, c] + s * B[:, cd], D[:, c] + s * D[:, cd]),
                                 _laplace(omega))

    def _response(self, s, b, d):
        """`C (s I - A)^-1 b + d` at the complex frequency `s`."""
        x = jnp.linalg.solve(s * jnp.eye(self.A.shape[0], dtype=complex) - self.A.astype(complex), b)
        return self.C.astype(complex) @ x + d

    def gust_response(self, gust, ts: Float[ArrayLike, " T"], *,
                      integrator: AbstractIntegrator = Adaptive(rtol=1e-8, atol=1e-10)):
        """The linear response to a gust object (e.g. a `OneMinusCosineGust`
        along `gust_direction`), each panel fed its own profile: `(x (T, X),
        y (T, Y))` increments over the trim at the times `ts` [s] (from 0,
        concrete), integrated by `integrator`."""
        w, wd = self._columns("w"), self._columns("w_dot")
        along = gust.direction @ self.gust_direction

        def inputs(t):
            u, du = gust.profile(t, self.panel_x)
            return along * u, along * du

        def field(t, x, args):
            u, du = inputs(t)
            return self.A @ x + self.B[:, w] @ u + self.B[:, wd] @ du

        t_end = float(np.asarray(ts)[-1])
        path = integrator.path([t_end], [np.asarray(ts, dtype=float)], "case")
        ts = jnp.asarray(ts, dtype=float)
        xs, _, _, _ = path.solve(field, jnp.zeros_like(self.x0), None, jnp.asarray(t_end), ts)

        def output(t, x):
            u, du = inputs(t)
            return self.C @ x + self.D[:, w] @ u + self.D[:, wd] @ du

        return xs, jax.vmap(output)(ts, xs)


def _over_frequencies(fn, s):
    """`fn` at each frequency of `s`, 32 at a time: each holds an X x X
    complex matrix, so all of a 4000-point grid at once would not fit."""
    return jax.lax.map(fn, s, batch_size=32)


def _laplace(omega) -> Complex[Array, " W"]:
    """`s = i omega` (complex128) of circular frequencies [rad/s]."""
    omega = jnp.asarray(omega, dtype=float)
    return jax.lax.complex(jnp.zeros_like(omega), omega)


def linearize(trim: Trim, *, coupling: str = "full", rfa=None, lateral: bool = False,
              stations=None, flight_control=None) -> StateSpace:
    """The `StateSpace` of the aircraft about `trim` (see module docs).

    - `coupling`: the equations of motion and loads of "full" (default),
      "physical" or "none".
    - `rfa`: a nodal RFA (`fit_model_rfa(..., nodal=True)`) for unsteady
      aerodynamics, whose lag states become states; quasi-steady without.
    - `lateral`: the gust input's direction: vertical (up, body -z) or
      lateral (from starboard, body -y).
    - `stations`: the monitoring stations of the outputs (default the model's).
    - `flight_control`: a flight control system (`flexjax.control`) for the
      closed loop: its states (actuators, filters, integrators) become
      states, and the control inputs are then the pilot's (`pilot` columns,
      e.g. stick and pedal, and their rates) instead of the deflections.
    """
    condition = trim.condition
    system = condition.eom
    stations = condition.model.stations if stations is None else stations
    if stations is None:
        raise ValueError("linearize: the model has no monitoring stations; pass stations=")
    coupling = get_coupling(coupling)
    aero = condition.aero
    C, P = len(aero.control_names), aero.control_point.shape[0]
    direction = jnp.array([0.0, -1.0, 0.0]) if lateral else jnp.array([0.0, 0.0, -1.0])
    if flight_control is not None:
        # The pilot's inputs through (-1, u - u_dot) and (1, u + u_dot), as the deflections below.
        pilot = flight_control.pilot
        flight_control = flight_control.flown_by(ControlSchedule(jnp.array([-1.0, 1.0]),
                                                                 jnp.zeros((2, pilot.values.shape[1]))))
    base = Maneuver(trim, ControlSchedule(jnp.array([-1.0, 1.0]), jnp.zeros((2, C))), 1.0,
                    gust=PanelGust(jnp.zeros(P), jnp.zeros(P), direction), label="linearisation", rfa=rfa,
                    flight_control=flight_control)
    if flight_control is not None:
        C = pilot.values.shape[1]
    _, y0, _ = prepare(system, base, coupling, base.loads)
    A, B, C_, D, x0, out0 = _linear_model(*_barrier((system, lean(base), coupling, stations, y0)))
    x_ref = jnp.max(aero.control_point[:, 0])
    outputs = tuple(f"{s}.{c}" for s in stations.names for c in COMPONENTS) + LOAD_FACTORS
    return StateSpace(A, B, C_, D, x0, out0, (x_ref - aero.control_point[:, 0]) / condition.airspeed, direction,
                      aero.control_point[:, 0], C, _state_names(y0), outputs)


def linearize_many(trims, *, rfa=None, coupling: str = "full", lateral: bool = False, stations=None) -> StateSpace:
    """`linearize` of each of `trims` (flight points, mass cases of one
    model's grids and panels: one structure) as one vmapped computation: a
    `StateSpace` whose arrays have a leading axis, one entry per trim
    (`batch.entry(i)` gives each). `rfa`: `None` (quasi-steady), a nodal
    RFA for all, or one per trim (e.g. per Mach number); each is projected
    on its trim's modes. The stations default to each trim's model's (a
    mass case's body axes are at its own c.g.)."""
    trims = list(trims)
    if not trims:
        raise ValueError("linearize_many: no trims")
    # Each model's own stations: the body origin is each mass case's c.g., so their coordinates differ.
    points = [t.condition.model.stations if stations is None else stations for t in trims]
    if any(p is None for p in points):
        raise ValueError("linearize_many: a model has no monitoring stations; pass stations=")
    rfas = list(rfa) if isinstance(rfa, (list, tuple)) else [rfa] * len(trims)
    if len(rfas) != len(trims):
        raise ValueError(f"linearize_many: {len(rfas)} RFAs for {len(trims)} trims")
    projected = [None if r is None else project_nodal_rfa(r, t.condition.model, t.condition.aero)
                 for r, t in zip(rfas, trims)]
    stacked = Stacked.of([(lean(t), r, p) for t, r, p in zip(trims, projected, points)], "trim")

    def one(point):
        t, r, p = point
        return linearize(t, coupling=coupling, rfa=r, lateral=lateral, stations=p)

    n = len(trims)
    return map_items(one, stacked.spec, stacked.gather(np.arange(n)), n)


@eqx.filter_jit
def _linear_model(system, base: Maneuver, coupling, stations, y0):
    """`(A, B, C, D, x0, y0)` by forward-mode Jacobians of the vector field
    and the loads at t = 0; compiled once per model shape (the trim, case and
    systems are arguments, not constants)."""
    # The control inputs: the deflections, or with a flight control the pilot's inputs.
    commands = ((lambda c: c.schedule.values) if base.flight_control is None
                else (lambda c: c.flight_control.pilot.values))
    C, P = commands(base).shape[1], base.gust.u.shape[0]
    x0, unravel = ravel_pytree(y0)

    def evaluate(x, u):
        """`(x_dot, outputs)` at state `x` and input increments `u`."""
        delta, delta_dot, w, w_dot = jnp.split(u, [C, 2 * C, 2 * C + P])
        # A schedule through (-1, delta - delta_dot) and (1, delta + delta_dot): delta and its rate at t = 0.
        case = eqx.tree_at(lambda c: (commands(c), c.gust.u, c.gust.du), base,
                           (jnp.stack([delta - delta_dot, delta + delta_dot]), w, w_dot))
        args, _, _ = prepare(system, case, coupling, case.loads)
        y = unravel(x)
        dy = vector_field(0.0, y, args)
        acc = (dy.V, dy.Omega, dy.eta_dot)
        g = args.gravity
        g_b = body_to_earth(y.quaternion).T @ jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), g])
        L = case.loads.nodal(0.0, y, system, acc) - coupling.inertial_loads(system, y, acc, g_b)
        S = stations.loads(system.grid_position, L)
        n = load_factor(system, jax.tree_util.tree_map(lambda a: a[None], y), tuple(a[None] for a in acc), g)[0]
        return ravel_pytree(dy)[0], jnp.concatenate([S.ravel(), n])

    u0 = jnp.zeros(2 * C + 2 * P)
    A, C_ = jax.jacfwd(evaluate, argnums=0)(x0, u0)
    B, D = jax.jacfwd(evaluate, argnums=1)(x0, u0)
    return A, B, C_, D, x0, evaluate(x0, u0)[1]


def _barrier(tree):
    """`tree` through `jax.lax.optimization_barrier` (its arrays; a no-op in
    value). Inside an outer `jit` that also builds the systems (a design's
    model, `condition.with_model`), the compiled whole otherwise returned
    wrong output rows `C`, `D` (37 % off on the coarse transport with a
    nodal RFA; jaxlib 0.6.2, CPU) while `A` and `B` stayed right, and
    `_linear_model` alone (systems as arguments) was right; the cause is
    not isolated further. With the barrier the traced linearisation equals
    the eager one to round-off (tests/test_linear.py)."""
    arrays, rest = eqx.partition(tree, eqx.is_array)
    return eqx.combine(_value_barrier(arrays), rest)


@jax.custom_jvp
def _value_barrier(arrays):
    return jax.lax.optimization_barrier(arrays)


@_value_barrier.defjvp
def _value_barrier_jvp(primals, tangents):
    # Tangents pass straight: the barrier's own transpose fails on symbolic
    # zero cotangents (jax 0.6.2); derivatives are checked against central
    # differences in the tests.
    return _value_barrier(primals[0]), tangents[0]


def _state_names(y) -> tuple[str, ...]:
    names = []
    for field in ("position", "quaternion", "V", "Omega", "eta", "eta_dot"):
        names += [f"{field}[{i}]" for i in range(np.size(getattr(y, field)))]
    names += [f"aero[{i}]" for i in range(sum(np.size(a) for a in jax.tree_util.tree_leaves(y.aero)))]
    names += [f"control[{i}]" for i in range(sum(np.size(a) for a in jax.tree_util.tree_leaves(y.control)))]
    return tuple(names)


def flight_modes(linear: StateSpace, *, neutral: float = 1e-7) -> dict:
    """The rigid-body flight modes of a linear model, from the eigenvalues of `A`:

    `{"short_period", "phugoid", "dutch_roll", "roll", "spiral"}`, each with
    its `eigenvalue` [1/s] and, for an oscillation, `frequency_rad_s`
    (undamped natural frequency), `damping_ratio` and `period_s`, for an
    aperiodic mode `time_constant_s` (negative where it diverges).

    How they are told apart: at a symmetric trim of a symmetric aircraft the
    longitudinal (u, w, q) and lateral (v, p, r) motions decouple, so each
    eigenvector moves one set only; among the modes below half the lowest
    elastic frequency (all, for a rigid model), the longitudinal oscillations
    are the short period (faster) and the phugoid (slower), the lateral
    oscillation the Dutch roll, the most negative real lateral eigenvalue
    the roll subsidence and the one nearest zero the spiral. Left out:
    modes that move no velocity (position, and the quaternion's norm, which
    `quaternion_rate` pulls back at the rate -2/s), and eigenvalues below
    `neutral` times the largest or below 10 |Omega_0| (the heading: the
    trim's own slow rotation, e.g. the pitch rate of n_z = 1 in body axes,
    couples it weakly to the other modes).
    """
    names = linear.state_names
    rows = lambda *keys: [names.index(k) for k in keys]
    lon, lat = rows("V[0]", "V[2]", "Omega[1]"), rows("V[1]", "Omega[0]", "Omega[2]")
    U = linear.airspeed
    lam, vec = np.linalg.eig(np.asarray(linear.A))
    elastic = [i for i, n in enumerate(names) if n.startswith("eta[")]
    limit = np.inf
    if elastic:
        k = np.asarray(linear.A)[np.ix_(rows(*[f"eta_dot[{i}]" for i in range(len(elastic))]), elastic)]
        limit = 0.5 * float(np.sqrt(np.min(np.abs(np.linalg.eigvals(k)))))
    scale = np.abs(lam).max()
    omega0 = float(jnp.linalg.norm(linear.x0[jnp.array(rows("Omega[0]", "Omega[1]", "Omega[2]"))]))
    floor = max(neutral * scale, 10.0 * omega0)
    longitudinal, lateral = [], []
    for l, v in zip(lam, vec.T):
        share_lon = np.linalg.norm(v[lon] * np.array([1 / U, 1 / U, 1.0]))
        share_lat = np.linalg.norm(v[lat] * np.array([1 / U, 1.0, 1.0]))
        if not floor < abs(l) < limit or max(share_lon, share_lat) <= 1e-9 * np.linalg.norm(v):
            continue
        (longitudinal if share_lon > share_lat else lateral).append(l)
    oscillations = lambda ls: sorted({complex(l.real, abs(l.imag)) for l in ls if abs(l.imag) > 1e-9 * scale},
                                     key=abs)
    real = lambda ls: sorted(float(l.real) for l in ls if abs(l.imag) <= 1e-9 * scale)
    lon_osc, lat_osc, lat_real = oscillations(longitudinal), oscillations(lateral), real(lateral)
    if len(lon_osc) < 2 or not lat_osc or len(lat_real) < 2:
        raise ValueError(f"flight_modes: expected two longitudinal oscillations and a lateral one with two real "
                         f"modes; found {lon_osc}, {lat_osc}, {lat_real} (a trim that is not symmetric, or "
                         "unstable coupled modes?)")
    return {"short_period": _oscillation(lon_osc[-1]), "phugoid": _oscillation(lon_osc[0]),
            "dutch_roll": _oscillation(lat_osc[-1]), "roll": _aperiodic(lat_real[0]),
            "spiral": _aperiodic(min(lat_real, key=abs))}


def _oscillation(l: complex) -> dict:
    w = abs(l)
    return {"eigenvalue": l, "frequency_rad_s": w, "damping_ratio": -l.real / w, "period_s": 2 * np.pi / l.imag}


def _aperiodic(l: float) -> dict:
    return {"eigenvalue": l, "time_constant_s": -1.0 / l}
