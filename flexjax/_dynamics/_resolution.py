"""Output times that resolve a case: how many of `n_out` fall within the
shortest thing the case does.

A case's envelope is the largest of its loads at the output times, so a
peak between two outputs is lost. The events a case knows of are its
gust's length over the airspeed (2 H / V for a 1-cos gust) and the ramps
of its control schedule (and of the pilot's, for a case flown through
control laws); `AbstractCase.event_durations_s` lists them.

Measured (`benchmarks/bench_output_sampling.py`; coarse transport, 12
modes, Mach 0.85 at 6000 m, vertical 1-cos gusts), the worst station's
peak of the incremental loads, relative to the largest peak of that
component over the stations, at the worst phase of the outputs, is lost by

    outputs per gust length      4       8      16
    H = 9 m   (67 ms)         11.9 %   3.0 %   0.7 %
    H = 30 m  (223 ms)        14.5 %   4.0 %   1.0 %
    H = 107 m (796 ms)        17.6 %   5.6 %   1.4 %

`n_out` giving fewer than `MIN_SAMPLES` outputs within the shortest event
(t = 0 and t_end, or one output inside a 9 m gust) is refused: its
envelope would miss the event, not a few percent of it.
`resolving_n_out` gives the count for `SAMPLES` per event (1.4 % at most
above), which the campaign uses, no finer than its integration step. A long
gust's loss is set by the structure's response rather than by the gust:
16 outputs per period of the highest retained mode lose 0.1 % of the
107 m gust's peak.
"""

import math

import jax

from .._errors import InputError

MIN_SAMPLES = 4
SAMPLES = 16
# A case whose numbers are traced (under a user's jit or grad) is checked where they are concrete.
_TRACED = (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError)


def output_spacing_s(case, n_out: int) -> float | None:
    """The spacing [s] of `n_out` output times over the case (`None` when
    its duration is traced)."""
    try:
        return float(case.t_end) / (int(n_out) - 1)
    except _TRACED:
        return None


def shortest_event_s(case) -> float | None:
    """The shortest of the case's events [s], `None` for a case without
    any (a free flight, a steady maneuver) or one whose numbers are traced."""
    try:
        events = [float(e) for e in case.event_durations_s()]
    except _TRACED:
        return None
    events = [e for e in events if e > 0]
    return min(events) if events else None


def resolving_n_out(case, samples: int = SAMPLES, *, step_s: float | None = None) -> int:
    """The number of output times over `[0, t_end]` that puts `samples`
    outputs within the case's shortest event, no finer than `step_s` [s]
    (an integration step); 2 for a case without events."""
    event = shortest_event_s(case)
    if event is None:
        return 2
    spacing = event / samples if step_s is None else max(event / samples, float(step_s))
    return math.ceil(float(case.t_end) / spacing - 1e-9) + 1


def check_resolution(case, n_out: int, where: str) -> None:
    """Refuse `n_out` output times that put fewer than `MIN_SAMPLES` within
    the case's shortest event."""
    event, spacing = shortest_event_s(case), output_spacing_s(case, n_out)
    if event is None or spacing is None or spacing * MIN_SAMPLES <= event * (1 + 1e-9):
        return
    need = resolving_n_out(case, MIN_SAMPLES)
    good = resolving_n_out(case, SAMPLES)
    raise InputError(
        f"{where}: n_out = {n_out} outputs every {spacing * 1e3:.3g} ms do not resolve {case.name}: its shortest "
        f"event lasts {event * 1e3:.3g} ms (a gust's length over the airspeed, or a control ramp), so peaks "
        f"between outputs would be missed. Give n_out >= {need} (at least {MIN_SAMPLES} outputs in it), or "
        f"{good} for peaks within about 1.5 % ({SAMPLES} outputs)")


def check_all(cases, n_out: int, where: str) -> None:
    """`check_resolution` of the case that needs the most outputs (all
    share `n_out`)."""
    if cases:
        check_resolution(max(cases, key=lambda c: resolving_n_out(c, MIN_SAMPLES)), n_out, where)
