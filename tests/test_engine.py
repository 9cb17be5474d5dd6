"""The batch engine under sweep, LoadsProblem and linearize_many: items
stacked by content, one function mapped over them."""

import jax.numpy as jnp
import numpy as np
import pytest

from flexjax._batch._engine import Stacked, map_items, with_shared


def _items():
    big = np.arange(12.0).reshape(3, 4)  # shared: one object in two items, an equal copy in the third
    other = np.ones((3, 4))
    return [(big, jnp.asarray(1.0), other), (big, jnp.asarray(2.0), other * 2), (big.copy(), jnp.asarray(1.0), other)]


def test_items_are_stacked_by_content_not_by_object():
    stacked = Stacked.of(_items())
    assert stacked.index[0] is None  # equal content: shared, though the third is another object
    assert stacked.columns[0].shape == (3, 4)
    np.testing.assert_array_equal(stacked.index[1], [0, 1, 0])  # 1.0, 2.0, 1.0: two distinct values
    assert stacked.columns[1].shape == (2,)
    np.testing.assert_array_equal(stacked.index[2], [0, 1, 0])
    for i, item in enumerate(_items()):
        for a, b in zip(stacked.item(i), item):
            np.testing.assert_array_equal(a, b)


def test_mapping_equals_each_item_alone_and_shared_leaves_can_be_replaced():
    items = _items()
    stacked = Stacked.of(items)
    fn = lambda item: jnp.sum(item[0]) * item[1] + jnp.sum(item[2])
    got = map_items(fn, stacked.spec, stacked.gather(np.array([2, 0, 1])), 3)
    np.testing.assert_allclose(got, [fn(items[i]) for i in (2, 0, 1)], rtol=1e-15)
    # A new shared leaf (a design's system) replaces the shared one; the items' own leaves stay.
    leaves = with_shared(stacked.spec, stacked.gather(np.arange(3)), (np.zeros((3, 4)), jnp.asarray(5.0),
                                                                      np.ones((3, 4))))
    np.testing.assert_allclose(map_items(fn, stacked.spec, leaves, 3), [12.0, 24.0, 12.0], rtol=1e-15)


def test_items_of_another_structure_are_refused_by_position():
    with pytest.raises(ValueError, match="case 1 has a different structure from case 0"):
        Stacked.of([(1.0, 2.0), (1.0,)], "case")


def test_items_whose_leaves_differ_in_shape_are_refused_naming_the_leaf():
    items = [{"gust": np.zeros(3), "schedule": np.zeros(2)}, {"gust": np.ones(3), "schedule": np.zeros(8)}]
    with pytest.raises(ValueError, match=r"case 1 holds \['schedule'\] of shape \(8,\), case 0 one of shape \(2,\)"):
        Stacked.of(items, "case")
