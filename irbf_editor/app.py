"""The Polyscope view: draws the :class:`EditorModel` and turns mouse and keys into its commands.

    irbf-editor [MESH | SESSION.json] [--distance NAME] [--no-cache]

Shift+click on the surface adds a handle; dragging a gizmo poses; the panel has the rest.
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import traceback
from pathlib import Path

import numpy as np

from irbf_core import IRBFError
from irbf_core.distances import DISTANCE_METHODS
from irbf_core.sampling import SAMPLING_METHODS

from .model import EditorModel

log = logging.getLogger("irbf_editor")

ASSETS = Path(__file__).resolve().parents[1] / "assets"
DISTANCE_LABELS = {"euclidean": "Euclidean", "fmm": "FMM", "mvc": "MVC", "heat": "Heat"}
BASE_COLOR = np.array([0.85, 0.78, 0.62])
HANDLE_COLOR = np.array([0.95, 0.45, 0.1])
ANCHOR_COLOR = np.array([0.2, 0.45, 0.95])
SELECTED_COLOR = np.array([1.0, 0.85, 0.1])
HELP = [
    ("Shift + click", "add a handle on the surface (region radius in the panel)"),
    ("drag a gizmo", "move or rotate the selected handle"),
    ("Alt + click", "select the handle under the cursor"),
    ("Ctrl + click", "select the sphere under the cursor (spheres shown)"),
    ("Delete", "delete the selected handle"),
    ("A", "turn the selected handle into an anchor and back"),
    ("Ctrl + Z / Ctrl + Y", "undo / redo"),
    ("Ctrl + S", "save the posed mesh"),
    ("R", "reset the pose"),
]


def demo_mesh_path(name="creature"):
    """Path of a demo mesh in assets/, made by the project's code if it is not there."""
    path = ASSETS / f"{name}.obj"
    if path.exists():
        return path
    from irbf_core import save_mesh
    from irbf_core.cache import cache_dir
    from irbf_core.shapes import creature, tuning_fork

    out = cache_dir() / f"{name}.obj"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        V, F = creature() if name == "creature" else tuning_fork(subdivisions=4)
        save_mesh(out, V, F)
    return out


