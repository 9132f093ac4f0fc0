"""The ImGui panels of the view: every button, field and slider calls a model command.

The main panel sits on the left at a fixed place and the timeline along the bottom
(:func:`irbf_editor.window.layout`); the panel's height is limited to the window, so it scrolls
instead of running off the screen, and text wraps at its edge. Windows and popups are opaque.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from irbf_core import DISTANCE_LABELS, DISTANCE_METHODS, IRBFError, SAMPLING_METHODS, plural

from . import colors, timeline
from .keys import help_lines

ERROR_COLOR = (1.0, 0.35, 0.3, 1.0)
NOTE_COLOR = (1.0, 0.8, 0.3, 1.0)
WINDOW_BG = (0.09, 0.09, 0.11, 0.97)
POPUP_BG = (0.13, 0.13, 0.16, 1.0)
KEY_COLOR = (1.0, 0.75, 0.2)


def try_command(model, fn, *args, **kwargs):
    """Run a model command; a refused one (IRBFError) shows its one line in the panel."""
    try:
        return fn(*args, **kwargs)
    except IRBFError as exc:
        model.report_error(str(exc))
        return None


def _fixed_window(psim, title, rect):
    """A window at a fixed place, no title bar (nothing to close or drag away)."""
    x, y, w, h = rect
    psim.SetNextWindowPos((float(x), float(y)), psim.ImGuiCond_Always)
    psim.SetNextWindowSize((float(w), float(h)), psim.ImGuiCond_Always)
    flags = psim.ImGuiWindowFlags_NoMove | psim.ImGuiWindowFlags_NoResize | \
        psim.ImGuiWindowFlags_NoCollapse | psim.ImGuiWindowFlags_NoTitleBar
    psim.Begin(title, True, flags)


def draw(view):
    """All panels of one frame."""
    import polyscope.imgui as psim

    psim.PushStyleColor(psim.ImGuiCol_WindowBg, WINDOW_BG)
    psim.PushStyleColor(psim.ImGuiCol_PopupBg, POPUP_BG)
    try:
        _fixed_window(psim, "irbf-editor", view.layout.panel)
        try:
            main_panel(view)
        finally:
            psim.End()
        _fixed_window(psim, "Timeline", view.layout.timeline)
        try:
            timeline_panel(view)
        finally:
            psim.End()
    finally:
        psim.PopStyleColor(2)


def section(view, title, default_open=True):
    """A collapsing header; ``view.expand_all`` opens them all and ``view.open_sections``
    (title -> bool) sets some (ImGui remembers a header's state: tests and screenshots force
    it)."""
    import polyscope.imgui as psim

    if title in view.open_sections:
        psim.SetNextItemOpen(bool(view.open_sections[title]), psim.ImGuiCond_Always)
    elif view.expand_all:
        psim.SetNextItemOpen(True, psim.ImGuiCond_Always)
    return psim.CollapsingHeader(title, psim.ImGuiTreeNodeFlags_DefaultOpen if default_open else 0)


#: Text lines kept for the status, an error and the save / restore prompts (more scrolls).
STATUS_LINES = 4


def main_panel(view):
    import polyscope.imgui as psim

    psim.PushItemWidth(-110)
    psim.TextColored((0.55, 0.85, 0.7, 1.0), "irbf-editor")
    if view.model.mesh_path:
        psim.SameLine()
        psim.TextDisabled(Path(view.model.mesh_path).name)
    # A block of fixed height: a status of two lines, an error with its button or a prompt
    # moved every control below it, and a click aimed from the last frame hit another.
    height = STATUS_LINES * psim.GetTextLineHeightWithSpacing()
    psim.BeginChild("status", (0.0, float(height)))
    status_lines(view)
    psim.EndChild()
    if section(view, "File"):
        file_section(view)
    if section(view, "Handles"):
        handles_section(view)
    if view.model.selected_handle >= 0 and section(view, "Transform of the selected handle"):
        transform_section(view)
    if section(view, "Symmetry", False):
        symmetry_section(view)
    if section(view, "Pose library", False):
        poses_section(view)
    if section(view, "Interior distance"):
        distance_section(view)
    if section(view, "Centre density", False):
        density_section(view)
    if section(view, "Parameters", False):
        parameters_section(view)
    if section(view, "Spheres: local shape and volume", False):
        spheres_section(view)
    if section(view, "Display"):
        display_section(view)
    if section(view, "Stats"):
        stats_section(view)
    if section(view, "Help", False):
        for keys, what in help_lines():
            psim.TextWrapped(f"{keys}: {what}")
        psim.TextWrapped("Drop a mesh or session file on the window to open it.")
    psim.PopItemWidth()


def status_lines(view):
    import polyscope.imgui as psim

    m = view.model
    if m.error:
        psim.PushStyleColor(psim.ImGuiCol_Text, ERROR_COLOR)
        psim.TextWrapped(m.error)
        psim.PopStyleColor(1)
        if psim.Button("dismiss"):
            m.dismiss_error()
    if m.pending_save is not None:
        psim.PushStyleColor(psim.ImGuiCol_Text, NOTE_COLOR)
        psim.TextWrapped(f"{m.pending_save.path.name} exists in {m.pending_save.path.parent}.")
        psim.PopStyleColor(1)
        if psim.Button("Overwrite"):
            try_command(m, m.confirm_save)
        psim.SameLine()
        if psim.Button("Cancel (Esc)"):
            m.cancel_save()
    elif m.status:
        psim.TextWrapped(m.status)
    if m.restore_offer is not None:
        psim.PushStyleColor(psim.ImGuiCol_Text, NOTE_COLOR)
        psim.TextWrapped("An autosaved session of this mesh exists.")
        psim.PopStyleColor(1)
        if psim.Button("Restore it"):
            try_command(m, m.restore_autosave)
        psim.SameLine()
        if psim.Button("Discard"):
            m.discard_autosave()
    if m.progress is not None:
        fraction, stage = m.progress
        psim.ProgressBar(float(fraction), (-1, 0), f"{stage} {100 * fraction:.0f}%")


def path_field(view, name, hint, width=-1):
    """A text field for a path (its content is view state), full width or ``width`` as
    ImGui's item widths. A click selects the whole path, so what is typed replaces it;
    returns True when Enter is pressed in it."""
    import polyscope.imgui as psim

    flags = psim.ImGuiInputTextFlags_AutoSelectAll | psim.ImGuiInputTextFlags_EnterReturnsTrue
    psim.PushItemWidth(width)
    entered, view.fields[name] = psim.InputTextWithHint(f"##{name}", hint, view.fields[name], flags)
    psim.PopItemWidth()
    return bool(entered)


def file_section(view):
    import polyscope.imgui as psim

    m = view.model
    entered = path_field(view, "open", "mesh, cloud, tetrahedra or session to open")
    if psim.Button("Open") or entered:
        try_command(m, m.open_path, view.fields["open"])
    psim.TextWrapped(f"Saves go to: {m.save_folder}")
    entered = path_field(view, "save_folder", "another save folder")
    if psim.Button("Use this folder") or entered:
        try_command(m, m.set_save_folder, view.fields["save_folder"])
    stem = m.stem() if m.V is not None else "mesh"
    own = m._own_extension(m.object) if m.object is not None else ".obj"
    entered = path_field(view, "save", f"{stem}-posed{own}")
    if psim.Button("Save posed (Ctrl+S)") or entered:
        try_command(m, m.save_posed, view.fields["save"] or None)
    entered = path_field(view, "session", f"{stem}-session.json")
    if psim.Button("Save session (Ctrl+Shift+S)") or entered:
        try_command(m, m.save_session, view.fields["session"] or None)
    psim.SameLine()
    if psim.Button("Load session"):
        try_command(m, m.load_session, view.fields["session"] or f"{stem}-session.json")
    attach_section(view)
    if m.save_log:
        psim.TextUnformatted("Saved:")
        for entry in m.save_log[-6:]:
            psim.TextWrapped(f"  {entry.when} {entry.kind}: {entry.path.name}")


def attach_section(view):
    """Attach: meshes and clouds that ride along with the shape, saved with the pose."""
    import polyscope.imgui as psim

    m = view.model
    entered = path_field(view, "attach", "a mesh or cloud to attach (eyes, clothes, a copy)")
    if psim.Button("Attach") or entered:
        try_command(m, m.attach, view.fields["attach"])
    for k, path in enumerate(list(m.doc.attachments)):
        if psim.Button(f"Detach##attached{k}"):
            try_command(m, m.detach, k)
        psim.SameLine()
        psim.TextUnformatted(Path(path).name)


def handles_section(view):
    import polyscope.imgui as psim

    m = view.model
    d = m.display
    for k, h in enumerate(m.handles):
        label = f"{h.name}: {h.vertices.size} vertices" + (" (anchor)" if h.anchor else "") \
            + (" (mirrored)" if h.mirror is not None else "")
        if psim.Selectable(f"{label}##{h.uid}", k == m.selected_handle):
            try_command(m, m.select_handle, k)
    k = m.selected_handle
    if k >= 0:
        h = m.handles[k]
        if psim.Button("Delete (X)"):
            try_command(m, m.delete_handle, k)
        psim.SameLine()
        if psim.Button("Free (P)" if h.anchor else "Anchor (P)"):
            try_command(m, m.set_anchor, k, not h.anchor)
        psim.SameLine()
        if psim.Button("Mirror (M)"):
            try_command(m, m.mirror_handle, k)
        if psim.Button("Grow (Ctrl+=)"):
            try_command(m, m.grow_handle, k)
        psim.SameLine()
        if psim.Button("Shrink (Ctrl+-)"):
            try_command(m, m.shrink_handle, k)
    if psim.Button("Undo"):
        m.undo()
    psim.SameLine()
    if psim.Button("Redo"):
        m.redo()
    psim.SameLine()
    if psim.Button("Reset pose (Alt+R)"):
        m.reset_pose()
    radio_row("gizmo", (("translate", "move W"), ("rotate", "turn E"), ("scale", "scale R")),
              d.gizmo_mode, lambda v: m.set_display(gizmo_mode=v))
    radio_row("axes", (("world", "world"), ("local", "local")), d.gizmo_space,
              lambda v: m.set_display(gizmo_space=v))
    radio_row("mouse", (("select", "select"), ("brush", "brush B")), d.tool,
              lambda v: m.set_display(tool=v))
    radius = d.region_radius if d.region_radius is not None else 0.0
    changed, radius = psim.SliderFloat("click radius", radius, 0.0, 0.2,
                                       "default" if d.region_radius is None else "%.3f diag")
    if changed:
        try_command(m, m.set_display, region_radius=None if radius <= 1e-4 else float(radius))
    changed, r = psim.SliderFloat("brush radius", d.brush_radius, 0.005, 0.3, "%.3f diag")
    if changed:
        try_command(m, m.set_display, brush_radius=float(r))
    psim.TextWrapped("Shift+click: a round patch; L over a limb: the whole limb; brush: paint "
                     "(Ctrl erases, wheel sizes).")
    legend(colors.HANDLE_LEGEND)


def radio_row(title, choices, current, choose):
    """A label and a row of radio buttons (value, label); ``choose(value)`` on a click."""
    import polyscope.imgui as psim

    psim.TextUnformatted(f"{title}:")
    for j, (value, label) in enumerate(choices):
        psim.SameLine(60 + 92 * j)
        if psim.RadioButton(f"{label}##{title}", current == value) and current != value:
            choose(value)


def legend(entries):
    """Coloured squares with their meaning, two per line."""
    import polyscope.imgui as psim

    for j, (label, rgb) in enumerate(entries):
        if j % 2 == 1:
            psim.SameLine(160)
        psim.ColorButton(f"##legend{label}", (*map(float, rgb), 1.0),
                         psim.ImGuiColorEditFlags_NoTooltip, (12, 12))
        psim.SameLine()
        psim.TextUnformatted(label)


def transform_section(view):
    """Typed or dragged translation, rotation (degrees) and scale of the selected handle."""
    import polyscope.imgui as psim

    m = view.model
    k = m.selected_handle
    h = m.handles[k]
    if h.anchor:
        psim.TextWrapped("An anchor holds its vertices where they are (P frees it).")
        return
    t, r, s = m.handle_fields(k)
    space = m.display.gizmo_space
    io = psim.GetIO()
    for kind, values, speed in (("translate", t, 0.002 * m.diagonal()), ("rotate", r, 0.5),
                                ("scale", s, 0.005)):
        changed, new = psim.DragFloat3(f"{kind}##field", tuple(float(v) for v in values), speed)
        if psim.IsItemActivated():
            m.begin_drag()
        if changed:
            new = np.asarray(new, dtype=np.float64)
            typed = io.WantTextInput
            if space == "local" and not typed and kind != "scale":
                try_command(m, m.nudge_handle, k, kind, new - values, "local", record=False)
            else:
                fields = {"translate": t, "rotate": r, "scale": s}
                fields[kind] = new
                try_command(m, m.set_handle_fields, k, fields["translate"], fields["rotate"],
                            fields["scale"], record=False)
    psim.TextWrapped(f"Drag a value ({space} axes), or Ctrl+click it to type. Rotation: degrees "
                     "about x, y, z in turn; scale: along the handle's axes.")


def symmetry_section(view):
    import polyscope.imgui as psim

    m = view.model
    doc = m.doc
    if psim.Button("Detect the mirror plane"):
        try_command(m, m.detect_symmetry)
    if doc.symmetry is not None:
        n, d = doc.symmetry[:3], doc.symmetry[3]
        psim.TextWrapped(f"plane: n = ({n[0]:.3f}, {n[1]:.3f}, {n[2]:.3f}), d = {d:.4f}")
        plane = tuple(float(x) for x in doc.symmetry)
        if plane != view.fields.get("plane_of_document"):
            # The fields show a plane the document takes (detected, loaded, undone); the user's
            # edits stay until the document's plane changes.
            view.fields["plane"] = view.fields["plane_of_document"] = plane
    changed, plane = psim.InputFloat4("n, d", tuple(view.fields["plane"]))
    if changed:
        view.fields["plane"] = tuple(plane)
    if psim.Button("Use this plane"):
        p = view.fields["plane"]
        try_command(m, m.set_symmetry_plane, p[:3], p[3])
    changed, on = psim.Checkbox("mirror posing", doc.mirror_posing)
    if changed:
        try_command(m, m.set_mirror_posing, on)
    psim.TextWrapped("Mirror (M) adds the mirror image of the selected handle; with mirror "
                     "posing on, moving one moves the other by the reflected motion.")


def poses_section(view):
    import polyscope.imgui as psim

    m = view.model
    entered = path_field(view, "pose_name", "name of the current pose")
    if psim.Button("Store the pose") or entered:
        try_command(m, m.store_pose, view.fields["pose_name"])
        if not m.error:
            view.fields["pose_name"] = ""
    for name in list(m.doc.poses):
        if psim.Button(f"Apply##{name}"):
            try_command(m, m.apply_pose, name)
        psim.SameLine()
        if psim.Button(f"Delete##{name}"):
            try_command(m, m.delete_pose, name)
        psim.SameLine()
        psim.TextUnformatted(name)
    entered = path_field(view, "pose", f"{m.stem() if m.V is not None else 'mesh'}-pose.json")
    if psim.Button("Export POSE.json (irbf pose)") or entered:
        try_command(m, m.export_pose, view.fields["pose"] or None)


def distance_section(view):
    import polyscope.imgui as psim

    m = view.model
    names = list(DISTANCE_METHODS)
    labels = []
    for n in names:
        status = m.method_status(n)
        labels.append(DISTANCE_LABELS[n] + (f" ({status})" if status and status != "in use" else ""))
    current = names.index(m.params.distance)
    changed, pick = psim.Combo("distance", current, labels)
    if changed and pick != current:
        try_command(m, m.set_distance, names[pick])
    others = ["none"] + [n for n in names if n != m.params.distance]
    shown = m.display.compare_method if m.display.compare_method in others else "none"
    changed, pick = psim.Combo("compare with", others.index(shown),
                               [DISTANCE_LABELS.get(n, n) for n in others])
    if changed:
        try_command(m, view.set_compare, None if pick == 0 else others[pick])
    if m.display.compare_method is not None:
        for j, layout in enumerate(("beside", "ghost")):
            if j:
                psim.SameLine()
            if psim.RadioButton(layout, m.display.compare_layout == layout):
                try_command(m, view.set_compare, m.display.compare_method, layout)
    psim.TextWrapped("Ready methods switch at once and keep the pose; the others are "
                     "precomputed in the background.")


def density_section(view):
    import polyscope.imgui as psim

    m = view.model
    d = m.display
    changed, on = psim.Checkbox("density brush", d.tool == "density")
    if changed:
        m.set_display(tool="density" if on else "select")
    changed, value = psim.SliderFloat("painted density", d.density_value, 1.0, 16.0, "%.1fx")
    if changed:
        try_command(m, m.set_display, density_value=float(value))
    if psim.Button("Recompute with painted density"):
        try_command(m, m.use_painted_density)
    psim.SameLine()
    if psim.Button("Clear"):
        try_command(m, m.clear_density)
    psim.TextWrapped("Paint where the shape needs more IRBF centres (green); adaptive "
                     "sampling then follows it.")


def parameters_section(view):
    import polyscope.imgui as psim

    m = view.model
    p = m.params
    changed, value = psim.InputInt("centres", view.centers_field)
    if changed:
        view.centers_field = max(4, value)
    if psim.Button("apply centres") and view.centers_field != p.n_centers:
        try_command(m, m.set_param, "n_centers", int(view.centers_field))
    methods = list(SAMPLING_METHODS)
    changed, pick = psim.Combo("sampling", methods.index(p.sampling), methods)
    if changed:
        try_command(m, m.set_param, "sampling", methods[pick])
    param_slider(view, "sphere coverage", "sphere_coverage", float, 0.2, 1.5)
    param_slider(view, "fewest spheres", "min_spheres", int, 0, 2000)
    param_slider(view, "max overlap", "max_overlap", float, 0.0, 0.9)
    param_slider(view, "h", "h", float, 0.02, 0.5)
    param_slider(view, "fine width", "fine_width", float, 0.0, 0.9)  # 0: off
    if p.fine_width:
        param_slider(view, "fine gap", "fine_gap", float, 0.0, 1.0)  # 0: every centre
    if p.fine_width and p.fine_lambda > 0:
        param_slider(view, "log10 fine lam.", "fine_lambda", float, -8.0, -1.0, log=True)
    param_slider(view, "rim weight", "rim_weight", float, 0.0, 1.0)
    param_slider(view, "log10 lambda", "lam", float, -12.0, -3.0, log=True)
    param_slider(view, "log10 constr. w.", "constraint_weight", float, 1.0, 7.0, log=True)
    changed, value = psim.SliderInt("iterations/frame", m.iterations_per_frame, 1, 50)
    if changed:
        try_command(m, m.set_iterations_per_frame, int(value))


def param_slider(view, label, name, kind, lo, hi, log=False):
    """A slider for a document parameter: it moves freely and the parameter changes once,
    when the slider is released (one undo step; no recomputation per tick)."""
    import polyscope.imgui as psim

    value = view._pending.get(name, getattr(view.model.params, name))
    shown = float(np.log10(value)) if log else value
    if kind is int:
        changed, shown = psim.SliderInt(label, int(shown), int(lo), int(hi))
    else:
        changed, shown = psim.SliderFloat(label, float(shown), float(lo), float(hi))
    if changed:
        view._pending[name] = kind(10.0 ** shown) if log else kind(shown)
    if psim.IsItemDeactivatedAfterEdit() and name in view._pending:
        try_command(view.model, view.model.set_param, name, view._pending.pop(name))


def spheres_section(view):
    import polyscope.imgui as psim

    m = view.model
    disp = m.display
    changed, value = psim.Checkbox("show spheres", disp.show_spheres)
    if changed:
        m.set_display(show_spheres=value)
    changed, value = psim.SliderFloat("transparency", disp.sphere_transparency, 0.05, 1.0)
    if changed:
        try_command(m, m.set_display, sphere_transparency=value)
    changed, value = psim.Checkbox("show IRBF centres", disp.show_centers)
    if changed:
        m.set_display(show_centers=value)
    if m.sphere_scales is not None:
        nb = m.sphere_scales.shape[0]
        changed, b = psim.SliderInt("sphere", max(m.selected_sphere, 0), 0, nb - 1)
        if changed:
            try_command(m, m.select_sphere, int(b))
        b = max(m.selected_sphere, 0)
        s = m.sphere_scales[b]
        changed, u = psim.SliderFloat("uniform scale", float(np.cbrt(np.prod(s))), 0.3, 3.0)
        sphere_scale_drag(view, changed, psim.IsItemDeactivated(), b, np.full(3, u))
        changed, xyz = psim.SliderFloat3("per-axis scale", tuple(float(v) for v in s), 0.3, 3.0)
        sphere_scale_drag(view, changed, psim.IsItemDeactivated(), b, np.asarray(xyz))


def sphere_scale_drag(view, changed, released, b, scale):
    """After a sphere scale slider (``changed`` this frame, ``released`` this frame): the
    sphere follows the slider while it is dragged, and the drag is one undo step, recorded at
    its first change."""
    m = view.model
    if changed:
        try_command(m, m.set_sphere_scale, b, scale, record=not view._sphere_drag)
        view._sphere_drag = True
    if released:
        view._sphere_drag = False


def display_section(view):
    import polyscope.imgui as psim

    m = view.model
    changed, value = psim.Checkbox("colour by distortion", m.display.show_distortion)
    if changed:
        m.set_display(show_distortion=value)
    if m.display.show_distortion:
        changed, top = psim.SliderFloat("red from", float(m.display.distortion_top), 1.1, 5.0, "%.2f")
        if changed:
            try_command(m, m.set_display, distortion_top=float(top))
        if m.distortion is not None:
            color_bar(1.0, m.display.distortion_top, "largest edge stretch at each vertex")
            psim.TextUnformatted(f"largest now: {float(m.distortion.max()):.3f}")
    if psim.Button("Frame the shape (F)"):
        view.frame_shape()


def rgba_u32(rgb, alpha=1.0):
    """ImGui's packed colour (IM_COL32: alpha, blue, green, red from the high byte)."""
    r, g, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgb)
    return (int(round(255 * alpha)) << 24) | (b << 16) | (g << 8) | r


