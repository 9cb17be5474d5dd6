"""Figures of loads envelopes: spanwise envelopes and correlated-load
("potato") plots. matplotlib, written to PNG files."""

import pathlib

import numpy as np

from .loads._stations import COMPONENTS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def spanwise_envelope(env: dict, station_y: np.ndarray, stations: list[int], path, components=(2, 3)):
    """Max/min envelope of `components` (default Fz, Mx) along the stations
    (e.g. one wing, root to tip) at their y [m]."""
    plt = _plt()
    fig, ax = plt.subplots(1, len(components), figsize=(5.5 * len(components), 4))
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pathlib.Path(path)


def correlated_loads(station_loads: np.ndarray, station: int, name: str, pair: tuple[int, int], path, valid=None):
    """The 2-D correlated-load envelope ("potato") of one station: every
    (case, time) point of the component pair, their convex hull, and the
    extremes of each component."""
    from scipy.spatial import ConvexHull

    plt = _plt()
    S = np.asarray(station_loads)
    if valid is not None:
        S = S[np.asarray(valid, bool)]
    pts = S[:, :, station, list(pair)].reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)] / 1e3
    hull = ConvexHull(pts)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pathlib.Path(path)
