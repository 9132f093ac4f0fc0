"""The Polyscope view: draws the :class:`EditorModel` and turns mouse and keys into its commands.

    irbf-editor [MESH | SESSION.json] [--distance NAME] [--no-cache]

Shift+click on the surface adds a handle; dragging a gizmo poses; the panel has the rest.
The view never writes the model's fields: every action is a model command.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from irbf_core import DISTANCE_METHODS, IRBFError, cache_dir

from . import colors, panels, window
from .keys import KEY_BINDINGS, chord_matches
from .model import EditorModel

#: Seconds of each frame given to the precomputation thread while it runs.
PRECOMPUTE_SLICE_S = 0.05

log = logging.getLogger("irbf_editor")

ASSETS = Path(__file__).resolve().parents[1] / "assets"


#: The demo meshes, by name (:func:`demo_mesh_path`).
DEMO_NAMES = ("creature", "tuning_fork")


def demo_locations(name):
    """Where demo ``name`` is: the repository's assets, else the copy made in the cache."""
    return ASSETS / f"{name}.obj", cache_dir() / f"{name}.obj"


def is_demo_path(path):
    """Whether ``path`` is one of the demo meshes (they are modelled z-up)."""
    if not path:
        return False
    try:
        resolved = Path(path).resolve()
    except OSError:
        return False
    return any(resolved == p.resolve() for name in DEMO_NAMES for p in demo_locations(name))


def set_scene_axes(demo):
    """The demos open z-up, facing -y; other meshes with Polyscope's default, y up."""
    import polyscope as ps

    ps.set_up_dir("z_up" if demo else "y_up")
    ps.set_front_dir("neg_y_front" if demo else "z_front")


def demo_mesh_path(name="creature"):
    """Path of a demo mesh in assets/, made by the project's code if it is not there."""
    path, out = demo_locations(name)
    if path.exists():
        return path
    from irbf_core import creature, save_mesh, tuning_fork

    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        V, F = creature() if name == "creature" else tuning_fork(subdivisions=4)
        save_mesh(out, V, F)
    return out


