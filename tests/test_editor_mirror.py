"""Mirror posing: a detected or typed plane, mirrored handles, reflected motions."""
import numpy as np
import pytest
from editor_helpers import saved_mesh, symmetric_critter

from irbf_core import IRBFError, IRBFParams, reflect_points, reflect_transform
from irbf_core.symmetry import ClosestPoints
from irbf_core.transforms import transform_from_fields
from irbf_editor import EditorModel


@pytest.fixture(scope="module")
def critter(tmp_path_factory):  # noqa: D103
    path = tmp_path_factory.mktemp("critter") / "critter.obj"
    V, F = saved_mesh(path, *symmetric_critter())
    return path, V, F


def pose_with_mirror(path, V, detect=True):
    m = EditorModel(params=IRBFParams(n_centers=80), cache=False, background=False)
    m.open_mesh(path)
    if detect:
        m.detect_symmetry()
    else:
        m.set_symmetry_plane([0, 1, 0], 0.0)
    body = V[np.argmin(np.linalg.norm(V - [-0.5, 0.0, 0.8], axis=1))]
    m.add_handle_at(body, radius=0.35, anchor=True)
    foot = V[np.argmin(np.linalg.norm(V - [0.3, 0.45, 0.0], axis=1))]
    k = m.add_part_handle(foot)
    k2 = m.mirror_handle(k)
    m.set_mirror_posing(True)
    T = transform_from_fields([0.25, 0.1, 0.2], [25, 0, -15], [1, 1, 1], m.handles[k].center)
    m.begin_drag()
    m.set_handle_transform(k, T)
    m.settle(400)
    return m, k, k2, T


def test_the_mirrored_handle_lands_on_the_mirror_image(critter):
    path, V, F = critter
    m, k, k2, T = pose_with_mirror(path, V)
    assert abs(m.doc.symmetry[1]) > 0.9999 and abs(m.doc.symmetry[3]) < 1e-3
    assert np.all(m.V[m.handles[k2].vertices, 1] < 0)  # the other leg
    assert np.allclose(m.handles[k2].transform, reflect_transform(T, m.doc.symmetry), atol=1e-12)
    assert np.allclose(m.handles[k2].transform, np.diag([1, -1, 1, 1]) @ T @ np.diag([1, -1, 1, 1]),
                       atol=1e-3)  # the detected plane is y = 0 up to 1e-4
    U = m.posed_vertices()
    diag = np.linalg.norm(np.ptp(V, axis=0))
    assert np.abs(U - V).max() > 0.1 * diag  # it moved a lot
    # Each vertex of the mirrored handle against the mirror image of its partner vertex.
    mirror = m.mirror_map()
    ids = m.handles[k2].vertices
    gap = np.linalg.norm(U[ids] - reflect_points(U[mirror[ids]], m.doc.symmetry), axis=1)
    assert gap.max() < 0.005 * diag, gap.max() / diag  # the target: within 0.5% of the diagonal
    # The whole shape is symmetric up to the asymmetry of its spheres and IRBF centres (drawn
    # from random surface samples and by farthest points, not in mirror pairs): measured 0.51%
    # of the diagonal on average.
    d, _ = ClosestPoints(U, F)(reflect_points(U, m.doc.symmetry))
    assert d.mean() < 0.0075 * diag
    # anchoring one anchors both; mirror posing off moves one alone
    m.set_anchor(k, True)
    assert m.handles[k2].anchor
    m.set_anchor(k, False)
    m.set_mirror_posing(False)
    before = m.handles[k2].transform.copy()
    m.set_handle_transform(k, np.eye(4), record=True)
    assert np.array_equal(m.handles[k2].transform, before)


def test_on_a_nearly_symmetric_mesh_the_mirrored_handle_lands_on_the_mirror_image(tmp_path):
    from irbf_core import creature

    path = tmp_path / "creature.obj"
    V, F = saved_mesh(path, *creature())
    m = EditorModel(params=IRBFParams(n_centers=80), cache=False, background=False)
    m.open_mesh(path)
    m.detect_symmetry()
    k = m.add_part_handle(V[np.argmin(np.linalg.norm(V - [0.8, 0.55, 0.0], axis=1))])
    m.add_handle_at(V[np.argmin(np.linalg.norm(V - [0.0, 0.0, 1.45], axis=1))], radius=0.4, anchor=True)
    k2 = m.mirror_handle(k)
    m.set_mirror_posing(True)
    m.set_handle_transform(k, transform_from_fields([0.3, 0.2, 0.3], [0, -30, 0], [1, 1, 1],
                                                    m.handles[k].center), record=True)
    m.settle(300)
    U = m.posed_vertices()
    diag = np.linalg.norm(np.ptp(V, axis=0))
    # the mirrored leg against the mirror image of the posed leg's surface
    leg = m.handles[k].vertices
    leg_faces = F[np.all(np.isin(F, leg), axis=1)]
    d, _ = ClosestPoints(U, leg_faces)(reflect_points(U[m.handles[k2].vertices], m.doc.symmetry))
    assert d.max() < 0.005 * diag, d.max() / diag


def test_mirror_needs_a_plane_and_a_handle_off_it(critter, tmp_path):
    path, V, F = critter
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(path)
    k = m.add_handle_at(V[np.argmin(np.linalg.norm(V - [1.4, 0.0, 1.4], axis=1))])  # head, on the plane
    with pytest.raises(IRBFError, match="plane"):
        m.mirror_handle(k)
    with pytest.raises(IRBFError, match="plane"):
        m.set_mirror_posing(True)
    m.set_symmetry_plane([0, 2.0, 0], 0.0)
    assert np.allclose(m.doc.symmetry, [0, 1, 0, 0])
    with pytest.raises(IRBFError, match="itself"):
        m.mirror_handle(k)
    with pytest.raises(IRBFError):
        m.set_symmetry_plane([0, 0, 0], 1.0)
