"""Aerodynamic influence coefficients from panelaero (VLM and DLM).

`Delta cp_j = Q_jj w_j`: pressure coefficient on panel j (force along its
normal `q A_j Delta cp_j n_j`) from the normalwash `w_j` (relative airflow
through the panel along its normal, over the airspeed) at the control
points.

panelaero's conventions, contained here: its axes are x aft, y right, z up
(the body frame turned 180 deg about y); its reduced frequency is
`k = omega / V` [1/m] (not Nastran's `omega c/2 / V`); `VLM.calc_Gamma` and
the induced-velocity routine scale their input grid in place (so a fresh
copy is passed); importing `panelaero.DLM` sets numpy's global error state
to "ignore" (restored here, and the DLM runs inside a local `np.errstate`).
"""

from concurrent.futures import ThreadPoolExecutor

import equinox as eqx
import numpy as np

from .._devices import cpu_cores
from .._model._aero import AICTable
from .._model._model import Model
from .._model._panels import PanelGrid
from ._cache import cached, entry_key

_saved = np.geterr()  # importing panelaero.DLM sets numpy's global error state to "ignore": restored
from panelaero import DLM, VLM  # noqa: E402

np.seterr(**_saved)

_TO_AERO = np.array([-1.0, 1.0, -1.0])


# Panel positions are handed to panelaero relative to the grid's own corner and rounded to this [m]: the
# influence coefficients depend only on differences of positions, so the same panels placed about another
# origin (the body axes sit at each mass case's c.g.) give the same inputs bit for bit, and one entry of the
# on-disk cache serves every mass case and c.g. variant. A nanometre is far below any panel's size.
POSITION_RESOLUTION_M = 1e-9


def aerogrid(panels: PanelGrid) -> dict:
    """panelaero's `aerogrid` dict for the panels, in its axes, with the
    positions measured from the grid's smallest corner coordinates
    (rounded to `POSITION_RESOLUTION_M`)."""
    origin = (np.asarray(panels.corners) * _TO_AERO).reshape(-1, 3).min(axis=0)

    def at(points):  # in panelaero's axes, from the origin, on the resolution
        return np.round((np.asarray(points) * _TO_AERO - origin) / POSITION_RESOLUTION_M) * POSITION_RESOLUTION_M

    p1, p2, p3, p4 = np.moveaxis(at(panels.corners), 1, 0)
    l_m = 0.5 * ((p2 - p1) + (p3 - p4))
    b1 = p4 - p1
    return {
        "offset_j": at(panels.control_point),
        "offset_l": at(panels.load_point),
        "offset_k": p1 + 0.5 * l_m + 0.5 * b1,
        "offset_P1": p1 + 0.25 * (p2 - p1),
        "offset_P3": p4 + 0.25 * (p3 - p4),
        "N": np.asarray(panels.normal) * _TO_AERO,
        "A": np.asarray(panels.area).copy(),
        "l": np.asarray(panels.chord).copy(),
        "n": panels.n_panels,
    }


def vlm_aic(panels: PanelGrid, mach: float) -> np.ndarray:
    """Steady VLM influence matrix `Q_jj` (P, P) at Mach `mach`."""
    if not 0.0 <= mach < 1.0:
        raise ValueError(f"mach = {mach}: the VLM/DLM are subsonic, 0 <= mach < 1")
    grid = aerogrid(panels)  # hashed before panelaero scales it in place
    return cached("vlm", entry_key("vlm", _arrays(grid), mach), lambda: VLM.calc_Qjj(grid, mach)[0])


def dlm_aic(panels: PanelGrid, mach: float, k_per_m, *, workers: int | None = None) -> np.ndarray:
    """Unsteady DLM influence matrices `Q_jj(k)` (K, P, P), complex, at Mach
    `mach` and reduced frequencies `k = omega / V` [1/m]; `k = 0` gives the VLM.

    The frequencies are shared among `workers` threads (default: one per
    core this process may use): panelaero's kernels are numpy array
    operations, which release the GIL, and each frequency's matrix is
    independent, so the result is the same on any number of threads.

    Computed once per panels, Mach number and frequencies: later calls read
    the on-disk cache (`flexjax/aero/_cache.py`; `FLEXJAX_AERO_CACHE=off`
    bypasses it)."""
    if not 0.0 <= mach < 1.0:
        raise ValueError(f"mach = {mach}: the VLM/DLM are subsonic, 0 <= mach < 1")
    k = np.atleast_1d(np.asarray(k_per_m, float))
    return cached("dlm", dlm_key(panels, mach, k), lambda: _dlm_threads(panels, mach, k, workers))


def dlm_key(panels: PanelGrid, mach: float, k_per_m) -> str:
    """The cache key of `dlm_aic(panels, mach, k_per_m)`: what determines
    the matrices, without computing or reading them."""
    return entry_key("dlm", _arrays(aerogrid(panels)), mach, np.atleast_1d(np.asarray(k_per_m, float)))


def _arrays(grid: dict) -> dict:
    """The arrays of panelaero's aerogrid (its inputs), for the cache key."""
    return {name: value for name, value in grid.items() if name != "n"}


def _dlm_threads(panels: PanelGrid, mach: float, k: np.ndarray, workers: int | None) -> np.ndarray:
    n = max(1, min(k.size, cpu_cores() if workers is None else int(workers)))
    if n == 1:
        return _dlm(DLM, panels, mach, k)
    share = [np.arange(i, k.size, n) for i in range(n)]  # interleaved: k = 0 (the VLM) is cheap
    # numpy 1.x keeps one global count of threads with a non-default error state, and reads a thread's own
    # only while it is positive: held here as well, a worker that finishes first cannot switch off the
    # others' "ignore" (a reset to the default in a thread lowers the count).
    with np.errstate(all="ignore"), ThreadPoolExecutor(n) as pool:
        parts = list(pool.map(lambda idx: _dlm(DLM, panels, mach, k[idx]), share))
    q = np.empty((k.size,) + parts[0].shape[1:], parts[0].dtype)
    for idx, part in zip(share, parts):
        q[idx] = part
    return q


def _dlm(DLM, panels: PanelGrid, mach: float, k: np.ndarray) -> np.ndarray:
    # A fresh grid per call (panelaero scales its input in place), and the error state set in this thread.
    with np.errstate(all="ignore"):
        return DLM.calc_Qjjs(aerogrid(panels), [mach], k)[0]


def with_aic(model: Model, mach: float, k_per_m) -> Model:
    """The model with DLM influence matrices at `mach` and `k_per_m` [1/m]
    computed (panelaero) and cached in `model.aero.aic`, so that
    `save_model` stores them and `fit_model_rfa` reuses them."""
    if model.aero.find_aic(mach, k_per_m) is not None:
        return model
    table = AICTable(float(mach), np.asarray(k_per_m, float), dlm_aic(model.aero.panels, mach, k_per_m))
    return eqx.tree_at(lambda m: m.aero.aic, model, model.aero.aic + (table,))