class EditorView:
    """Polyscope structures, gizmos and the panel for one :class:`EditorModel`."""

    def __init__(self, model: EditorModel):
        self.model = model
        self.region_radius = 0.05      # fraction of the diagonal
        self.show_spheres = False
        self.sphere_transparency = 0.35
        self.show_centers = False
        self.allow_gizmo_scaling = False
        self._pending = {}            # slider values not yet applied (applied on release)
        self.expand_all = False       # open every panel section (tests, screenshots)
        self.path_field = ""
        self.save_field = ""
        self.session_field = "session.json"
        self.drawn_version = -1
        self.drawn_mesh = None
        self.gizmos = {}               # handle index -> (gizmo, last matrix)
        self.dragging = None
        self.trackers = None
        self.frame_count = 0
        self.centers_field = model.params.n_centers

    # ------------------------------------------------------------------ scene
    def _diag(self):
        m = self.model
        return float(np.linalg.norm(np.ptp(m.V, axis=0))) if m.V is not None else 1.0

    def _sync_scene(self, pose_changed=False):
        import polyscope as ps

        m = self.model
        if m.V is None:
            return
        if self.drawn_mesh is not m.V:
            ps.remove_all_structures()
            self._remove_gizmos()
            self.mesh = ps.register_surface_mesh("shape", m.V, m.F, smooth_shade=True,
                                                 color=tuple(BASE_COLOR))
            self.drawn_mesh = m.V
            self.trackers = None
            self._spheres_key = None  # remove_all_structures dropped the point clouds
            self.drawn_version = -1
            self.save_field = str(Path(m.mesh_path).with_name(Path(m.mesh_path).stem + "-posed.obj")) \
                if m.mesh_path else "posed.obj"
            ps.reset_camera_to_home_view()
        d = m.deformer
        if d is not None and (self.trackers is None or self.trackers[0] is not d):
            sc, sr = d.sphere_geometry()
            self.trackers = (d, d.point_tracker(sc), d.point_tracker(d.center_positions()), sr)
            self.drawn_version = -1
        if self.drawn_version != m.version and self.dragging is None:
            self._draw_handles()
            self.drawn_version = m.version
        self._draw_spheres(pose_changed)

    def _draw_handles(self):
        m = self.model
        colors = np.tile(BASE_COLOR, (m.V.shape[0], 1))
        for k, h in enumerate(m.handles):
            colors[h.vertices] = ANCHOR_COLOR if h.anchor else HANDLE_COLOR
            if k == m.selected_handle:
                colors[h.vertices] = 0.5 * colors[h.vertices] + 0.5 * SELECTED_COLOR
        self.mesh.add_color_quantity("handles", colors, enabled=True)
        self._sync_gizmos()

    def _sync_gizmos(self):
        """One gizmo per free handle. They are only recreated when the set of handles changes
        (a live gizmo must outlive edits: ImGuizmo may be holding it), otherwise moved to where
        the document says (after an undo, a session load)."""
        import polyscope as ps

        m = self.model
        layout = tuple((k, h.anchor, h.vertices.size) for k, h in enumerate(m.handles))
        if layout != getattr(self, "_gizmo_layout", None):
            self._remove_gizmos()
            for k, h in enumerate(m.handles):
                if h.anchor:
                    continue
                g = ps.add_transformation_gizmo(f"handle {k}")
                g.set_transform(h.gizmo_matrix())
                g.set_allow_scaling(self.allow_gizmo_scaling)
                g.set_enabled(True)
                self.gizmos[k] = (g, h.gizmo_matrix())
            self._gizmo_layout = layout
            return
        for k, (g, last) in self.gizmos.items():
            M = m.handles[k].gizmo_matrix()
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
        d, sphere_pos, center_pos, radii = self.trackers
        key = (id(d), self.show_spheres, self.show_centers, self.sphere_transparency,
               self.model.selected_sphere)
        if key == getattr(self, "_spheres_key", None):
            if pose_changed and self.show_spheres:
                ps.get_point_cloud("spheres").update_point_positions(sphere_pos())
            if pose_changed and self.show_centers:
                ps.get_point_cloud("centers").update_point_positions(center_pos())
            return
        self._spheres_key = key
        self.mesh.set_transparency(0.45 if self.show_spheres else 1.0)
        if self.show_spheres:
            pc = ps.register_point_cloud("spheres", sphere_pos(), enabled=True,
                                         transparency=self.sphere_transparency)
            pc.add_scalar_quantity("radius", radii)
            pc.set_point_radius_quantity("radius", autoscale=False)
            sel = np.zeros(len(radii))
            if 0 <= self.model.selected_sphere < len(radii):
                sel[self.model.selected_sphere] = 1.0
            pc.add_scalar_quantity("selected", sel, enabled=True, cmap="reds")
        elif ps.has_point_cloud("spheres"):
            ps.remove_point_cloud("spheres")
        if self.show_centers:
            ps.register_point_cloud("centers", center_pos(), enabled=True, radius=0.004,
                                    color=(0.1, 0.6, 0.3))
        elif ps.has_point_cloud("centers"):
            ps.remove_point_cloud("centers")

    # ------------------------------------------------------------------ per frame
    def frame(self):
        """The Polyscope user callback: never lets an exception escape (the app keeps
        running; the message goes to the panel and the log)."""
        try:
            self._frame()
        except IRBFError as exc:
            self.model.error = str(exc)
        except Exception as exc:
            self.model.error = f"{type(exc).__name__}: {exc}"
            log.error("error in frame: %s", traceback.format_exc())
        try:
            self._panel()
        except Exception as exc:  # a broken panel must not kill the app either
            log.error("error in panel: %s", traceback.format_exc())
            self.model.error = f"panel: {type(exc).__name__}: {exc}"

    def _frame(self):
        import polyscope.imgui as psim

        m = self.model
        self.frame_count += 1
        self._read_gizmos()
        self._mouse()
        self._keys()
        pose_changed = m.step()
        if pose_changed:
            self.mesh.update_vertex_positions(m.posed)
            if self.frame_count % 10 == 0:
                m.update_stats()
        if self.dragging is None:
            m.autosave()
        self._sync_scene(pose_changed)
        if self.dragging is not None and not psim.IsMouseDown(0):
            self.end_drag()

    def _read_gizmos(self):
        m = self.model
        for k, (g, last) in list(self.gizmos.items()):
            if k >= len(m.handles):
                continue
            G = np.asarray(g.get_transform(), dtype=np.float64)
            if not np.allclose(G, last, atol=1e-9):
                self.drag(k, G)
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

    def _mouse(self):
        import polyscope as ps
        import polyscope.imgui as psim

        io = psim.GetIO()
        if io.WantCaptureMouse or not psim.IsMouseClicked(0):
            return
        if not (io.KeyShift or io.KeyAlt or io.KeyCtrl):
            return
        x, y = psim.GetMousePos()
        pick = ps.pick(screen_coords=(x, y))
        if not pick.is_hit:
            return
        if io.KeyShift and pick.structure_name == "shape":
            self.add_handle_at(pick.position)
        elif io.KeyAlt and pick.structure_name == "shape":
            self.select_handle_at(pick.position)
        elif io.KeyCtrl and pick.structure_name == "spheres":
            self.model.selected_sphere = int(pick.local_index)
            self.model.version += 1

    def add_handle_at(self, position):
        """Shift+click: a handle at a picked point (in the posed shape) of the region radius."""
        m = self.model
        rest_point = self._rest_point(position)
        return m.add_handle(rest_point, self.region_radius * self._diag())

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

    def _rest_point(self, position):
        # A pick lands on the posed surface: its nearest vertex's rest position is the handle's.
        return self.model.V[self._nearest_vertex(position)]

    def _keys(self):
        import polyscope.imgui as psim

        io = psim.GetIO()
        if io.WantCaptureKeyboard:
            return
        m = self.model
        if io.KeyCtrl and psim.IsKeyPressed(psim.ImGuiKey_Z, False):
            m.undo()
        elif io.KeyCtrl and psim.IsKeyPressed(psim.ImGuiKey_Y, False):
            m.redo()
        elif io.KeyCtrl and psim.IsKeyPressed(psim.ImGuiKey_S, False):
            m.save_posed(self.save_field)
        elif psim.IsKeyPressed(psim.ImGuiKey_Delete, False) and m.selected_handle >= 0:
            m.delete_handle(m.selected_handle)
        elif psim.IsKeyPressed(psim.ImGuiKey_A, False) and m.selected_handle >= 0:
            m.set_anchor(m.selected_handle, not m.handles[m.selected_handle].anchor)
        elif psim.IsKeyPressed(psim.ImGuiKey_R, False) and not io.KeyCtrl:
            m.reset_pose()

    # ------------------------------------------------------------------ panel
    def _try(self, fn, *args):
        try:
            fn(*args)
            self.model.error = ""
        except IRBFError as exc:
            self.model.error = str(exc)

    PANEL_WIDTH = 340

    def _panel(self):
        import polyscope.imgui as psim

        io = psim.GetIO()
        width = io.DisplaySize[0] if hasattr(io, "DisplaySize") else 1280
        psim.SetNextWindowPos((float(width) - self.PANEL_WIDTH - 10, 10), psim.ImGuiCond_Always)
        psim.SetNextWindowSize((self.PANEL_WIDTH, 0), psim.ImGuiCond_Always)
        psim.Begin("irbf-editor", True)
        try:
            self._panel_body()
        finally:
            psim.End()

    def _panel_body(self):
        import polyscope.imgui as psim

        m = self.model
        psim.PushItemWidth(150)
        if m.error:
            psim.PushTextWrapPos(self.PANEL_WIDTH - 20)
            psim.TextColored((1.0, 0.35, 0.3, 1.0), m.error)
            psim.PopTextWrapPos()
            if psim.Button("dismiss"):
                m.error = ""
        if m.status:
            psim.TextUnformatted(m.status)
        if m.restore_offer is not None:
            psim.TextColored((1.0, 0.8, 0.3, 1.0), "An autosaved session of this mesh exists.")
            if psim.Button("Restore it"):
                self._try(m.restore_autosave)
            psim.SameLine()
            if psim.Button("Discard"):
                m.discard_autosave()
        if m.progress is not None:
            fraction, stage = m.progress
            psim.ProgressBar(float(fraction), overlay=f"{stage} {100 * fraction:.0f}%")

        if psim.CollapsingHeader("File", self._open_flag(True)):
            _, self.path_field = psim.InputText("##open", self.path_field)
            psim.SameLine()
            if psim.Button("Open mesh/session"):
                path = self.path_field.strip()
                self._try(m.load_session if path.endswith(".json") else m.open_mesh, path)
            _, self.save_field = psim.InputText("##save", self.save_field)
            psim.SameLine()
            if psim.Button("Save posed (Ctrl+S)"):
                self._try(m.save_posed, self.save_field)
            _, self.session_field = psim.InputText("##session", self.session_field)
            psim.SameLine()
            if psim.Button("Save session"):
                self._try(m.save_session, self.session_field)
            psim.SameLine()
            if psim.Button("Load"):
                self._try(m.load_session, self.session_field)

        if psim.CollapsingHeader("Interior distance", self._open_flag(True)):
            names = list(DISTANCE_METHODS)
            current = names.index(m.params.distance)
            changed, pick = psim.Combo("distance", current, [DISTANCE_LABELS[n] for n in names])
            if changed and pick != current:
                self._try(m.set_distance, names[pick])

        if psim.CollapsingHeader("Handles", self._open_flag(True)):
            _, self.region_radius = psim.SliderFloat("region radius", self.region_radius,
                                                     0.0, 0.3, "%.3f diag")
            changed, self.allow_gizmo_scaling = psim.Checkbox("gizmos can scale",
                                                              self.allow_gizmo_scaling)
            if changed:
                self._gizmo_layout = None  # recreate the gizmos with the new setting
                self.drawn_version = -1
            for k, h in enumerate(m.handles):
                label = f"{h.name}: {h.vertices.size} vertices" + (" (anchor)" if h.anchor else "")
                if psim.Selectable(label, k == m.selected_handle):
                    m.select_handle(k)
            k = m.selected_handle
            if k >= 0:
                if psim.Button("Delete"):
                    self._try(m.delete_handle, k)
                psim.SameLine()
                if psim.Button("Make free" if m.handles[k].anchor else "Make anchor"):
                    self._try(m.set_anchor, k, not m.handles[k].anchor)
            if psim.Button("Undo"):
                m.undo()
            psim.SameLine()
            if psim.Button("Redo"):
                m.redo()
            psim.SameLine()
            if psim.Button("Reset pose"):
                m.reset_pose()

        if psim.CollapsingHeader("Parameters", self._open_flag(False)):
            p = m.params
            changed, value = psim.InputInt("centres", self.centers_field)
            if changed:
                self.centers_field = max(4, value)
            psim.SameLine()
            if psim.Button("apply") and self.centers_field != p.n_centers:
                self._try(m.set_param, "n_centers", int(self.centers_field))
            methods = list(SAMPLING_METHODS[:2])
            changed, pick = psim.Combo("sampling", methods.index(p.sampling)
                                       if p.sampling in methods else 0, methods)
            if changed:
                self._try(m.set_param, "sampling", methods[pick])
            self._param_slider("max spheres", "max_spheres", int, 20, 1000)
            self._param_slider("max overlap", "max_overlap", float, 0.0, 0.9)
            self._param_slider("h", "h", float, 0.02, 0.5)
            self._param_slider("rim weight (bending)", "rim_weight", float, 0.0, 1.0)
            self._param_slider("log10 lambda", "lam", float, -12.0, -3.0, log=True)
            self._param_slider("log10 constraint weight", "constraint_weight", float, 1.0, 7.0,
                               log=True)
            changed, value = psim.SliderInt("iterations per frame", m.iterations_per_frame, 1, 50)
            if changed:
                m.iterations_per_frame = int(value)

        if psim.CollapsingHeader("Spheres: local shape and volume", self._open_flag(False)):
            changed, self.show_spheres = psim.Checkbox("show spheres", self.show_spheres)
            changed, self.sphere_transparency = psim.SliderFloat("transparency",
                                                                 self.sphere_transparency, 0.05, 1.0)
            changed, self.show_centers = psim.Checkbox("show IRBF centres", self.show_centers)
            if m.sphere_scales is not None:
                nb = m.sphere_scales.shape[0]
                changed, b = psim.SliderInt("sphere", max(m.selected_sphere, 0), 0, nb - 1)
                if changed:
                    m.selected_sphere = int(b)
                    m.version += 1
                b = max(m.selected_sphere, 0)
                s = m.sphere_scales[b]
                changed, u = psim.SliderFloat("uniform scale", float(np.cbrt(np.prod(s))), 0.3, 3.0)
                if changed:
                    self._try(m.set_sphere_scale, b, np.full(3, u))
                changed, xyz = psim.SliderFloat3("per-axis scale", tuple(float(v) for v in s), 0.3, 3.0)
                if changed:
                    self._try(m.set_sphere_scale, b, np.asarray(xyz))

        if psim.CollapsingHeader("Stats", self._open_flag(True)):
            st = m.stats
            psim.TextUnformatted(f"solve {st['solve_ms']:.2f} ms ({m.iterations_per_frame} it)")
            psim.TextUnformatted(f"evaluate {st['eval_ms']:.2f} ms")
            psim.TextUnformatted(f"energy {st['energy']:.3e}")
            psim.TextUnformatted(f"constraint error {100 * st['constraint_error']:.3f}% diag")
            if m.V is not None:
                psim.TextUnformatted(f"{m.V.shape[0]} vertices, {len(m.handles)} handles")

        if psim.CollapsingHeader("Help", self._open_flag(False)):
            for keys, what in HELP:
                psim.TextUnformatted(f"{keys}: {what}")
            psim.TextUnformatted("Drop a mesh file on the window to open it.")
        psim.PopItemWidth()

    def _open_flag(self, default_open):
        import polyscope.imgui as psim

        if self.expand_all:  # ImGui remembers a collapsed header: force it open
            psim.SetNextItemOpen(True, psim.ImGuiCond_Always)
        return psim.ImGuiTreeNodeFlags_DefaultOpen if default_open else 0

    def _param_slider(self, label, name, kind, lo, hi, log=False):
        """A slider for a document parameter: it moves freely and the parameter changes once,
        when the slider is released (one undo step; no recomputation per tick)."""
        import polyscope.imgui as psim

        value = self._pending.get(name, getattr(self.model.params, name))
        shown = float(np.log10(value)) if log else value
        if kind is int:
            changed, shown = psim.SliderInt(label, int(shown), int(lo), int(hi))
        else:
            changed, shown = psim.SliderFloat(label, float(shown), float(lo), float(hi))
        if changed:
            self._pending[name] = kind(10.0 ** shown) if log else kind(shown)
        if psim.IsItemDeactivatedAfterEdit() and name in self._pending:
            self._try(self.model.set_param, name, self._pending.pop(name))

    def files_dropped(self, paths):
        if paths:
            path = str(paths[0])
            self._try(self.model.load_session if path.endswith(".json") else self.model.open_mesh, path)


