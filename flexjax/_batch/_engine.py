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

`Stacked.map(fn, rows)` evaluates `fn(item)` for the items `rows` with one
`vmap`: the distinct values are gathered per item inside the compiled
function. `sharded` places the gathered leaves' case axis on a device mesh
for `flexjax.sweep`; `flexjax.LoadsProblem` and `flexjax.linearize_many`
map all their items at once.
"""

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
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
            column = [leaves[j] for leaves, _ in flat]
            keys = []
            for x in column:
                if id(x) not in known:
                    known[id(x)] = digest(x)
                keys.append(known[id(x)])
            rows = {}  # digest -> row, in first-seen order
            position = np.array([rows.setdefault(k, len(rows)) for k in keys])
            first = {row: column[i] for i, row in reversed(list(enumerate(position)))}
            if len(rows) == 1:
                columns.append(column[0])
                index.append(None)
            else:
                columns.append(np.stack([np.asarray(first[r]) for r in range(len(rows))]))
                index.append(position)
        return cls(columns, tuple(index), tree0, len(items))

    @property
    def spec(self) -> "Spec":
        """What the compiled function needs to know statically: the items'
        tree and which leaves are per item."""
        return Spec(self.treedef, tuple(None if i is None else 0 for i in self.index))

    def rows(self, items: np.ndarray) -> list:
        """Each leaf column's rows for the items `items (M,)`: `None` for a
        shared leaf."""
        return [None if i is None else np.asarray(i)[items] for i in self.index]

    def item(self, i: int):
        """Item `i` as it was given (its leaves by content)."""
        return item(self.spec, self.columns, self.rows(np.arange(self.n)), i)

    def with_shared(self, tree) -> "Stacked":
        """These items with their shared leaves taken from `tree` (of the
        items' structure, e.g. one item rebuilt for another design): a
        leaf that differs between items keeps its stacked values."""
        new, treedef = jax.tree_util.tree_flatten(tree)
        if treedef != self.treedef:
            raise ValueError("the new item has a different structure from the stacked ones")
        columns = [n if k is None else c for n, c, k in zip(new, self.columns, self.index)]
        return Stacked(columns, self.index, self.treedef, self.n)


def gathered(columns: list, rows: list) -> list:
    """Per-item leaves, traceable: each stacked column indexed by its rows
    (a gather inside the compiled function), each shared leaf as it is."""
    return [c if r is None else jnp.take(jnp.asarray(c), r, axis=0) for c, r in zip(columns, rows)]


class Spec(NamedTuple):
    """The static part of stacked items: their tree, and each leaf's `vmap`
    axis (0 per item, `None` shared). Hashable: a static argument."""

    treedef: object
    axes: tuple


def item(spec: Spec, columns: list, rows: list, i: int):
    """Item `i` of stacked columns and rows (traceable)."""
    leaves = [c if r is None else c[r[i]] for c, r in zip(columns, rows)]
    return jax.tree_util.tree_unflatten(spec.treedef, leaves)


def map_items(fn: Callable, spec: Spec, columns: list, rows: list, size: int):
    """`fn(item)` for `size` items with one `vmap`, traceable: `columns`
    are a `Stacked`'s (or arrays placed like them on devices), `rows` the
    items' rows into them (`Stacked.rows`), `spec` its `Stacked.spec`."""
    leaves = gathered(columns, rows)

    def one(*item_leaves):
        return fn(jax.tree_util.tree_unflatten(spec.treedef, item_leaves))

    return jax.vmap(one, in_axes=spec.axes, axis_size=size)(*leaves)
