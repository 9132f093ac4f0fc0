"""Edges, boundary and parts of a triangle mesh (irbf_core.topology)."""
import numpy as np
import pytest
import trimesh

from irbf_core.topology import (boundary_edge_count, boundary_edges, connected_parts,
                                 is_closed_and_oriented, unique_edges)


def _open_box():
    """A box with one face (two triangles) removed: a boundary loop of 4 edges."""
    m = trimesh.creation.box()
    return np.asarray(m.vertices), np.asarray(m.faces)[2:]


def _edge_counts(F):
    counts = {}
    for f in np.asarray(F):
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            key = (min(a, b), max(a, b))
            counts[key] = counts.get(key, 0) + 1
    return counts


@pytest.mark.parametrize("shape", ["icosphere", "open box", "two triangles"])
def test_unique_edges_are_every_edge_once_in_order(shape):
    if shape == "icosphere":
        F = np.asarray(trimesh.creation.icosphere(subdivisions=2).faces)
    elif shape == "open box":
        F = _open_box()[1]
    else:
        F = np.array([[0, 1, 2], [2, 1, 3]])
    E = unique_edges(F)
    assert E.dtype == np.int64 and E.shape[1] == 2
    assert [tuple(e) for e in E] == sorted(_edge_counts(F))
    if shape == "icosphere":  # Euler: V - E + F = 2
        assert F.max() + 1 - E.shape[0] + F.shape[0] == 2


def test_boundary_edges_keep_the_orientation_of_their_triangle():
    V, F = _open_box()
    B = boundary_edges(F)
    assert B.shape == (4, 2) and boundary_edge_count(F) == 4
    once = {e for e, c in _edge_counts(F).items() if c == 1}
    assert {(min(a, b), max(a, b)) for a, b in B} == once
    directed = {(f[i], f[(i + 1) % 3]) for f in F for i in range(3)}
    assert all((a, b) in directed for a, b in B)
    # The boundary of an outward-oriented open box runs as one loop: every vertex once as a start.
    assert sorted(B[:, 0]) == sorted(B[:, 1])


def test_closed_and_empty_surfaces_have_no_boundary():
    assert boundary_edge_count(trimesh.creation.icosphere(subdivisions=1).faces) == 0
    assert boundary_edges(np.zeros((0, 3), np.int64)).shape == (0, 2)
    assert unique_edges(np.zeros((0, 3), np.int64)).shape == (0, 2)


def test_connected_parts_label_each_piece():
    a = trimesh.creation.icosphere(subdivisions=1)
    b = trimesh.creation.box()
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    labels = connected_parts(len(a.vertices) + len(b.vertices) + 1, F)
    assert len(set(labels[:len(a.vertices)])) == 1 and len(set(labels[len(a.vertices):-1])) == 1
    assert len(set(labels)) == 3  # the last vertex is in no face: a part of its own


def test_boundary_edges_are_libigls_on_a_holed_sphere():
    import igl

    F = np.asarray(trimesh.creation.icosphere(subdivisions=3).faces)
    F = F[np.random.default_rng(4).random(F.shape[0]) > 0.3]
    ours = {tuple(e) for e in boundary_edges(F)}
    theirs = {tuple(e) for e in np.asarray(igl.boundary_facets(np.ascontiguousarray(F))[0])}
    assert ours == theirs and len(ours) == boundary_edge_count(F) > 0


def test_closed_and_oriented_fails_on_a_flipped_triangle_or_a_hole():
    F = np.asarray(trimesh.creation.icosphere(subdivisions=1).faces)
    assert is_closed_and_oriented(F) and is_closed_and_oriented(F[:, ::-1])
    flipped = F.copy()
    flipped[3] = flipped[3, ::-1]
    assert boundary_edge_count(flipped) == 0 and not is_closed_and_oriented(flipped)
    assert not is_closed_and_oriented(F[1:])
    assert not is_closed_and_oriented(np.zeros((0, 3), np.int64))