def point_radius(P):
    """Radius of drawn points, relative to the scene (Polyscope's unit): about half the
    spacing of ``P`` (n, 3), so a cloud reads as a surface without its points merging."""
    P = np.asarray(P, dtype=np.float64)
    if P.shape[0] < 2:
        return 0.005
    from scipy.spatial import cKDTree

    sample = P[:: max(1, P.shape[0] // 2000)]
    spacing = float(np.median(cKDTree(P).query(sample, 2)[0][:, 1]))
    diagonal = float(np.linalg.norm(np.ptp(P, axis=0))) or 1.0
    return float(np.clip(0.6 * spacing / diagonal, 0.0008, 0.01))


def plane_view(model):
    """``(look, up)`` of a camera facing a flat shape's plane (looking against its normal,
    an in-plane axis up), or None for a solid."""
    from irbf_core import planar_axes

    plane = model.flat_plane()
    if plane is None:
        return None
    R = planar_axes(plane[0])
    return -R[2], R[1]


#: Shapes whose size lies outside this range are drawn scaled by a power of ten: ImGuizmo (the
#: gizmos) draws nothing for a scene of 1e-5 across (it compares lengths with absolute
#: tolerances); Polyscope itself draws any size.
DRAWN_SIZES = (1e-2, 1e4)


def display_scale(V):
    """The factor (a power of ten, 1 for most shapes) by which the view draws a shape of
    points ``V`` (n, 3), so that the drawn scene is between 0.1 and 100 across."""
    size = float(np.max(np.ptp(np.asarray(V, dtype=np.float64), axis=0)))
    if not np.isfinite(size) or size <= 0 or DRAWN_SIZES[0] <= size <= DRAWN_SIZES[1]:
        return 1.0
    return float(10.0 ** -np.round(np.log10(size)))


def scaled_matrix(G, s):
    """``D G D^-1`` with ``D = diag(s, s, s, 1)``: a transform of the user's frame as the same
    motion of the drawn scene (its translation times s)."""
    G = np.array(G, dtype=np.float64)
    G[:3, 3] *= s
    G[3, :3] /= s
    return G


def first_sphere_hit(origin, direction, centers, radii):
    """Index of the first sphere (centres (nb, 3), radii (nb,)) that the ray ``origin +
    t direction``, t >= 0, enters, or -1 (a ray starting inside a sphere meets it at once)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    oc = np.asarray(centers, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    along = oc @ d
    miss2 = np.einsum("ij,ij->i", oc, oc) - along ** 2
    r2 = np.asarray(radii, dtype=np.float64) ** 2
    half = np.sqrt(np.maximum(r2 - miss2, 0.0))  # half the chord
    hit = (miss2 <= r2) & (along + half >= 0)  # and not wholly behind the camera
    entry = along - half
    if not hit.any():
        return -1
    entry = np.where(hit, np.maximum(entry, 0.0), np.inf)
    return int(np.argmin(entry))


class EditorView:
    """Polyscope structures, gizmos and the panels for one :class:`EditorModel`."""

    def __init__(self, model: EditorModel):
        self.model = model
        self.expand_all = False       # open every panel section (tests, screenshots)
        self.min_frame_s = 0.0        # --max-fps: the shortest frame, paced in the callback
        self._frame_start = time.perf_counter()
        self.open_sections = {}       # section title -> open (tests, screenshots)
        self.fields = {"open": "", "save": "", "session": "", "save_folder": "", "pose": "", "attach": "",
                       "pose_name": "", "animation": "", "plane": (0.0, 1.0, 0.0, 0.0)}
        self._pending = {}            # slider values not yet applied (applied on release)
        self._sphere_drag = False     # a sphere scale slider is being dragged (one undo step)
        self.drawn_version = -1
        self.drawn_mesh = None
        self._colors_key = None
        self.gizmos = {}               # handle index -> (gizmo, last matrix)
        self._gizmo_layout = None
        self.dragging = None
        self.painting = False
        self.hover = None              # (structure, position, index) under the mouse (brushes)
        self.trackers = None
        self._spheres_key = None
        self._compare_drawn = None     # (compare_version, layout) drawn
        self._attached_drawn = None    # names of the attached objects drawn
        self.compare_offset = np.zeros(3)
        self.frame_count = 0
        self._drawn_pose = -1
        self.centers_field = model.params.n_centers
        self.layout = window.layout(*window.FALLBACK_SIZE)
        self.demo_axes = None         # the scene's axes are a demo's (z-up); set on each new mesh
        self.scale = 1.0              # the drawn scene is the user's frame times this (display_scale)

    # ------------------------------------------------------------------ scene
    def shown(self, P):
        """Points of the user's frame (k, 3) as drawn (times :attr:`scale`)."""
        return P if self.scale == 1.0 else P * np.asarray(self.scale, dtype=np.asarray(P).dtype)

    def unshown(self, P):
        """Drawn points (k, 3) (a pick, the camera) in the user's frame."""
        return P if self.scale == 1.0 else np.asarray(P, dtype=np.float64) / self.scale

    def _sync_scene(self, pose_changed=False):
        import polyscope as ps

        m = self.model
        if m.V is None:
            return
        if self.drawn_mesh is not m.V:
            ps.remove_all_structures()
            self._remove_gizmos()
            self.scale = display_scale(m.V)
            if m.is_cloud:
                self.mesh = ps.register_point_cloud("shape", self.shown(m.V), radius=point_radius(m.V),
                                                    color=tuple(colors.BASE_COLOR))
            else:
                self.mesh = ps.register_surface_mesh("shape", self.shown(m.V), m.F, smooth_shade=True,
                                                     color=tuple(colors.BASE_COLOR))
            self.drawn_mesh = m.V
            self._attached_drawn = None
            self.trackers = None
            self._spheres_key = None  # remove_all_structures dropped the point clouds
            self._compare_drawn = None
            self._colors_key = None
            self.drawn_version = -1
            self._drawn_pose = -1
            demo = is_demo_path(m.mesh_path)
            if demo != self.demo_axes:  # a mesh after a demo is y-up again, a demo z-up
                set_scene_axes(demo)
                self.demo_axes = demo
            self.frame_shape(reset_orientation=True)
        d = m.deformer
        if d is not None and (self.trackers is None or self.trackers[0] is not d):
            sc, sr = d.sphere_geometry()
            self.trackers = (d, d.point_tracker(sc), d.point_tracker(d.center_positions()), sr)
            self.drawn_version = -1
        if self.drawn_version != m.version:
            key = self.colors_key()
            if key != self._colors_key:
                self._draw_colors()
                self._colors_key = key
            self._sync_gizmos()
            self.drawn_version = m.version
        elif pose_changed and m.display.show_distortion:
            self._draw_colors()
        self._draw_spheres(pose_changed)
        self._draw_compare()
        self._draw_attached(pose_changed)

    def update_shape(self, P):
        """Move the drawn shape's points (mesh vertices or cloud points) to ``P`` (n, 3)."""
        if self.model.is_cloud:
            self.mesh.update_point_positions(self.shown(P))
        else:
            self.mesh.update_vertex_positions(self.shown(P))

    def _draw_attached(self, pose_changed=False):
        """The attached objects, as meshes or points, where the pose puts them."""
        import polyscope as ps

        m = self.model
        names = [f"attached {k}: {Path(a.path).name}" for k, a in enumerate(m.attached)]
        if names != self._attached_drawn:
            for name in self._attached_drawn or []:
                if ps.has_surface_mesh(name):
                    ps.remove_surface_mesh(name)
                if ps.has_point_cloud(name):
                    ps.remove_point_cloud(name)
            for name, a, P in zip(names, m.attached, m.attached_posed):
                if a.faces.size:
                    ps.register_surface_mesh(name, self.shown(P), a.faces, smooth_shade=True,
                                             color=tuple(colors.ATTACHED_COLOR))
                else:
                    ps.register_point_cloud(name, self.shown(P), radius=point_radius(a.points),
                                            color=tuple(colors.ATTACHED_COLOR))
            self._attached_drawn = names
            return
        if pose_changed:
            for name, a, P in zip(names, m.attached, m.attached_posed):
                if a.faces.size:
                    ps.get_surface_mesh(name).update_vertex_positions(self.shown(P))
                else:
                    ps.get_point_cloud(name).update_point_positions(self.shown(P))

    def colors_key(self):
        """What the vertex colours depend on besides the pose."""
        m = self.model
        return (tuple((h.uid, h.anchor, h.vertices.size, int(h.vertices.sum())) for h in m.handles),
                m.selected_handle, m.display.show_distortion, m.display.distortion_top, m.display.tool,
                None if m.doc.density is None or m.display.tool != "density" else m.version)

    def _draw_colors(self):
        m = self.model
        if m.display.tool == "density" and m.doc.density is not None:
            c = colors.density_colors(m.doc.density)
        else:
            c = colors.vertex_colors(m.V.shape[0], m.handles, m.selected_handle,
                                     m.distortion if m.display.show_distortion else None,
                                     (1.0, m.display.distortion_top))
        self.mesh.add_color_quantity("handles", c, enabled=True)

    def _sync_gizmos(self):
        """One gizmo per free handle. They are only recreated when the set of handles or the
        gizmo mode changes (a live gizmo must outlive edits: ImGuizmo may be holding it),
        otherwise moved to where the document says (after an undo, a mirrored move)."""
        import polyscope as ps

        m = self.model
        mode = m.display.gizmo_mode
        # With a brush the gizmos are gone: a stroke over the region's centroid, where its
        # gizmo sits, grabbed the gizmo and dragged the handle instead of painting.
        painting = m.display.tool != "select"
        layout = (tuple((k, h.anchor, h.vertices.size) for k, h in enumerate(m.handles)),
                  mode, m.display.gizmo_space, painting)
        if layout != self._gizmo_layout and self.dragging is None:
            self._remove_gizmos()
            for k, h in enumerate(m.handles):
                if h.anchor or painting:
                    continue
                g = ps.add_transformation_gizmo(f"handle {k}")
                M = scaled_matrix(h.gizmo_matrix(), self.scale)
                g.set_transform(M)
                g.set_allow_translation(mode == "translate")
                g.set_allow_rotation(mode == "rotate")
                g.set_allow_scaling(mode == "scale")
                g.set_allow_nonuniform_scaling(mode == "scale")
                g.set_interact_in_local_space(m.display.gizmo_space == "local")
                g.set_enabled(True)
                self.gizmos[k] = (g, M)
            self._gizmo_layout = layout
            return
        for k, (g, last) in self.gizmos.items():
            if k >= len(m.handles):
                continue
            M = scaled_matrix(m.handles[k].gizmo_matrix(), self.scale)
            if k != self.dragging and not np.allclose(M, last, atol=1e-12):
                g.set_transform(M)
                self.gizmos[k] = (g, M)

    def _remove_gizmos(self):
        import polyscope as ps

        ps.remove_all_transformation_gizmos()
        self.gizmos = {}
        self._gizmo_layout = None

    def _draw_spheres(self, pose_changed=False):
        """Spheres and centres follow the pose. They are registered again only when what they
        show changes (visibility, selection, transparency, a new deformer); otherwise their
        positions are updated, and only on frames where the pose moved."""
        import polyscope as ps

        if self.trackers is None:
            return
        m = self.model
        d, sphere_pos, center_pos, radii = self.trackers
        key = (id(d), m.display.show_spheres, m.display.show_centers,
               m.display.sphere_transparency, m.selected_sphere)
        if key == self._spheres_key:
            if pose_changed and m.display.show_spheres:
                ps.get_point_cloud("spheres").update_point_positions(self.shown(sphere_pos()))
            if pose_changed and m.display.show_centers:
                ps.get_point_cloud("centers").update_point_positions(self.shown(center_pos()))
            return
        self._spheres_key = key
        self.mesh.set_transparency(0.45 if m.display.show_spheres else 1.0)
        if m.display.show_spheres:
            pc = ps.register_point_cloud("spheres", self.shown(sphere_pos()), enabled=True,
                                         transparency=m.display.sphere_transparency)
            pc.add_scalar_quantity("radius", radii * self.scale)
            pc.set_point_radius_quantity("radius", autoscale=False)
            sel = np.zeros(len(radii))
            if 0 <= m.selected_sphere < len(radii):
                sel[m.selected_sphere] = 1.0
            pc.add_scalar_quantity("selected", sel, enabled=True, cmap="reds")
        elif ps.has_point_cloud("spheres"):
            ps.remove_point_cloud("spheres")
        if m.display.show_centers:
            ps.register_point_cloud("centers", self.shown(center_pos()), enabled=True, radius=0.004,
                                    color=(0.1, 0.6, 0.3))
        elif ps.has_point_cloud("centers"):
            ps.remove_point_cloud("centers")

    def _draw_compare(self):
        """The pose under the compared method: beside the shape, or as a ghost over it."""
        import polyscope as ps

        m = self.model
        P = m.compare_posed
        if P is None or m.display.compare_method is None:
            if ps.has_surface_mesh("compare"):
                ps.remove_surface_mesh("compare")
            self._compare_drawn = None
            return
        layout = m.display.compare_layout
        state = (m.compare_version, layout, m.display.compare_method)
        if state == self._compare_drawn:
            return
        offset = self.compare_offset if layout == "beside" else np.zeros(3)
        if self._compare_drawn is None or self._compare_drawn[1:] != state[1:] \
                or not ps.has_surface_mesh("compare"):
            label = m.display.compare_method
            if m.is_cloud:
                mesh = ps.register_point_cloud("compare", self.shown(P + offset), radius=point_radius(m.V),
                                               color=(0.55, 0.7, 0.95))
            else:
                mesh = ps.register_surface_mesh("compare", self.shown(P + offset), m.F, smooth_shade=True,
                                                color=(0.55, 0.7, 0.95))
            mesh.set_transparency(0.4 if layout == "ghost" else 1.0)
            log.info("showing the %s pose %s", label, layout)
        elif m.is_cloud:
            ps.get_point_cloud("compare").update_point_positions(self.shown(P + offset))
        else:
            ps.get_surface_mesh("compare").update_vertex_positions(self.shown(P + offset))
        self._compare_drawn = state

    def set_compare(self, method, layout=None):
        """Show the pose under another distance method (None: stop); beside the shape the
        copy sits one shape width to the camera's right."""
        import polyscope as ps

        m = self.model
        changes = {"compare_method": method}
        if layout is not None:
            changes["compare_layout"] = layout
        m.set_display(**changes)
        if method is not None:
            right = np.asarray(ps.get_view_camera_parameters().get_right_dir(), dtype=np.float64)
            P = m.posed if m.posed is not None else m.V
            width = float(np.ptp(P @ right))
            self.compare_offset = right * width * 1.2
            self.frame_shape()

    def brush_circle(self):
        """(x, y, radius) in pixels of the brush around the cursor, or None when no brush is
        over the shape."""
        import polyscope as ps
        import polyscope.imgui as psim

        m = self.model
        if m.display.tool not in ("brush", "density") or self.hover is None or self.hover[0] != "shape":
            return None
        cam = ps.get_view_camera_parameters()
        eye = self.unshown(np.asarray(cam.get_position(), dtype=np.float64))
        depth = float(np.dot(self.hover[1] - eye, cam.get_look_dir()))
        if depth <= 0:
            return None
        pixels = m.display.brush_radius * m.diagonal() * self.layout.height / (
            2.0 * depth * np.tan(np.radians(ps.get_vertical_fov_degrees()) / 2.0))
        x, y = psim.GetMousePos()
        return float(x), float(y), float(pixels)

    def _draw_brush(self):
        """The brush: a circle of its radius around the cursor where it would paint, drawn over
        the scene by ImGui (a scene object would be picked instead of the shape)."""
        import polyscope.imgui as psim

        circle = self.brush_circle()
        if circle is not None:
            color = (0.2, 0.8, 0.35) if self.model.display.tool == "density" else (1.0, 0.85, 0.1)
            psim.GetForegroundDrawList().AddCircle(circle[:2], circle[2], panels.rgba_u32(color), 48, 2.0)

    def frame_shape(self, reset_orientation=False):
        """Frame the (posed) shape, and the compared copy beside it, in the part of the window
        the panels leave."""
        import polyscope as ps

        m = self.model
        if m.V is None:
            return
        if reset_orientation:
            ps.reset_camera_to_home_view()
        facing = plane_view(m)
        P = m.posed if m.posed is not None else m.V
        if m.compare_posed is not None and m.display.compare_layout == "beside" \
                and m.display.compare_method is not None:
            P = np.vstack([P, m.compare_posed + self.compare_offset])
        elif m.display.compare_method is not None and m.display.compare_layout == "beside":
            P = np.vstack([P, P + self.compare_offset])
        P = self.shown(P)
        lo, hi = P.min(axis=0), P.max(axis=0)
        cam = ps.get_view_camera_parameters()
        W, H = self.layout.width, self.layout.height
        look, up = (cam.get_look_dir(), cam.get_up_dir()) if facing is None or not reset_orientation \
            else facing
        position, target, up = window.framing_camera(
            (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0, look, up,
            self.layout.viewport, (W, H), ps.get_vertical_fov_degrees())
        ps.look_at_dir(position, target, up)

    # ------------------------------------------------------------------ per frame
    def frame(self):
        """The Polyscope user callback: never lets an exception escape (the app keeps
        running; the message goes to the panel and the log)."""
        try:
            self._frame()
        except IRBFError as exc:
            self.model.report_error(str(exc))
        except Exception as exc:
            self.model.report_error(f"{type(exc).__name__}: {exc}")
            log.error("error in frame: %s", traceback.format_exc())
        try:
            panels.draw(self)
        except Exception as exc:  # a broken panel must not kill the app either
            log.error("error in panel: %s", traceback.format_exc())
            self.model.report_error(f"panel: {type(exc).__name__}: {exc}")
        # Polyscope renders holding the GIL: without a pause here the precomputation thread
        # only runs in the gaps of the callback (40x slower under a software renderer).
        # Sleeping releases the GIL to it.
        pause = PRECOMPUTE_SLICE_S if self.model.background_work() else 0.0
        if self.min_frame_s:
            pause = max(pause, self.min_frame_s - (time.perf_counter() - self._frame_start))
        if pause > 0:
            time.sleep(pause)
        self._frame_start = time.perf_counter()

    def _frame(self):
        import polyscope as ps
        import polyscope.imgui as psim

        m = self.model
        self.frame_count += 1
        if self.frame_count % 50 == 0:
            log.debug("frame %d", self.frame_count)
        io = psim.GetIO()
        self.layout = window.layout(io.DisplaySize[0], io.DisplaySize[1])
        self._read_gizmos()
        if m.display.tool in ("brush", "density"):
            self._brush_mouse()
        else:
            self.hover = None
            self._click_mouse()
        self._keys()
        m.step()
        pose_changed = self._drawn_pose != m.pose_version and m.posed is not None \
            and self.drawn_mesh is m.V
        if pose_changed:
            self.update_shape(m.posed)
            self._drawn_pose = m.pose_version
            if self.frame_count % 10 == 0:
                m.update_stats()
        if self.dragging is None and not self.painting:
            m.autosave()
        self._sync_scene(pose_changed)
        self._draw_brush()
        if self.dragging is not None and not psim.IsMouseDown(0):
            self.end_drag()
        if self.dragging is None and not self.painting and m.display.tool == "select":
            ps.set_do_default_mouse_interaction(True)

    def _read_gizmos(self):
        m = self.model
        for k, (g, last) in list(self.gizmos.items()):
            if k >= len(m.handles):
                continue
            G = np.asarray(g.get_transform(), dtype=np.float64)
            if not np.allclose(G, last, atol=1e-9):
                self.drag(k, scaled_matrix(G, 1.0 / self.scale))
                self.gizmos[k] = (g, G)

    def drag(self, k, G):
        """A gizmo moved to world matrix G: the command the mouse drives (tests call it)."""
        import polyscope as ps

        if self.dragging is None:
            self.model.begin_drag()
            self.dragging = k
            ps.set_do_default_mouse_interaction(False)  # the camera stays while dragging
            self.model.select_handle(k)
        self.model.set_handle_from_gizmo(k, G)

    def end_drag(self):
        import polyscope as ps

        self.dragging = None
        ps.set_do_default_mouse_interaction(True)
        self.model.update_stats()
        log.info("drag ended: constraint error %.4f%% of diagonal",
                 100 * self.model.stats["constraint_error"])

    def over_panels(self):
        """Whether the mouse is over the panels or an open popup (the combo lists). The fixed
        layout says where the panels are: ImGui's WantCaptureMouse can lag behind the queued
        events when frames are slow, and a click on the shape would be lost."""
        import polyscope.imgui as psim

        x, y = psim.GetMousePos()
        for rx, ry, rw, rh in (self.layout.panel, self.layout.timeline):
            if rx <= x <= rx + rw and ry <= y <= ry + rh:
                return True
        return psim.IsPopupOpen("", psim.ImGuiPopupFlags_AnyPopupId | psim.ImGuiPopupFlags_AnyPopupLevel)

    def _pick(self):
        """(structure name, position in the user's frame, local index) under the mouse, or None."""
        import polyscope.imgui as psim

        return self._pick_at(psim.GetMousePos())

    def _pick_at(self, screen_xy):
        """(structure name, position in the user's frame, local index) at pixel ``screen_xy``."""
        import polyscope as ps

        pick = ps.pick(screen_coords=tuple(map(float, screen_xy)))
        if not pick.is_hit:
            return None
        return pick.structure_name, self.unshown(np.asarray(pick.position, dtype=np.float64)), \
            int(pick.local_index)

    def _click_mouse(self):
        """Clicks with a modifier: Shift adds a handle, Alt selects one, Ctrl a sphere. The
        click is ImGui's queued event of this frame, so a quick tap is not lost."""
        import polyscope.imgui as psim

        io = psim.GetIO()
        if not psim.IsMouseClicked(0) or self.over_panels():
            return
        if not (io.KeyShift or io.KeyAlt or io.KeyCtrl):
            return
        if io.KeyCtrl and not (io.KeyShift or io.KeyAlt):
            b = self.select_sphere_at(psim.GetMousePos())
            log.debug("ctrl+click at %s: sphere %d", psim.GetMousePos(), b)
            return
        hit = self._pick()
        log.debug("click at %s: %s", psim.GetMousePos(), None if hit is None else hit[0])
        if hit is None:
            return
        name, position, index = hit
        if io.KeyShift and name == "shape":
            self.add_handle_at(position)
        elif io.KeyAlt and name == "shape":
            self.select_handle_at(position)

    def select_sphere_at(self, screen_xy):
        """Ctrl+click: the sphere the camera ray through the pixel ``screen_xy`` meets first.
        The spheres lie inside the shape, whose surface Polyscope's pick would return first
        (it is drawn see-through while they are shown). Returns the sphere's index, or -1."""
        import polyscope as ps

        m = self.model
        if self.trackers is None or not m.display.show_spheres:
            return -1
        _, sphere_pos, _, radii = self.trackers
        origin = self.unshown(np.asarray(ps.get_view_camera_parameters().get_position(), dtype=np.float64))
        direction = np.asarray(ps.screen_coords_to_world_ray(tuple(map(float, screen_xy))), dtype=np.float64)
        b = first_sphere_hit(origin, direction, sphere_pos(), radii)
        if b >= 0:
            m.select_sphere(b)
        return b

    def _brush_mouse(self):
        """Brush tools: a left drag on the shape paints (Ctrl erases), the wheel over the shape
        sizes the brush; off the shape the mouse moves the camera as usual."""
        import polyscope as ps
        import polyscope.imgui as psim

        m = self.model
        io = psim.GetIO()
        self.hover = None if self.over_panels() else self._pick()
        over = self.hover is not None and self.hover[0] == "shape"
        if over and io.MouseWheel != 0:
            r = float(np.clip(m.display.brush_radius * 1.15 ** io.MouseWheel, 0.002, 0.5))
            m.set_display(brush_radius=r)
        if not self.painting and over and psim.IsMouseClicked(0):
            m.begin_stroke()
            self.painting = True
        if self.painting:
            if over:
                m.paint(self.hover[1], erase=io.KeyCtrl)
            if not psim.IsMouseDown(0):
                self.painting = False
                m.end_stroke()
        # the camera listens where the brush does not
        ps.set_do_default_mouse_interaction(not (over or self.painting))

    def add_handle_at(self, position):
        """Shift+click: a handle of the geodesic disc around a picked point (posed shape)."""
        return self.model.add_handle_at(position)

    def select_handle_at(self, position):
        m = self.model
        v = self._nearest_vertex(position)
        for k, h in enumerate(m.handles):
            if v in h.vertices:
                m.select_handle(k)
                return k
        m.select_handle(-1)
        return -1

    def _nearest_vertex(self, position):
        P = self.model.posed if self.model.posed is not None else self.model.V
        return int(np.argmin(np.linalg.norm(P - np.asarray(position), axis=1)))

    def _keys(self):
        """Key chords through ImGui's input queue: a press is seen on the frame it happened
        even when the key was released before the next frame."""
        import polyscope.imgui as psim

        io = psim.GetIO()
        if io.WantCaptureKeyboard:
            return
        for b in KEY_BINDINGS:
            if chord_matches(b, io.KeyCtrl, io.KeyShift, io.KeyAlt) and \
                    psim.IsKeyPressed(getattr(psim, f"ImGuiKey_{b.key}"), False):
                panels.try_command(self.model, self.run_action, b.action)
                return

    def run_action(self, action):
        """What a key binding does: the model command behind it. Returns False when the
        action does not apply (no handle selected)."""
        m = self.model
        k = m.selected_handle
        brush_step = {"brush_smaller": 1 / 1.25, "brush_larger": 1.25}
        simple = {
            "undo": m.undo, "redo": m.redo,
            "reset_pose": m.reset_pose,
            "frame_shape": self.frame_shape,
            "save_posed": lambda: m.save_posed(self.fields["save"] or None),
            "save_session": lambda: m.save_session(self.fields["session"] or None),
            "gizmo_translate": lambda: m.set_display(gizmo_mode="translate"),
            "gizmo_rotate": lambda: m.set_display(gizmo_mode="rotate"),
            "gizmo_scale": lambda: m.set_display(gizmo_mode="scale"),
            "brush_tool": lambda: m.set_display(tool="select" if m.display.tool == "brush" else "brush"),
            "play": m.toggle_play,
            "add_key": m.add_key,
            "delete_key": m.delete_key,
            "previous_frame": lambda: m.step_frame(-1),
            "next_frame": lambda: m.step_frame(+1),
            "previous_key": lambda: m.jump_key(-1),
            "next_key": lambda: m.jump_key(+1),
            "cancel": self.cancel,
            "select_part": self.select_part_under_cursor,
        }
        per_handle = {"toggle_anchor": lambda: m.set_anchor(k, not m.handles[k].anchor),
                      "delete_handle": lambda: m.delete_handle(k),
                      "mirror_handle": lambda: m.mirror_handle(k),
                      "grow_region": lambda: m.grow_handle(k),
                      "shrink_region": lambda: m.shrink_handle(k)}
        if action in simple:
            simple[action]()
        elif action in brush_step:
            m.set_display(brush_radius=float(np.clip(m.display.brush_radius * brush_step[action], 0.002, 0.5)))
        elif action in per_handle:
            if k < 0:
                m.note("select a handle first (Alt+click, or the list)")
                return False
            per_handle[action]()
        else:
            return False
        return True

    def cancel(self):
        m = self.model
        if m.pending_save is not None:
            m.cancel_save()
        elif m.display.tool != "select":
            m.set_display(tool="select")
        elif m.playing:
            m.stop()

    def select_part_under_cursor(self):
        """L: a handle of the whole part under the mouse."""
        hit = self._pick()
        if hit is None or hit[0] != "shape":
            self.model.note("point at the shape and press L to take the part under the cursor")
            return
        self.model.add_part_handle(hit[1])

    def files_dropped(self, paths):
        if paths:
            panels.try_command(self.model, self.model.open_path, str(paths[0]))


def setup_logging():
    handlers = [logging.StreamHandler(sys.stderr)]
    try:
        cache_dir().mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(cache_dir() / "editor.log"))
    except OSError:
        pass
    level = logging.DEBUG if os.environ.get("IRBF_EDITOR_DEBUG") else logging.INFO
    logging.basicConfig(level=level, format="%(asctime)s %(name)s %(levelname)s %(message)s",
                        handlers=handlers)


def build(argv=None, backend=None):
    """Parse arguments, initialise Polyscope, open the mesh; returns the view (not shown)."""
    import polyscope as ps

    ap = argparse.ArgumentParser(prog="irbf-editor", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", nargs="?", help="mesh (.obj .ply .off .stl .glb) or session (.json); "
                                            "default: the demo creature")
    ap.add_argument("--demo", choices=["creature", "fork"], default="creature",
                    help="which demo to open without a path (fork: two nearly touching prongs)")
    ap.add_argument("--distance", choices=sorted(DISTANCE_METHODS), default=None)
    ap.add_argument("--no-cache", action="store_true")
    ap.add_argument("--no-warm", action="store_true",
                    help="do not precompute the other distance methods in the background")
    ap.add_argument("--max-fps", type=int, default=None,
                    help="cap the frame rate (saves power on a laptop)")
    args = ap.parse_args(argv)
    from irbf_core import IRBFParams

    params = IRBFParams()
    if args.distance:
        params.distance = args.distance
    model = EditorModel(params=params, cache=not args.no_cache, background=True,
                        warm_others=not args.no_warm and backend is None)
    if ps.is_initialized():
        ps.remove_all_structures()
        ps.remove_all_transformation_gizmos()
    else:
        ps.set_use_prefs_file(False)  # no .polyscope.ini / imgui.ini in the working folder
        ps.set_program_name("irbf-editor")  # the window's title, read when the window opens
        ps.set_window_size(*window.initial_window_size(window.screen_size(),
                                                       window.load_window_prefs()))
        with native_output_held():  # a failed start prints its own lines: one of ours instead
            if backend is None:
                ps.init()
            else:
                ps.set_allow_headless_backends(True)
                ps.init(backend)
    ps.set_build_default_gui_panels(False)
    ps.set_ground_plane_mode("shadow_only")
    view = EditorView(model)
    if args.max_fps:
        # Paced in the callback, not by Polyscope: its pause holds the GIL, ours lets the
        # precomputation thread run.
        ps.set_max_fps(-1)
        view.min_frame_s = 1.0 / int(args.max_fps)
    path = args.path or str(demo_mesh_path("creature" if args.demo == "creature" else "tuning_fork"))
    view.demo_axes = is_demo_path(path)
    set_scene_axes(view.demo_axes)
    view.fields["open"] = path
    try:
        model.open_path(path)
        model.note("Shift+click on the surface to add a handle")
    except IRBFError as exc:
        model.report_error(str(exc))
    ps.set_open_imgui_window_for_user_callback(False)
    ps.set_user_callback(view.frame)
    ps.set_files_dropped_callback(view.files_dropped)
    return view


@contextlib.contextmanager
def native_output_held():
    """Hold what native code writes to standard output and error in the block (Polyscope's
    messages as it starts a window), and write it out afterwards only if the block succeeds:
    a window that cannot open is then one line of ours (:func:`window_error`), not five of
    Polyscope's before it."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    held = tempfile.TemporaryFile()
    try:
        os.dup2(held.fileno(), 1)
        os.dup2(held.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            if not failed:
                held.seek(0)
                sys.stderr.write(held.read().decode(errors="replace"))
                sys.stderr.flush()
    finally:
        for fd in saved:
            os.close(fd)
        held.close()


def window_error(exc, environ=os.environ):
    """The one line saying why no window could open."""
    text = str(exc)
    if "backend" not in text and "glfw" not in text.lower():
        return f"cannot open a window: {text.splitlines()[0][:160]}"
    display = environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")
    if not display:
        return "cannot open a window: no display (DISPLAY is not set)"
    return f"cannot open a window on display '{display}' (is an X server running there?)"


def stop_on_signals():
    """SIGTERM, SIGHUP (a logout, a closed terminal, a session manager) and SIGINT (Ctrl+C)
    close the window as its close button does, so the session is autosaved and the background
    processes stop. Python runs the handler in the next frame's callback, from where
    ``ps.unshow()`` ends the loop."""
    import signal

    import polyscope as ps

    def stop(signum, _frame):
        log.info("closing: %s", signal.Signals(signum).name)
        ps.unshow()

    for name in ("SIGTERM", "SIGHUP", "SIGINT"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), stop)


def main(argv=None):
    setup_logging()
    try:
        view = build(argv)
    except IRBFError as exc:
        sys.stderr.write(f"irbf-editor: error: {exc}\n")
        return 2
    except RuntimeError as exc:
        sys.stderr.write(f"irbf-editor: error: {window_error(exc)}\n")
        sys.stderr.flush()
        # Polyscope's own exit hook would add a traceback about its failed initialisation.
        os._exit(2)
    import atexit

    import polyscope as ps

    atexit.register(view.model.autosave, True)  # also when the window is closed
    stop_on_signals()
    ps.show()
    window.save_window_prefs(ps.get_window_size())
    view.model.autosave(force=True)
    view.model.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
