"""The editor as drawn by Polyscope, headless (EGL through Mesa): the same commands the mouse
triggers, real frames, real pixels."""
import numpy as np
import pytest

from irbf_core import save_mesh
from irbf_core.shapes import tuning_fork
from irbf_editor import panels

from conftest import DESKTOP_WINDOW, desktop_window

ps = pytest.importorskip("polyscope")


@pytest.fixture()
def view(egl, tmp_path):
    from irbf_editor.app import build

    V, F = tuning_fork(subdivisions=3)
    path = tmp_path / "fork.obj"
    save_mesh(path, V, F)
    v = build([str(path), "--no-cache"], backend="openGL3_egl")
    v.model.wait()
    ps.set_up_dir("z_up")
    ps.set_front_dir("neg_y_front")
    ps.reset_camera_to_home_view()
    for _ in range(3):
        ps.frame_tick()
    return v


def ticks(n=40):
    for _ in range(n):
        ps.frame_tick()


def drag_left_prong(view, dx=0.5):
    m = view.model
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = view.add_handle_at(V[np.argmax(V[:, 2] - 10 * V[:, 0])])
    ticks(3)
    gizmo, last = view.gizmos[k]
    G = last.copy()
    G[0, 3] -= dx
    gizmo.set_transform(G)  # what ImGuizmo does when the mouse drags the arrow
    ticks(40)
    view.end_drag()
    ticks(3)
    return k


def test_drag_moves_the_mesh_and_the_picture(view):
    before = ps.screenshot_to_buffer(transparent_bg=False)
    k = drag_left_prong(view)
    m = view.model
    tip = m.handles[k].vertices
    assert np.allclose(m.posed[tip, 0] - m.V[tip, 0], -0.5, atol=0.01)
    after = ps.screenshot_to_buffer(transparent_bg=False)
    changed = np.any(np.abs(after.astype(int) - before.astype(int)) > 30, axis=2).mean()
    assert changed > 0.01, "the picture did not change after the drag"
    assert len(m.undo_stack) == 3  # two handles and one drag


def test_distance_switch_keeps_the_pose(view):
    k = drag_left_prong(view)
    m = view.model
    panels.try_command(m, m.set_distance, "fmm")  # what the combo box calls
    m.wait()
    ticks(40)
    tip = m.handles[k].vertices
    assert m.deformer.params.distance == "fmm" and not m.error
    assert np.allclose(m.posed[tip, 0] - m.V[tip, 0], -0.5, atol=0.01)


def test_an_exception_in_a_frame_is_shown_and_the_app_goes_on(view, monkeypatch):
    m = view.model

    def broken():
        raise RuntimeError("boom")

    monkeypatch.setattr(m, "step", broken)
    ps.frame_tick()
    assert "boom" in m.error
    monkeypatch.undo()
    m.dismiss_error()
    drag_left_prong(view, dx=0.2)
    assert not m.error


def test_spheres_and_centres_are_drawn(view):
    view.model.set_display(show_spheres=True, show_centers=True)
    ticks(2)
    assert ps.has_point_cloud("spheres") and ps.has_point_cloud("centers")
    view.model.set_display(show_spheres=False)
    ticks(1)
    assert not ps.has_point_cloud("spheres")


def screen_point(P):
    """Pixel (x, y) of world point P in the current camera (y down, as the mouse's)."""
    cam = ps.get_view_camera_parameters()
    W, H = ps.get_window_size()
    p = cam.get_view_mat() @ np.append(P, 1.0)
    t = np.tan(np.deg2rad(cam.get_fov_vertical_deg()) / 2.0)
    x_ndc, y_ndc = p[0] / (-p[2] * t * cam.get_aspect()), p[1] / (-p[2] * t)
    return (x_ndc + 1.0) / 2.0 * W, (1.0 - y_ndc) / 2.0 * H


