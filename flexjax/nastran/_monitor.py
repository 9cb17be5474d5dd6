"""Monitoring stations from `MONPNT1` with `AECOMP` grid sets (`SET1`).

A station sums the loads of the grids in its component's sets, moved to
its point (`X, Y, Z` in `CP`) and turned into its axes (`CD`, rectangular;
basic for `CD = 0`, so x aft and z up as Nastran reports them). flexjax's
loads live on the independent grids: a grid of the set that an RBE2 makes
dependent counts as its independent grid, so a set that cuts through an
RBE2 cluster takes the whole cluster (the grids' loads cannot be split
once the cluster moves rigidly); the import warns when that happens.
Monitor points on aerodynamic components (`AECOMP` of `CAERO`/`AELIST`)
monitor aerodynamic loads only and are skipped with a warning. An RBE3
reference grid in a set passes its loads to the RBE3's grids, which the
station then counts (with a warning).
"""

import warnings

import jax.numpy as jnp
import numpy as np

from .._errors import ModelError
from .._model._stations import Stations
from ._deck import BASIC_TO_BODY, coordinate_axes, set1_ids, to_basic
from ._reduce import independent_of


def stations(deck, grid_ids, dependents, indep_rows, shift, names) -> Stations | None:
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    col = {int(i): k for k, i in enumerate(indep_rows)}
    points, axes, masks, labels = [], [], [], []
    for mp in deck.monitor_points:
        if mp.type != "MONPNT1":
            continue
        what = f"MONPNT1 {mp.name}"
        if mp.comp not in deck.aecomps:
            raise ModelError(f"{what} field COMP: AECOMP {mp.comp} is not in the deck")
        comp = deck.aecomps[mp.comp]
        if comp.list_type != "SET1":
            warnings.warn(f"{what}: AECOMP {mp.comp} lists {comp.list_type} (aerodynamic boxes); "
                          "skipped, flexjax stations sum structural grid loads", stacklevel=3)
            continue
        grids = [g for sid in comp.lists for g in set1_ids(deck, sid, f"AECOMP {mp.comp} field LISTID")]
        mask = np.zeros(len(indep_rows))
        for g in grids:
            if g not in row:
                raise ModelError(f"AECOMP {mp.comp} ({what}): grid {g} is not a GRID of the deck")
            if g in dependents and dependents[g][2] is None:
                # An RBE3 reference grid passes its loads to the RBE3's grids.
                card, eid, _ = dependents[g]
                spread = [int(h) for group in deck.rigid_elements[eid].Gijs for h in group]
                warnings.warn(f"{what}: grid {g} is the reference grid of {card} {eid}; the station counts "
                              f"the RBE3's grids {spread[:6]}", stacklevel=3)
                for h in spread:
                    mask[col[row[independent_of(dependents, h)]]] = 1.0
                continue
            mask[col[row[independent_of(dependents, g)]]] = 1.0
        touched = {independent_of(dependents, g) for g in grids if dependents.get(g, (0, 0, 1))[2] is not None}
        rigid = [g for g, (_, _, n) in dependents.items() if n is not None]
        chosen = set(grids)
        split = sorted(g for g in touched.union(rigid) if independent_of(dependents, g) in touched and g not in chosen)
        if split:
            warnings.warn(f"{what}: its set cuts through an RBE2 cluster: grids {split[:5]} are outside the set, "
                          "but the cluster moves as one, so their loads are counted", stacklevel=3)
        point = BASIC_TO_BODY @ to_basic(deck, mp.cp, mp.xyz, f"{what} field CP") + shift
        _, R = coordinate_axes(deck, mp.cd, f"{what} field CD")
        points.append(point)
        axes.append((BASIC_TO_BODY @ R).T)  # rows: the station's axes in body axes
        masks.append(mask)
        labels.append(names.get(f"MONPNT1 {mp.name}", mp.name))
    if not labels:
        return None
    return Stations(jnp.asarray(np.array(points)), jnp.asarray(np.array(axes)), jnp.asarray(np.array(masks)),
                    tuple(labels))