def color_bar(lo, hi, title):
    """The heat map's legend: its colours from ``lo`` to ``hi`` on a bar, the values below."""
    import polyscope.imgui as psim

    psim.TextUnformatted(title)
    x0, y0 = psim.GetCursorScreenPos()
    width = max(psim.GetContentRegionAvail()[0], 50.0)
    height = 14.0
    draw = psim.GetWindowDrawList()
    stops = colors.HEAT_STOPS
    for a, b in zip(stops[:-1], stops[1:]):
        ca, cb = rgba_u32(a[1:]), rgba_u32(b[1:])
        draw.AddRectFilledMultiColor((x0 + a[0] * width, y0), (x0 + b[0] * width, y0 + height),
                                     ca, cb, cb, ca)
    psim.Dummy((width, height))
    mid = 0.5 * (lo + hi)
    psim.TextUnformatted(f"{lo:.3f}")
    psim.SameLine(width / 2 - 16)
    psim.TextUnformatted(f"{mid:.3f}")
    psim.SameLine(width - 36)
    psim.TextUnformatted(f"{hi:.3f}")


def stats_section(view):
    import polyscope.imgui as psim

    m = view.model
    st = m.stats
    psim.TextWrapped(f"step {st['step_ms']:.2f} ms; worst of the last second {st['worst_step_ms']:.2f} ms")
    psim.TextWrapped(f"solve {st['solve_ms']:.2f} ms ({m.iterations_per_frame} it), "
                     f"evaluate {st['eval_ms']:.2f} ms")
    if m.display.show_distortion:
        psim.TextWrapped(f"distortion {st['distortion_ms']:.2f} ms (besides the step)")
    psim.TextUnformatted(f"energy {st['energy']:.3e}")
    psim.TextUnformatted(f"constraint error {100 * st['constraint_error']:.3f}% diag")
    if m.V is not None:
        psim.TextUnformatted(f"{m.V.shape[0]} vertices, {len(m.handles)} handles")


