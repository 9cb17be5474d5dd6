"""Loads envelopes: extremes of every station load component over cases and
times, with the correlated loads at each extreme."""

import numpy as np


def envelope(station_loads: np.ndarray, time: np.ndarray, station_names, valid=None, load_factor=None) -> dict:
    """Envelope of station loads `(C, T, S, 6)` over all cases and times.

    **Returns:** per station and component, for "max" and "min": `value (S, 6)`,
    `case (S, 6)`, `time (S, 6)` [s], the `correlated (S, 6, 6)` loads of all
    six components at that instant (the critical one on the diagonal) and,
    given `load_factor (C, T, 3)`, the `load_factor (S, 6, 3)` (n_x, n_y,
    n_z) at that instant.
    """
    S = np.asarray(station_loads, float)
    if valid is not None:
        S = np.where(np.asarray(valid, bool)[:, None, None, None], S, np.nan)
    C, T, n_s, _ = S.shape
    flat = np.moveaxis(S, (0, 1), (2, 3)).reshape(n_s, 6, C * T)  # (S, 6, C*T)
    out = {"station_names": tuple(station_names)}
    for kind, pick in (("max", np.nanargmax), ("min", np.nanargmin)):
        arg = pick(flat, axis=2)  # (S, 6)
        case, t_idx = np.unravel_index(arg, (C, T))
        s_idx = np.arange(n_s)[:, None]
        out[kind] = {
            "value": flat[s_idx, np.arange(6)[None, :], arg],
            "case": case,
            "time": np.asarray(time)[case, t_idx],
            "correlated": S[case, t_idx, s_idx, :],
        }
        if load_factor is not None:
            out[kind]["load_factor"] = np.asarray(load_factor, float)[case, t_idx]
    return out
