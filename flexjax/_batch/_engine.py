"""The one batch engine: items of one structure (cases with their systems,
trims, stations) stacked by content, and one function mapped over them.

`Stacked.of(items)` flattens every item and keeps each leaf column once per
distinct value: a leaf every item shares (a condition's aerodynamic
matrices, the same system for all) stays one unbatched array; a leaf that
differs is kept as its distinct values `(U, ...)` and each item's index
into them. Distinct means by content (a hash of dtype, shape and bytes),
not by object identity, so items built apart from equal inputs share their
arrays, and nothing has to be kept alive or stripped for the grouping to
hold. A campaign of thousands of cases over tens of conditions holds tens
of copies of each condition's matrices, not thousands.

`Stacked.gather(items)` gives the leaves of some items (each per-item leaf
gathered on the host, `(M, ...)`; each shared leaf once), and
`map_items(fn, spec, leaves, M)` evaluates `fn(item)` for them with one
`vmap`. The compiled function's inputs depend on the number of items
mapped at once and on which leaves the items share, not on how many
distinct values they hold, so a model compiles once per chunk size for
cases of one kind (a set of cases that happen to share a value, e.g. gusts
of one gradient, compiles its own). `flexjax.sweep` gathers and maps chunk by
chunk (the shared leaves placed on every device once, the chunk's sharded
over them); `flexjax.LoadsProblem` and `flexjax.linearize_many` map all
their items at once.
"""

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import numpy as np


def digest(x) -> bytes:
    """A content hash of one leaf: dtype, shape and bytes of an array, the
    `repr` of anything else (static values, `None`)."""
    h = hashlib.blake2b(digest_size=16)
    if isinstance(x, jax.Array | np.ndarray | np.generic | float | int | bool | complex):
        a = np.ascontiguousarray(np.asarray(x))
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    else:
        h.update(repr(x).encode())
    return h.digest()


@dataclasses.dataclass(frozen=True)
class Stacked:
    """Items of one pytree structure, each leaf column stacked by content
    (host-side bookkeeping; what is traced are `columns` and `rows`).

    `columns[j]` is the leaf itself where every item holds the same one
    (`index[j]` is `None`), else the distinct values `(U_j, ...)` with
    `index[j] (N,)` each item's row into them. `n` items.
    """

    columns: list
    index: tuple
    treedef: object
    n: int

    @classmethod
    def of(cls, items: Sequence, what: str = "item") -> "Stacked":
        """Stack `items` (pytrees of one structure); `what` names them in
        the error raised when one has another structure."""
        flat = [jax.tree_util.tree_flatten(item) for item in items]
        if not flat:
            raise ValueError(f"no {what}s to stack")
        leaves0, tree0 = flat[0]
        for i, (_, tree) in enumerate(flat[1:], 1):
            if tree != tree0:
                raise ValueError(f"{what} {i} has a different structure from {what} 0 (kind, load model or "
                                 "static fields)")
        columns, index = [], []
        known: dict[int, bytes] = {}  # digests of the leaves of this call (alive until it returns)
        for j in range(len(leaves0)):
            rows: dict[bytes, int] = {}  # digest -> row, in first-seen order
            distinct, position = [], np.empty(len(flat), np.int64)
            for i, (leaves, _) in enumerate(flat):
                x = leaves[j]
                key = known.get(id(x))
                if key is None:
                    key = known[id(x)] = digest(x)
                if key not in rows:
                    rows[key] = len(distinct)
                    distinct.append(x)
                position[i] = rows[key]
            if len(distinct) == 1:
                columns.append(distinct[0])
                index.append(None)
            else:
                shapes = [np.shape(x) for x in distinct]
                if len(set(shapes)) > 1:
                    _unequal_shapes(items[0], j, what, shapes, position)
                columns.append(np.stack([np.asarray(x) for x in distinct]))
                index.append(position)
        return cls(columns, tuple(index), tree0, len(items))

    @property
    def spec(self) -> "Spec":
        """What the compiled function needs to know statically: the items'
        tree and which leaves are per item."""
        return Spec(self.treedef, tuple(None if i is None else 0 for i in self.index))

    def gather(self, items: np.ndarray) -> list:
        """The leaves of the items `items (M,)`: a per-item leaf `(M, ...)`,
        a shared one as it is."""
        return [c if i is None else c[np.asarray(i)[items]] for c, i in zip(self.columns, self.index)]

    def item(self, i: int):
        """Item `i` as it was given (its leaves by content)."""
        return item(self.spec, self.gather(np.array([i])), 0)


class Spec(NamedTuple):
    """The static part of stacked items: their tree, and each leaf's `vmap`
    axis (0 per item, `None` shared). Hashable: a static argument."""

    treedef: object
    axes: tuple


def item(spec: Spec, leaves: list, i: int):
    """Item `i` of gathered leaves (`Stacked.gather`; traceable)."""
    return jax.tree_util.tree_unflatten(spec.treedef, [x if a is None else x[i] for x, a in zip(leaves, spec.axes)])


def with_shared(spec: Spec, leaves: list, tree) -> list:
    """Gathered leaves with the shared ones taken from `tree` (of the
    items' structure, e.g. one item rebuilt for another design): a per-item
    leaf stays as it is. Traceable."""
    new, treedef = jax.tree_util.tree_flatten(tree)
    if treedef != spec.treedef:
        raise ValueError("the new item has a different structure from the stacked ones")
    return [n if a is None else x for n, x, a in zip(new, leaves, spec.axes)]


def map_items(fn: Callable, spec: Spec, leaves: list, size: int):
    """`fn(item)` for `size` items with one `vmap`, traceable: `leaves`
    are gathered ones (`Stacked.gather`, or arrays placed like them on
    devices), `spec` the `Stacked.spec`."""

    def one(*item_leaves):
        return fn(jax.tree_util.tree_unflatten(spec.treedef, item_leaves))

    return jax.vmap(one, in_axes=spec.axes, axis_size=size)(*leaves)


def _unequal_shapes(item, j: int, what: str, shapes: list, position: np.ndarray):
    """Raise the error for a leaf `j` whose distinct values `shapes` differ
    in shape, naming the leaf by its path in the item and two items."""
    path = jax.tree_util.keystr(jax.tree_util.tree_flatten_with_path(item)[0][j][0])
    first = [int(np.flatnonzero(position == row)[0]) for row in range(len(shapes))]
    other = next(row for row in range(len(shapes)) if shapes[row] != shapes[0])
    raise ValueError(f"{what} {first[other]} holds {path} of shape {shapes[other]}, {what} {first[0]} one of shape "
                     f"{shapes[0]}: {what}s stacked together need each array in one shape (e.g. control "
                     "schedules with as many knots, the same gust and load models)")