# ---------------------------------------------------------------------- the timeline
def timeline_panel(view):
    """Play, scrub, keys (marked on the time bar), fps and the animation export."""
    import polyscope.imgui as psim

    m = view.model
    doc = m.doc
    start, end = timeline.time_range(doc)
    span = max(2.0, end * 1.25)
    if psim.Button("Stop" if m.playing else "Play"):
        try_command(m, m.toggle_play)
    # "|<" and ">|" read as start and end; these buttons go to the neighbouring key.
    for label, tip, fn in (("< key", "the previous key (Down)", lambda: m.jump_key(-1)),
                           ("<", "the previous frame", lambda: m.step_frame(-1)),
                           (">", "the next frame", lambda: m.step_frame(+1)),
                           ("key >", "the next key (Up)", lambda: m.jump_key(+1))):
        psim.SameLine()
        if psim.Button(label):
            try_command(m, fn)
        if psim.IsItemHovered():
            psim.SetTooltip(tip)
    psim.SameLine()
    psim.PushItemWidth(-1)
    changed, t = psim.SliderFloat("##time", float(doc.time), 0.0, float(span),
                                  f"%.2f s (frame {int(round(doc.time * doc.fps))})")
    rect_min, rect_max = psim.GetItemRectMin(), psim.GetItemRectMax()
    if psim.IsItemActivated():
        m.begin_drag()
    if changed:
        try_command(m, m.set_time, t, record=False)
    psim.PopItemWidth()
    draw = psim.GetWindowDrawList()
    grab = 8.0  # the slider's travel is inset by about half its grab
    x0, x1 = rect_min[0] + grab, rect_max[0] - grab
    yb = rect_max[1] - 2
    for key in doc.keys:
        x = x0 + (x1 - x0) * key.time / span
        draw.AddTriangleFilled((x - 5, yb), (x + 5, yb), (x, yb - 7), rgba_u32(KEY_COLOR))
    if psim.Button("Key (I)"):
        try_command(m, m.add_key)
    psim.SameLine()
    if psim.Button("Delete key"):
        try_command(m, m.delete_key)
    psim.SameLine()
    psim.PushItemWidth(60)
    changed, fps = psim.InputFloat("fps", float(doc.fps), 0, 0, "%.0f")
    if psim.IsItemDeactivatedAfterEdit():
        try_command(m, m.set_fps, fps)
    psim.PopItemWidth()
    psim.SameLine()
    psim.TextUnformatted(plural(len(doc.keys), "key"))
    stem = m.stem() if m.V is not None else "mesh"
    entered = path_field(view, "animation", f"{stem}-animation.glb, or NAME_%04d.obj for a sequence",
                         width=-150)
    psim.SameLine()
    if psim.Button("Export animation") or entered:
        try_command(m, m.export_animation, view.fields["animation"] or None)