def test_ctrl_click_selects_the_sphere_under_the_cursor_inside_the_shape(view):
    # The spheres are inside the see-through surface, which Polyscope's pick returns first:
    # the selection follows the camera ray through the pixel instead.
    from irbf_editor.app import first_sphere_hit

    m = view.model
    m.set_display(show_spheres=True)
    ticks(2)
    _, sphere_pos, _, radii = view.trackers
    C = sphere_pos()
    eye = ps.get_view_camera_parameters().get_position()
    chosen = []
    for b in np.argsort(radii)[::-1][:5]:
        xy = screen_point(C[b])
        assert ps.pick(screen_coords=xy).structure_name == "shape"  # what the old click took
        picked = view.select_sphere_at(xy)
        assert picked >= 0 and m.selected_sphere == picked
        # the picked sphere is one the ray meets, no farther along it than sphere b's centre
        ray = C[b] - eye
        assert first_sphere_hit(eye, ray, C[[picked]], radii[[picked]]) == 0
        assert np.dot(C[picked] - eye, ray / np.linalg.norm(ray)) <= np.linalg.norm(ray) + radii[picked]
        chosen.append(picked)
    assert len(set(chosen)) >= 3  # different pixels select different spheres
    assert view.select_sphere_at((1.0, 1.0)) == -1 and m.selected_sphere == chosen[-1]


@pytest.mark.parametrize("size", [1e-6, 1e6])
def test_a_tiny_or_huge_shape_has_gizmos_that_drag_it(egl, tmp_path, size):
    # ImGuizmo drew no gizmo for a scene 1e-5 across: the view draws such a shape scaled by a
    # power of ten, and maps picks, gizmos and the camera back to the user's frame.
    from irbf_editor.app import build

    V, F = tuning_fork(subdivisions=2)
    V = V * size
    save_mesh(tmp_path / "fork.obj", V, F)
    v = build([str(tmp_path / "fork.obj"), "--no-cache"], backend="openGL3_egl")
    m = v.model
    m.wait()
    ps.set_up_dir("z_up")
    ps.set_front_dir("neg_y_front")
    ticks(3)
    assert v.scale != 1.0 and 0.1 < v.scale * np.ptp(m.V, axis=0).max() < 100
    m.add_handle(m.V[np.argmin(m.V[:, 2])], 0.2 * size, anchor=True)
    k = v.add_handle_at(m.V[np.argmax(m.V[:, 2] - 10 * m.V[:, 0])])
    ticks(5)
    with_gizmo = ps.screenshot_to_buffer(transparent_bg=False, include_UI=True).astype(int)
    gizmo, last = v.gizmos[k]
    gizmo.set_enabled(False)
    ticks(2)
    without = ps.screenshot_to_buffer(transparent_bg=False, include_UI=True).astype(int)
    gizmo.set_enabled(True)
    drawn = np.any(np.abs(with_gizmo - without) > 40, axis=2)
    assert drawn.sum() > 200  # the gizmo's arrows and rings
    # a pick lands on the shape in the user's frame
    hit = v._pick_at(screen_point(v.shown(m.V[m.handles[k].vertices].mean(axis=0))))
    assert hit is not None and np.linalg.norm(hit[1] - m.V[m.handles[k].vertices].mean(axis=0)) < 0.1 * size
    # dragging the gizmo 0.3 of the fork's size along x moves the handle by that, in user units
    G = last.copy()
    G[0, 3] += 0.3 * size * v.scale
    gizmo.set_transform(G)
    ticks(30)
    v.end_drag()
    assert np.allclose(m.handles[k].transform[0, 3], 0.3 * size, rtol=1e-6)
    tip = m.handles[k].vertices
    assert np.allclose(m.posed[tip, 0] - m.V[tip, 0], 0.3 * size, rtol=0.05)


def test_first_sphere_hit_is_the_nearest_entry_along_the_ray():
    from irbf_editor.app import first_sphere_hit

    C = np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 2.0], [0.0, 3.0, 1.5], [0.0, 0.0, -4.0]])
    r = np.array([1.0, 0.5, 1.0, 1.0])
    assert first_sphere_hit([0, 0, 0], [0, 0, 1], C, r) == 1  # nearer than sphere 0
    assert first_sphere_hit([0, 0, 0], [0, 0, -1], C, r) == 3  # the one behind the other way
    assert first_sphere_hit([0, 0, 0], [0, 1, 0], C, r) == -1  # passes beside sphere 2
    assert first_sphere_hit([0, 0, 2.2], [0, 0, 1], C, r) == 1  # starts inside sphere 1


