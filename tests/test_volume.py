import numpy as np
import trimesh

from irbf_core.volume import voxelize_interior, winding_number_inside, winding_number_inside_along


def test_inside_works_for_inverted_and_holed_meshes():
    m = trimesh.creation.icosphere(subdivisions=3)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    Q = np.array([[0.0, 0, 0], [0.5, 0.2, 0.1], [1.5, 0, 0], [0, 0, -2.0]])
    expected = [True, True, False, False]
    assert list(winding_number_inside(V, F, Q)) == expected
    assert list(winding_number_inside(V, F[:, ::-1], Q)) == expected   # inverted orientation
    assert list(winding_number_inside(V, F[20:], Q)) == expected       # 20 faces missing


def test_grid_interior_volume_and_shell():
    m = trimesh.creation.box(extents=[1.0, 0.6, 0.4])
    grid = voxelize_interior(np.asarray(m.vertices), np.asarray(m.faces), resolution=40)
    volume = grid.inside.sum() * grid.spacing ** 3
    assert abs(volume - 0.24) / 0.24 < 0.05 and not grid.is_shell
    # An open square sheet encloses nothing: it gets a shell of about 1.5 voxels.
    sheet = trimesh.creation.box(extents=[1.0, 1.0, 0.2])
    top = sheet.faces[np.all(sheet.vertices[sheet.faces][:, :, 2] > 0, axis=1)]
    grid = voxelize_interior(np.asarray(sheet.vertices), top, resolution=40)
    assert grid.is_shell and grid.inside.sum() > 0


def test_inside_along_segments_equals_every_sample_tested():
    # A torus: segments between random points of its box leave it through the hole, its
    # outside or not at all; the lazy test must give what testing every sample gives.
    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    rng = np.random.default_rng(2)
    A = rng.uniform(-1.4, 1.4, (4000, 3)) * [1, 1, 0.3]
    B = rng.uniform(-1.4, 1.4, (4000, 3)) * [1, 1, 0.3]
    ts = (0.1, 0.25, 0.5, 0.75, 0.9)
    for threshold in (0.5, 0.75):
        every = np.stack([winding_number_inside(V, F, A + t * (B - A), threshold) for t in ts]).all(axis=0)
        lazy = winding_number_inside_along(V, F, A, B, ts, threshold)
        assert np.array_equal(lazy, every)
        assert 0.05 < every.mean() < 0.95  # both kinds of segment are there
    assert winding_number_inside_along(V, F, np.zeros((0, 3)), np.zeros((0, 3)), ts).shape == (0,)
