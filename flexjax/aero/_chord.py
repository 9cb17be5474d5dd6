"""The wing's mean aerodynamic chord, from the panels: the reference a
loads or flight engineer states a c.g. in (per cent of the MAC),

    MAC = sum c_s^2 w_s / sum c_s w_s,    x_LE,MAC = sum x_LE,s c_s w_s / sum c_s w_s,

over the wing's spanwise strips `s` (chord `c_s`, width `w_s` across the
span, leading edge `x_LE,s`). The static margin, which needs the equations
of motion's system for a coefficient database, is
`flexjax.cases.longitudinal_stability`.
"""

import numpy as np

from .._model._model import Model


def wing_panels(model: Model, surfaces=None) -> np.ndarray:
    """Rows of the wing's panels: the surfaces named in `surfaces`, by default
    those whose name contains "wing", else the largest horizontal surface."""
    p = model.aero.panels
    names = p.surface_names
    if surfaces is None:
        surfaces = [n for n in names if "wing" in n.lower()]
    if not surfaces:
        horizontal = np.abs(np.asarray(p.normal)[:, 2]) > 0.5
        area = [float(np.asarray(p.area)[(np.asarray(p.surface) == k) & horizontal].sum()) for k in range(len(names))]
        surfaces = [names[int(np.argmax(area))]]
    unknown = [s for s in surfaces if s not in names]
    if unknown:
        raise ValueError(f"no surface {unknown[0]!r}; the model has {names}")
    return np.flatnonzero(np.isin(np.asarray(p.surface), [names.index(s) for s in surfaces]))


def mean_aerodynamic_chord(model: Model, surfaces=None) -> tuple[float, float]:
    """`(MAC [m], x of its leading edge [m, body axes])` of the wing panels."""
    p = model.aero.panels
    rows = wing_panels(model, surfaces)
    corners = np.asarray(p.corners)[rows]
    # A strip: the panels between the same two spanwise edges (same y of corners 1 and 4).
    key = np.round(np.stack([corners[:, 0, 1], corners[:, 3, 1], corners[:, 0, 2], corners[:, 3, 2]], 1), 6)
    _, strip = np.unique(key, axis=0, return_inverse=True)
    strip = strip.reshape(-1)
    n = strip.max() + 1
    chord = np.bincount(strip, np.asarray(p.chord)[rows], n)
    width = np.abs(corners[:, 3, 1] - corners[:, 0, 1])
    width = np.bincount(strip, width, n) / np.bincount(strip, minlength=n)
    x_le = np.full(n, -np.inf)
    np.maximum.at(x_le, strip, corners[:, [0, 3], 0].mean(axis=1))
    weight = chord * width
    return float(np.sum(chord * weight) / np.sum(weight)), float(np.sum(x_le * weight) / np.sum(weight))