def test_dropped_file_opens_and_bad_one_keeps_scene(view, tmp_path):
    V, F = tuning_fork(gap=0.05, subdivisions=2)
    other = tmp_path / "other.ply"
    save_mesh(other, V, F)
    view.files_dropped([str(other)])
    view.model.wait()
    ticks(3)
    assert view.model.V.shape == V.shape
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid\n")
    view.files_dropped([str(bad)])
    assert "bad.stl" in view.model.error and view.model.V.shape == V.shape


def test_gizmo_modes_translate_rotate_scale(view):
    drag_left_prong(view, dx=0.1)
    gizmo = next(iter(view.gizmos.values()))[0]
    assert gizmo.get_allow_translation() and not gizmo.get_allow_scaling()
    view.run_action("gizmo_scale")  # the R key
    ticks(2)
    gizmo = next(iter(view.gizmos.values()))[0]
    assert gizmo.get_allow_scaling() and not gizmo.get_allow_translation()
    view.run_action("gizmo_rotate")  # the E key
    ticks(2)
    gizmo = next(iter(view.gizmos.values()))[0]
    assert gizmo.get_allow_rotation() and not gizmo.get_allow_scaling()


def test_a_brush_hides_the_gizmos_so_a_stroke_only_paints(view):
    # A stroke over a region's centroid grabbed the handle's gizmo there and dragged it.
    k = drag_left_prong(view, dx=0.1)
    m = view.model
    transform = m.handles[k].transform.copy()
    assert k in view.gizmos
    view.run_action("brush_tool")  # the B key
    ticks(2)
    assert m.display.tool == "brush" and not view.gizmos
    m.begin_stroke()
    m.paint(m.posed[m.handles[k].vertices].mean(axis=0))
    m.end_stroke()
    ticks(5)
    assert np.array_equal(m.handles[k].transform, transform) and view.dragging is None
    view.run_action("brush_tool")
    ticks(2)
    assert m.display.tool == "select" and k in view.gizmos


def test_the_panel_below_the_status_stays_put_whatever_the_status_says(view):
    # A two-line status or an error with its button moved every control below it.
    m = view.model
    pictures = []
    for say in ("ready", "ready: Euclidean distance, 150 centres, 1021 spheres, and more words to "
                "wrap it over two lines of the panel", None):
        if say is None:
            m.report_error("a long error that takes a line or two of the panel, with a dismiss "
                           "button under it")
        else:
            m.dismiss_error()
            m.note(say)
        ticks(2)
        image = ps.screenshot_to_buffer(transparent_bg=False, include_UI=True)
        pictures.append(image[:, : view.layout.panel[2]].astype(int))
    top = int(view.layout.panel[1] + 40 + panels.STATUS_LINES * 22)  # below the status block
    for other in pictures[1:]:
        changed = np.any(np.abs(other[top:] - pictures[0][top:]) > 30, axis=2)
        assert changed.mean() < 0.002, changed.mean()


def test_every_panel_section_draws_without_error(view):
    drag_left_prong(view, dx=0.1)
    view.expand_all = True
    view.model.set_display(show_spheres=True, show_distortion=True)
    ticks(5)
    assert not view.model.error
    ps.screenshot_to_buffer(include_UI=True)


def test_the_camera_frames_the_shape_in_the_space_the_panels_leave(view):
    m = view.model
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.1)
    T = np.eye(4)
    T[0, 3] = -0.8  # drag the prong far to the left, towards the panel
    m.set_handle_transform(k, T, record=True)
    ticks(40)
    with desktop_window(ps):
        ticks(1)  # the panels take their places in the desktop-sized window
        view.run_action("frame_shape")  # the F key
        ticks(2)
        img = ps.screenshot_to_buffer(transparent_bg=False).astype(int)
        x, y, w, h = view.layout.viewport
        panel = view.layout.panel
    shape = np.abs(img[..., :3] - img[2, -3, :3]).sum(axis=2) > 40
    ys, xs = np.nonzero(shape)
    assert img.shape[:2] == DESKTOP_WINDOW[::-1]
    assert xs.min() >= panel[0] + panel[2]  # nothing behind the panel
    assert ys.max() <= y + h  # nor behind the timeline
    assert abs(0.5 * (xs.min() + xs.max()) - (x + w / 2)) < 0.1 * w


