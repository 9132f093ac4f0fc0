"""Handles: their vertex ids are a sorted set whatever order they come in."""
import numpy as np

from irbf_core import Handle


def test_vertex_ids_are_sorted_and_unique_whatever_order_they_come_in():
    assert np.array_equal(Handle([7, 3, 3, 9, 0]).vertices, [0, 3, 7, 9])
    assert np.array_equal(Handle(np.array([[4, 2], [2, 8]])).vertices, [2, 4, 8])
    assert np.array_equal(Handle([1, 2, 2, 3]).vertices, [1, 2, 3])  # sorted, not unique
    ids = np.arange(0, 5000, 3)
    h = Handle(ids)  # already a sorted set: kept as it is
    assert h.vertices.dtype == np.int64 and np.array_equal(h.vertices, ids)
    assert Handle([5]).vertices.tolist() == [5] and Handle([]).vertices.size == 0
