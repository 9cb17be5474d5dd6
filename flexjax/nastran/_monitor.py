"""Monitoring stations from `MONPNT1` with `AECOMP` grid sets (`SET1`).

A station sums the loads of the grids in its component's sets, moved to
its point (`X, Y, Z` in `CP`) and turned into its axes (`CD`, rectangular;
basic for `CD = 0`, so x aft and z up as Nastran reports them).

A set that takes some grids of an RBE2 cluster (an independent grid and the
grids it moves rigidly) and not others is read by one of two rules
(`read_nastran(station_grids=...)`):

- `"set"` (default, Nastran's MONPNT1 and the established loads tools):
  the station counts the set's grids only. The model keeps every grid of
  such a cluster as a grid of its own, moved rigidly by its independent grid
  (`_reduce.lumping`), with its own mass and the boxes splined to it, so its
  loads stand apart.
- `"cluster"`: the model holds the independent grids only, a dependent grid
  counts as its independent grid, and the station takes the whole cluster
  (warned).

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
from ._reduce import carriers, cluster_members

STATION_GRIDS = ("set", "cluster")


def _station_sets(deck):
    """`(MONPNT1 card, its SET1 grid ids)` of every MONPNT1 on a structural
    component; `None` for the grids of one on aerodynamic boxes."""
    for mp in deck.monitor_points:
        if mp.type != "MONPNT1":
            continue
        if mp.comp not in deck.aecomps:
            raise ModelError(f"MONPNT1 {mp.name} field COMP: AECOMP {mp.comp} is not in the deck")
        comp = deck.aecomps[mp.comp]
        if comp.list_type != "SET1":
            yield mp, None
            continue
        yield mp, [g for sid in comp.lists for g in set1_ids(deck, sid, f"AECOMP {mp.comp} field LISTID")]


def kept_grids(deck, dependents, rule: str) -> set[int]:
    """The dependent grids the model keeps as grids of their own: under the
    rule `"set"`, every RBE2-dependent grid of a cluster that a station's
    set cuts (takes some of its grids and not all)."""
    if rule not in STATION_GRIDS:
        raise ValueError(f"station_grids = {rule!r}: must be one of {STATION_GRIDS}")
    if rule == "cluster":
        return set()
    clusters = cluster_members(dependents)
    cluster_of = {d: n for n, members in clusters.items() for d in members}
    kept: set[int] = set()
    for _, grids in _station_sets(deck):
        chosen = set(grids or ())
        for n in {cluster_of.get(g, g) for g in chosen if g in cluster_of or g in clusters}:
            members = [n, *clusters[n]]
            if not chosen.issuperset(members):
                kept.update(clusters[n])
    return kept


def stations(deck, grid_ids, dependents, model_rows, shift, names) -> Stations | None:
    """The MONPNT1 stations on the model grids (`model_rows` of the deck's
    grids; `carriers` maps a grid outside them to its independent grid)."""
    grid_ids = np.asarray(grid_ids)
    row = {int(g): i for i, g in enumerate(grid_ids)}
    carrier = carriers(grid_ids, dependents, model_rows)
    model_ids = grid_ids[model_rows]
    # The dependent grids that ride on another model grid (not kept apart).
    riders = [g for g, (_, _, n) in dependents.items() if n is not None and model_ids[carrier[row[g]]] != g]
    points, axes, masks, labels = [], [], [], []
    for mp, grids in _station_sets(deck):
        what = f"MONPNT1 {mp.name}"
        if grids is None:
            warnings.warn(f"{what}: AECOMP {mp.comp} lists {deck.aecomps[mp.comp].list_type} (aerodynamic boxes); "
                          "skipped, flexjax stations sum structural grid loads", stacklevel=3)
            continue
        mask, spread = np.zeros(len(model_rows)), []
        for g in grids:
            if g not in row:
                raise ModelError(f"AECOMP {mp.comp} ({what}): grid {g} is not a GRID of the deck")
            if carrier[row[g]] < 0:
                # An RBE3 reference grid passes its loads to the RBE3's grids.
                card, eid, _ = dependents[g]
                onto = [int(h) for group in deck.rigid_elements[eid].Gijs for h in group]
                warnings.warn(f"{what}: grid {g} is the reference grid of {card} {eid}; the station counts "
                              f"the RBE3's grids {onto[:6]}", stacklevel=3)
                spread += onto
                continue
            mask[carrier[row[g]]] = 1.0
        # A cluster cut by the set but not kept apart (the rule "cluster") is counted whole.
        chosen = set(grids)
        split = sorted(int(g) for g in (*model_ids[mask > 0].tolist(), *riders)
                       if mask[carrier[row[int(g)]]] > 0 and int(g) not in chosen)
        if split:
            warnings.warn(f"{what}: its set cuts through an RBE2 cluster: grids {split[:5]} are outside the set, "
                          "but the cluster moves as one, so their loads are counted (read_nastran("
                          "station_grids='set') counts the set's grids only)", stacklevel=3)
        mask[carrier[np.array([row[h] for h in spread], dtype=np.int64)]] = 1.0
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
