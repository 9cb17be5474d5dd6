"""Fitted RFAs in the model file, beside the DLM matrices they come from:

    /aero/rfa/<i>/{A0 (R,P), A1 (R,I), A, poles, k_reduced (K,), error (K,),
                   basis (P,m) and lag_inputs (n,m) for input states}

(`A (L,R,P)` and `poles (L,)` for row states; `A (R,n)` and `poles (n,)`
for the minimum-state input states. A file written before the
minimum-state form, with `A (L,R,m)` per pole and input direction, loads as
that form's special case.)
                   attributes mach, semichord_m, rows ("nodal" | "generalised")

The grid rows of a nodal RFA do not depend on the mode shapes: `load_rfa`
projects them on the modes of the model it is given. A generalised-row RFA
holds the mode shapes it was fitted with and is refused for a model whose
coordinate count differs.
"""

import os

import h5py
import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from .._files import open_for_writing, replaced_group
from .._model._model import Model
from ._forces import AeroSystem
from ._model_rfa import project_nodal_rfa
from ._rfa import RationalApproximation


def save_rfa(path: str | os.PathLike, rfa: RationalApproximation, mach: float) -> None:
    """Add `rfa`, fitted at Mach `mach`, to the model file at `path` (one per
    Mach number and row kind: an existing one is replaced)."""
    rows = "generalised" if rfa.projection is None else "nodal"
    with open_for_writing(path) as f:
        group = f.require_group("aero/rfa")
        old = [k for k in group if not k.endswith(".partial") and group[k].attrs["rows"] == rows
               and np.isclose(group[k].attrs["mach"], mach, rtol=0, atol=1e-9)]
        key = old[0] if old else str(max((int(k) for k in group if k.isdigit()), default=-1) + 1)
        with replaced_group(group, key) as g:  # the previous fit stays until this one is complete
            g.attrs.update(mach=float(mach), semichord_m=float(rfa.semichord_m), rows=rows)
            inputs = () if rfa.basis is None else ("basis", "lag_inputs")
            for name in ("A0", "A1", "A", "poles", "k_reduced", "error") + inputs:
                g.create_dataset(name, data=np.asarray(getattr(rfa, name), dtype=np.float64))


def load_rfa(path: str | os.PathLike, model: Model, system: AeroSystem, *, nodal: bool = True
             ) -> RationalApproximation:
    """The RFA stored in the model file at `path` for `system`'s Mach number
    (nodal rows unless `nodal=False`), ready for `UnsteadyAerodynamics` on
    `model`. Raises `ModelError` where the file has none or it does not fit
    the model's panels, grids or coordinates."""
    mach, rows = float(system.mach), "nodal" if nodal else "generalised"
    with h5py.File(path, "r") as f:
        group = f.get("aero/rfa")
        keys = [] if group is None else [k for k in group if k.isdigit() and group[k].attrs["rows"] == rows
                                         and np.isclose(group[k].attrs["mach"], mach, rtol=0, atol=1e-9)]
        if not keys:
            raise ModelError(f"{path}: aero/rfa holds no {rows} RFA at Mach {mach:g}; fit one "
                             "(flexjax.aero.fit_model_rfa) and store it with flexjax.aero.save_rfa")
        g = group[keys[0]]
        data = {k: np.asarray(g[k][()]) for k in g}
        semichord = float(g.attrs["semichord_m"])
    where = f"{path}: aero/rfa/{keys[0]}"
    n_rows = 6 * model.n_grids if nodal else 6 + model.n_modes
    if data["A0"].shape != (n_rows, system.Q.shape[0]):
        raise ModelError(f"{where}/A0 has shape {data['A0'].shape}, the model needs ({n_rows}, "
                         f"{system.Q.shape[0]}) ({rows} rows x panels)")
    A, poles, E = data["A"], data["poles"], data.get("lag_inputs")
    if "basis" in data and E is None:  # Roger's form per pole and input direction
        L, _, m = A.shape
        A, poles, E = np.concatenate(list(A), axis=1), np.repeat(poles, m), np.tile(np.eye(m), (L, 1))
    rfa = RationalApproximation(
        jnp.asarray(data["A0"]), jnp.asarray(data["A1"]), jnp.asarray(A), jnp.asarray(poles), semichord,
        data["k_reduced"], data["error"], basis=None if "basis" not in data else jnp.asarray(data["basis"]),
        lag_inputs=None if E is None else jnp.asarray(E))
    return rfa.with_projection(None, system) if not nodal else project_nodal_rfa(rfa, model, system)
