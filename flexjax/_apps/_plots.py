"""Figures of loads envelopes and sizing results: spanwise envelopes,
correlated-load ("potato") plots, sizing history and distributions.

Figures are `matplotlib.figure.Figure` objects made without pyplot, so no
global backend is switched and nothing stays open: with a `path` each is
written to a PNG file (the path is returned), without one the figure is
returned (a notebook shows it).
"""

import pathlib

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from scipy.spatial import ConvexHull

from flexjax.loads import COMPONENTS


def subplots(*shape, figsize, **kwargs):
    """A `Figure` and its axes, like `pyplot.subplots` but without pyplot."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*shape, **kwargs)


def _finish(fig, path):
    """Save to `path` (returns the path), or return the figure (`path=None`)."""
    if path is None:
        return fig
    fig.savefig(path, dpi=110)
    return pathlib.Path(path)


def spanwise_envelope(env: dict, station_y: np.ndarray, stations: list[int], path, components=(2, 3)):
    """Max/min envelope of `components` (default Fz, Mx) along the stations
    (e.g. one wing, root to tip) at their y [m]."""
    fig, ax = subplots(1, len(components), figsize=(5.5 * len(components), 4))
    ax = np.atleast_1d(ax)
    scale = {c: (1e3, "kN") if c < 3 else (1e3, "kN m") for c in components}
    for a, c in zip(ax, components):
        div, unit = scale[c]
        a.plot(station_y, env["max"]["value"][stations, c] / div, "o-", label="max")
        a.plot(station_y, env["min"]["value"][stations, c] / div, "v-", label="min")
        a.set_xlabel("station y [m]")
        a.set_ylabel(f"{COMPONENTS[c]} [{unit}]")
        a.grid(alpha=0.3)
        a.legend()
    fig.suptitle("spanwise loads envelope over all cases and times")
    fig.tight_layout()
    return _finish(fig, path)


def correlated_loads(station_loads: np.ndarray, station: int, name: str, pair: tuple[int, int], path, valid=None):
    """The 2-D correlated-load envelope ("potato") of one station: every
    (case, time) point of the component pair, their convex hull, and the
    extremes of each component."""
    S = np.asarray(station_loads)
    if valid is not None:
        S = S[np.asarray(valid, bool)]
    pts = S[:, :, station, list(pair)].reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)] / 1e3
    hull = ConvexHull(pts)
    fig, ax = subplots(figsize=(5.5, 4.5))
    ax.plot(pts[:, 0], pts[:, 1], ".", ms=1.5, alpha=0.3, color="0.5")
    ring = np.append(hull.vertices, hull.vertices[0])
    ax.plot(pts[ring, 0], pts[ring, 1], "-", color="C0", lw=1.5, label="convex hull")
    for k in (0, 1):
        for pick in (np.argmax, np.argmin):
            i = pick(pts[:, k])
            ax.plot(*pts[i], "o", color="C3", ms=4)
    unit = lambda c: "kN" if c < 3 else "kN m"
    ax.set_xlabel(f"{COMPONENTS[pair[0]]} [{unit(pair[0])}]")
    ax.set_ylabel(f"{COMPONENTS[pair[1]]} [{unit(pair[1])}]")
    ax.set_title(f"correlated loads at {name}")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return _finish(fig, path)


def sizing_history(result, path=None):
    """Wing mass and largest stress ratio per SLSQP iteration."""
    h = result.history
    fig, ax = subplots(1, 2, figsize=(11, 4))
    it = np.arange(len(h["wing_mass_kg"]))
    ax[0].plot(it, np.asarray(h["wing_mass_kg"]) / 1e3, "o-")
    ax[0].set_ylabel("wing structural mass [t]")
    ax[1].plot(it, h["max_ratio"], "o-")
    ax[1].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[1].set_ylabel("largest KS stress ratio [-]")
    for a in ax:
        a.set_xlabel("iteration")
        a.grid(alpha=0.3)
    fig.suptitle("wing sizing against the gust envelope (SLSQP, JAX gradients)")
    fig.tight_layout()
    return _finish(fig, path)


def sizing_distribution(result, edges_y: np.ndarray, EI_Nm2: np.ndarray, path=None):
    """Thickness factors, out-of-plane bending stiffness and stress ratios
    along the span, start against result; `edges_y (K+1,)` [m] segment ends,
    root to tip (the stations are at the inboard ends)."""
    fig, ax = subplots(1, 3, figsize=(15, 4))
    edges_y = np.asarray(edges_y)
    station_y = edges_y[:-1]
    ax[0].stairs(result.x0, edges_y, label="start")
    ax[0].stairs(result.x, edges_y, label="sized")
    ax[0].set_ylabel("thickness factor x [-]")
    EI_Nm2 = np.asarray(EI_Nm2)
    ax[1].semilogy(station_y, EI_Nm2 * result.x0, "o-", label="start")
    ax[1].semilogy(station_y, EI_Nm2 * result.x, "s-", label="sized")
    ax[1].set_ylabel("out-of-plane EI [N m^2]")
    ax[2].plot(station_y, result.ratio0, "o-", label="start")
    ax[2].plot(station_y, result.ratio_max, "s-", label="sized (true max)")
    ax[2].axhline(1.0, color="k", lw=0.8, ls="--")
    ax[2].set_ylabel("stress ratio |M_b| / (Z sigma_allow) [-]")
    for a in ax:
        a.set_xlabel("station y [m]")
        a.grid(alpha=0.3)
        a.legend()
    fig.suptitle(f"wing mass {result.wing_mass0_kg / 1e3:.2f} t -> {result.wing_mass_kg / 1e3:.2f} t")
    fig.tight_layout()
    return _finish(fig, path)


def planform(model, path=None):
    """Top view of a model: panels (control surfaces coloured), structural
    grids, the spline arms from each panel's load point to its grid, and the
    monitoring stations; body axes (x forward up the page, y to starboard
    to the right)."""
    fig, ax = subplots(1, 1, figsize=(8, 7))
    pos = np.asarray(model.structure.position)
    if model.aero is not None:
        p = model.aero.panels
        corners = np.asarray(p.corners)[..., [1, 0]]  # (y, x): y to the right, x up
        controlled = np.asarray(p.control_panels).sum(axis=0) > 0
        ax.add_collection(PolyCollection(corners, facecolors=np.where(controlled[:, None], [[0.95, 0.6, 0.3, 0.8]],
                                                                     [[0.75, 0.85, 0.95, 0.6]]),
                                         edgecolors="0.4", linewidths=0.3))
        load = np.asarray(p.load_point)
        grid = pos[np.asarray(model.aero.load.grid)]
        ax.add_collection(LineCollection(np.stack([load[:, [1, 0]], grid[:, [1, 0]]], axis=1), colors="0.6",
                                         linewidths=0.3))
    ax.plot(pos[:, 1], pos[:, 0], "k.", ms=4, label=f"grids ({len(pos)})")
    if model.stations is not None:
        st = np.asarray(model.stations.point)
        ax.plot(st[:, 1], st[:, 0], "r+", ms=7, label=f"stations ({len(st)})")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("y [m] (starboard)")
    ax.set_ylabel("x [m] (forward)")
    ax.legend(loc="lower left")
    ax.set_title(f"{model.name}: panels (control surfaces orange), grids, spline arms")
    fig.tight_layout()
    return _finish(fig, path)


def mode_shapes(model, modes=(0, 1, 2, 3), path=None):
    """Front view (y, z) of the grids, undeformed and in each mode, scaled so
    that the largest translation is 10 % of the span."""
    modes = list(modes)
    fig, ax = subplots(1, len(modes), figsize=(4.2 * len(modes), 3.6), squeeze=False)
    pos = np.asarray(model.structure.position)
    span = float(np.ptp(pos[:, 1])) or 1.0
    shapes = np.asarray(model.modes.shapes)
    for a, k in zip(ax[0], modes):
        t = shapes[:, :3, k]
        scale = 0.1 * span / max(float(np.abs(t).max()), 1e-300)
        a.plot(pos[:, 1], -pos[:, 2], ".", color="0.7", ms=4)
        deformed = pos + scale * t
        a.plot(deformed[:, 1], -deformed[:, 2], "b.", ms=5)
        a.set_title(f"mode {k + 1}: {float(model.modes.frequency_hz[k]):.3f} Hz")
        a.set_xlabel("y [m]")
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
    ax[0][0].set_ylabel("height -z [m]")
    fig.tight_layout()
    return _finish(fig, path)


def flutter_diagram(result, path=None, *, modes=None, v_d: float | None = None):
    """V-g and V-f diagrams of a `flexjax.Flutter` sweep: `g = -2 zeta`
    (positive: unstable) and the damped frequency [Hz] of each tracked mode
    over airspeed [m/s], the crossings marked, and 1.15 V_D where `v_d` is
    given (CS 25.629)."""
    fig, (top, bottom) = subplots(2, 1, figsize=(7, 7), sharex=True)
    modes = range(result.eigenvalue.shape[1]) if modes is None else modes
    for a in modes:
        top.plot(result.airspeed, result.g[:, a], "-", label=f"mode {a}")
        bottom.plot(result.airspeed, result.frequency_hz[:, a], "-")
    for i, c in enumerate(result.crossings):
        top.plot(c["speed_m_s"], 0.0, "kx", ms=9)
        bottom.plot(c["speed_m_s"], c["frequency_hz"], "kx", ms=9)
        if i == 0:  # the lowest
            top.annotate(f"{c['kind']} {c['speed_m_s']:.0f} m/s, {c['frequency_hz']:.2f} Hz", (c["speed_m_s"], 0.0),
                         textcoords="offset points", xytext=(-60, 10), fontsize=8)
    if v_d is not None:
        for axis in (top, bottom):
            axis.axvline(1.15 * v_d, color="grey", ls="--", lw=1)
        top.annotate("1.15 V_D", (1.15 * v_d, top.get_ylim()[1]), fontsize=8, va="top")
    top.axhline(0.0, color="k", lw=0.8)
    top.set_ylabel("g = -2 zeta")
    top.legend(fontsize=7, ncol=2)
    bottom.set_ylabel("frequency [Hz]")
    bottom.set_xlabel("airspeed [m/s]")
    fig.tight_layout()
    return _finish(fig, path)


def turbulence_spectra(result, names, path=None):
    """Output PSDs per unit intensity of a `flexjax.Turbulence` result at the
    outputs `names`, with their A-bar and N0."""
    fig, ax = subplots(figsize=(7, 4.5))
    for name in names:
        i = result.names.index(name)
        ax.loglog(result.omega / (2 * np.pi), result.psd[:, i] * 2 * np.pi,
                  label=f"{name}: A {result.a_bar[i]:.3g}, N0 {result.n0_hz[i]:.2f} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD per unit intensity [unit^2 / Hz]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _finish(fig, path)


def spanwise_a_bar(result, stations: list[str], y, path=None, components=("Fz", "Mx", "My")):
    """A-bar of `components` along `stations` (e.g. one wing, root to tip) at their y [m]."""
    fig, ax = subplots(1, len(components), figsize=(4.5 * len(components), 3.8))
    ax = np.atleast_1d(ax)
    for a, c in zip(ax, components):
        a.plot(y, [result.a_bar[result.names.index(f"{s}.{c}")] / 1e3 for s in stations], "o-")
        a.set_xlabel("y [m]")
        a.set_ylabel(f"A-bar {c} [k{'N' if c.startswith('F') else 'N m'} per m/s]")
    fig.tight_layout()
    return _finish(fig, path)
