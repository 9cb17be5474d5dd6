"""Checks of a case's inputs before anything is traced: a bad number fails
at once with its name, not as a NaN trajectory, a backward integration or a
step limit reached after minutes."""

import jax
import numpy as np

from .._errors import InputError
from .._model._model import Model
from ._case import AbstractCase
from ._eom import EOMSystem
from ._guard import MAX_RATE, deflection_bound
from ._integrator import AbstractIntegrator, FixedStep


def _value(x) -> np.ndarray | None:
    """`x` as numpy, or `None` inside a trace."""
    return None if isinstance(x, jax.core.Tracer) else np.asarray(x)


def check_inputs(system: EOMSystem, case: AbstractCase, *, integrator: AbstractIntegrator | None = None, t_out=None,
                 seen: set | None = None) -> None:
    """Raise `InputError` naming the quantity where `case` cannot be flown:
    a duration that is not > 0, a fixed step longer than the case (one not
    > 0 is refused by `FixedStep` itself), output times outside the case,
    a number of the case that is not finite (initial state, gust, schedule, aerodynamic matrices; the model
    itself is checked when it is built or loaded), an initial angular rate
    beyond `MAX_RATE` or an initial elastic deflection larger than the
    aircraft. `seen`: ids of arrays already checked (a sweep's shared ones)."""
    name = case.name
    t_end = _value(case.t_end)
    if t_end is not None and not (np.isfinite(t_end) and t_end > 0):
        raise InputError(f"{name}: duration t_end = {float(t_end):g} s: must be > 0 s and finite")
    if isinstance(integrator, FixedStep) and t_end is not None and integrator.dt > t_end:
        raise InputError(f"dt = {integrator.dt:g} s is longer than the case {name} ({float(t_end):g} s)")
    if t_out is not None and _value(t_out) is not None:
        t = np.asarray(t_out, float)
        if not np.isfinite(t).all() or (np.diff(t) < 0).any() or t.min(initial=0) < 0 or (
                t_end is not None and t.max(initial=0) > t_end * (1 + 1e-12)):
            raise InputError(f"{name}: t_out must be finite, increasing and within 0..{float(t_end):g} s")
    seen = set() if seen is None else seen
    leaves = jax.tree_util.tree_flatten_with_path(case, is_leaf=lambda x: isinstance(x, Model))[0]
    for path, leaf in leaves:
        if isinstance(leaf, Model) or id(leaf) in seen:
            continue
        a = _value(leaf) if isinstance(leaf, (jax.Array, np.ndarray, float)) else None
        if a is None or not np.issubdtype(a.dtype, np.inexact):
            continue
        bad = ~np.isfinite(a)
        if bad.any():
            i = tuple(int(k) for k in np.argwhere(bad)[0])
            where = f"{type(case).__name__}{jax.tree_util.keystr(path)}" + (f"[{', '.join(map(str, i))}]" if i else "")
            raise InputError(f"{name}: {where} = {a[i]}: must be finite")
        seen.add(id(leaf))
    y0 = case.initial_state(system)
    rate = _value(y0.Omega)
    if rate is not None and np.linalg.norm(rate) > MAX_RATE:
        raise InputError(f"{name}: initial angular rate |Omega| = {np.linalg.norm(rate):.4g} rad/s is beyond "
                         f"{float(MAX_RATE):.4g} rad/s (720 deg/s); rates are in rad/s")
    if _value(y0.eta) is not None and y0.eta.size:
        bound = float(deflection_bound(system, y0.eta))
        if bound > float(system.size_m):
            raise InputError(f"{name}: the initial modal coordinates deflect the structure by up to {bound:.4g} m, "
                             f"more than the aircraft's size ({float(system.size_m):.4g} m)")
