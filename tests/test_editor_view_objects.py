"""Clouds, attached objects and flat shapes as the editor draws them (headless Polyscope)."""
import numpy as np
import pytest
from conftest import capsule, sampled_cloud

from irbf_core import save_mesh

ps = pytest.importorskip("polyscope")


def ticks(n=40):
    for _ in range(n):
        ps.frame_tick()


def open_view(path):
    from irbf_editor.app import build

    v = build([str(path), "--no-cache", "--no-warm"], backend="openGL3_egl")
    v.model.wait()
    ticks(3)
    return v


def test_a_cloud_is_drawn_as_points_and_a_click_picks_a_point(egl, tmp_path):
    V, F = capsule(count=(16, 16))
    P = sampled_cloud(V, F, 2000)
    np.savetxt(tmp_path / "scan.xyz", P)
    save_mesh(tmp_path / "eye.obj", V * 0.2 + [0.0, 0.0, 0.8], F)
    view = open_view(tmp_path / "scan.xyz")
    m = view.model
    assert ps.has_point_cloud("shape") and not ps.has_surface_mesh("shape")
    x, y, w, h = view.layout.viewport  # the camera frames the shape in the panels' space
    hits = [ps.pick(screen_coords=(x + w * fx, y + h * fy)) for fx in (0.5, 0.45, 0.55)
            for fy in (0.5, 0.4, 0.6)]
    hits = [p for p in hits if p.is_hit]
    assert hits, "nothing under the middle of the view"
    pick = hits[0]
    assert pick.structure_name == "shape"
    picked = np.asarray(pick.position)
    assert np.linalg.norm(P - picked, axis=1).min() < 0.05  # on a point of the cloud
    m.add_handle(P[np.argmin(P[:, 2])], 0.3, anchor=True)
    k = view.add_handle_at(P[np.argmax(P[:, 2])])
    m.attach(tmp_path / "eye.obj")
    ticks(3)
    assert ps.has_surface_mesh("attached 0: eye.obj")
    before = ps.screenshot_to_buffer(transparent_bg=False)
    gizmo, last = view.gizmos[k]
    G = last.copy()
    G[0, 3] += 0.5
    gizmo.set_transform(G)
    ticks(40)
    view.end_drag()
    after = ps.screenshot_to_buffer(transparent_bg=False)
    assert np.mean(np.abs(after.astype(int) - before.astype(int)).sum(axis=2) > 60) > 0.002
    top = m.handles[k].vertices
    assert np.allclose(m.posed[top, 0] - P[top, 0], 0.5, atol=0.02)
    eye = m.attached_posed[0]
    assert np.mean(eye[:, 0] - (V * 0.2)[:, 0]) > 0.2  # the eye went along


def test_the_camera_faces_a_flat_shape(egl, tmp_path):
    from test_flat import NORMAL, flat_bar

    V, F, *_ = flat_bar(cells=(30, 8))
    save_mesh(tmp_path / "strip.obj", V, F)
    view = open_view(tmp_path / "strip.obj")
    look = np.asarray(ps.get_view_camera_parameters().get_look_dir())
    assert abs(abs(look @ NORMAL) - 1.0) < 1e-4
    assert view.model.deformer.pre.is_flat