def test_key_actions_run_their_commands(view):
    m = view.model
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2])], 0.1)
    assert view.run_action("toggle_anchor") and m.handles[k].anchor  # P
    view.run_action("toggle_anchor")
    view.run_action("add_key")  # I
    m.set_handle_fields(k, [0, 0.2, 0], [0, 0, 0], [1, 1, 1])
    m.set_time(1.0)
    m.set_handle_fields(k, [0, 0.2, 0], [0, 0, 0], [1, 1, 1])
    view.run_action("add_key")
    assert len(m.doc.keys) == 2
    view.run_action("previous_key")  # Down
    assert m.doc.time == 0.0
    view.run_action("play")  # Space
    assert m.playing
    ticks(3)
    view.run_action("cancel")  # Esc stops
    assert not m.playing
    view.run_action("reset_pose")  # Alt+R
    assert np.allclose(m.handles[k].transform, np.eye(4)) and m.status == "pose reset"
    view.run_action("grow_region")  # Ctrl+=
    assert "grown" in m.status
    m.select_handle(-1)
    assert not view.run_action("delete_handle") and "select a handle" in m.status


def test_brush_and_comparison_are_drawn(view):
    m = view.model
    V = m.V
    import polyscope.imgui as psim

    m.set_display(tool="brush")
    x, y, w, h = view.layout.viewport
    psim.GetIO().AddMousePosEvent(float(x + w / 2), float(y + h / 2))  # over the fork's middle
    ticks(2)
    assert view.hover is not None and view.hover[0] == "shape"
    cx, cy, r = view.brush_circle()
    assert (cx, cy) == (x + w / 2, y + h / 2) and 3 < r < 0.2 * h  # 0.04 of the diagonal
    m.set_display(brush_radius=0.08)
    assert np.isclose(view.brush_circle()[2], 2 * r)
    m.set_display(tool="select")
    ticks(1)
    assert view.brush_circle() is None
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2])], 0.1)
    T = np.eye(4)
    T[1, 3] = 0.3
    m.set_handle_transform(k, T, record=True)
    view.set_compare("fmm")
    m.wait()
    ticks(20)
    assert ps.has_surface_mesh("compare")
    offset = np.asarray(view.compare_offset)
    assert np.linalg.norm(offset) > 0.4  # beside, not on top
    view.set_compare("fmm", "ghost")
    ticks(5)
    assert ps.has_surface_mesh("compare")
    view.set_compare(None)
    ticks(2)
    assert not ps.has_surface_mesh("compare")


def test_a_mesh_opened_after_a_demo_stands_y_up(egl, tmp_path):
    # The demos are modelled z-up; any other mesh opens with Polyscope's default, y up, also
    # when it follows a demo in the same window (it lay on its side), and a demo after it is
    # z-up again.
    from irbf_editor.app import build, demo_mesh_path

    v = build(["--no-cache", "--demo", "fork"], backend="openGL3_egl")
    v.model.wait()
    ticks(2)
    assert (ps.get_up_dir(), ps.get_front_dir()) == ("z_up", "neg_y_front")
    V, F = tuning_fork(subdivisions=2)
    other = tmp_path / "statue.obj"
    save_mesh(other, V, F)
    v.model.open_path(str(other))
    v.model.wait()
    ticks(2)
    assert (ps.get_up_dir(), ps.get_front_dir()) == ("y_up", "z_front")
    v.model.open_path(str(demo_mesh_path("tuning_fork")))
    v.model.wait()
    ticks(2)
    assert ps.get_up_dir() == "z_up"


def test_the_plane_fields_show_the_detected_plane(view):
    # After Detect the n, d fields showed the default plane, and Use this plane then replaced
    # the detected plane with it. The fields follow each plane the document takes.
    m = view.model
    view.expand_all = True
    m.detect_symmetry()
    ticks(2)
    detected = tuple(m.doc.symmetry)
    assert np.allclose(view.fields["plane"], detected)
    m.set_symmetry_plane(*(lambda p: (p[:3], p[3]))(view.fields["plane"]))  # Use this plane
    assert np.allclose(m.doc.symmetry, detected, atol=1e-6)
    m.set_symmetry_plane([0.0, 0.0, 1.0], 0.1)
    ticks(2)
    assert np.allclose(view.fields["plane"], m.doc.symmetry)
    m.undo()
    ticks(2)
    assert np.allclose(view.fields["plane"], detected, atol=1e-6)