def setup_logging():
    from irbf_core.cache import cache_dir

    handlers = [logging.StreamHandler(sys.stderr)]
    try:
        cache_dir().mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(cache_dir() / "editor.log"))
    except OSError:
        pass
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s",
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
    args = ap.parse_args(argv)
    from irbf_core import IRBFParams

    params = IRBFParams()
    if args.distance:
        params.distance = args.distance
    model = EditorModel(params=params, cache=not args.no_cache, background=True)
    if ps.is_initialized():
        ps.remove_all_structures()
        ps.remove_all_transformation_gizmos()
    elif backend is None:
        ps.init()
    else:
        ps.set_allow_headless_backends(True)
        ps.init(backend)
    ps.set_program_name("irbf-editor")
    ps.set_ground_plane_mode("shadow_only")
    view = EditorView(model)
    path = args.path or str(demo_mesh_path("creature" if args.demo == "creature" else "tuning_fork"))
    if not args.path:
        ps.set_up_dir("z_up")
        ps.set_front_dir("neg_y_front")
    view.path_field = path
    try:
        if path.endswith(".json"):
            model.load_session(path)
        else:
            model.open_mesh(path)
    except IRBFError as exc:
        model.error = str(exc)
    ps.set_open_imgui_window_for_user_callback(False)
    ps.set_user_callback(view.frame)
    ps.set_files_dropped_callback(view.files_dropped)
    if not model.error:
        model.status = "Shift+click on the surface to add a handle"
    return view


def main(argv=None):
    setup_logging()
    try:
        view = build(argv)
    except IRBFError as exc:
        sys.stderr.write(f"irbf-editor: error: {exc}\n")
        return 2
    except RuntimeError as exc:
        reason = "no display (is DISPLAY set?)" if "backend" in str(exc) or "glfw" in str(exc).lower() \
            else str(exc).splitlines()[0][:160]
        sys.stderr.write(f"irbf-editor: error: cannot open a window: {reason}\n")
        sys.stderr.flush()
        # Polyscope's own exit hook would add a traceback about its failed initialisation.
        os._exit(2)
    import atexit

    import polyscope as ps

    atexit.register(view.model.autosave, True)  # also when the window is closed
    ps.show()
    view.model.autosave(force=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
