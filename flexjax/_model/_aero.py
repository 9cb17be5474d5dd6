"""The aerodynamic part of a model: panels, splines and cached influence matrices."""

import equinox as eqx
import numpy as np

from ._panels import PanelGrid
from ._spline import RigidSpline


class AICTable(eqx.Module):
    """Cached DLM influence matrices at one Mach number: `k_per_m (K,)`
    (panelaero's `omega / U` [1/m]) and `Q (K, P, P)` complex."""

    mach: float = eqx.field(static=True)
    k_per_m: np.ndarray = eqx.field(converter=np.asarray)
    Q: np.ndarray = eqx.field(converter=np.asarray)


class AeroModel(eqx.Module):
    """The aerodynamic part of a model: panels and their splines to the
    structure (`load` for the 1/4-chord points, `control` for the 3/4-chord
    points), reference values `area_m2`, `chord_m`, `span_m`, and cached
    influence matrices `aic` (see `with_aic`)."""

    panels: PanelGrid
    load: RigidSpline
    control: RigidSpline
    area_m2: float = eqx.field(static=True)
    chord_m: float = eqx.field(static=True)
    span_m: float = eqx.field(static=True)
    aic: tuple[AICTable, ...] = ()

    def find_aic(self, mach: float, k_per_m) -> np.ndarray | None:
        """Cached `Q (K, P, P)` for exactly these Mach and frequencies, or None."""
        k, mach = np.asarray(k_per_m, float), float(mach)
        for table in self.aic:
            if table.mach == mach and table.k_per_m.shape == k.shape and np.allclose(table.k_per_m, k, rtol=1e-12, atol=0):
                return table.Q
        return None
