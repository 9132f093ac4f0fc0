"""The ImGui panels of the view: every button, field and slider calls a model command.

The main panel sits on the left at a fixed place (:func:`irbf_editor.window.layout`) with its
height limited to the window, so it scrolls instead of running off the screen; text wraps at
its edge. Windows and popups are opaque.
"""
from __future__ import annotations

import numpy as np

from irbf_core import DISTANCE_LABELS, DISTANCE_METHODS, IRBFError, SAMPLING_METHODS

from . import colors
from .keys import help_lines

ERROR_COLOR = (1.0, 0.35, 0.3, 1.0)
NOTE_COLOR = (1.0, 0.8, 0.3, 1.0)
WINDOW_BG = (0.09, 0.09, 0.11, 0.96)
POPUP_BG = (0.13, 0.13, 0.16, 1.0)


def try_command(model, fn, *args, **kwargs):
    """Run a model command; a refused one (IRBFError) shows its one line in the panel."""
    try:
        return fn(*args, **kwargs)
    except IRBFError as exc:
        model.report_error(str(exc))
        return None


def draw(view):
    """All panels of one frame."""
    import polyscope.imgui as psim

    psim.PushStyleColor(psim.ImGuiCol_WindowBg, WINDOW_BG)
    psim.PushStyleColor(psim.ImGuiCol_PopupBg, POPUP_BG)
    try:
        x, y, w, h = view.layout.panel
        psim.SetNextWindowPos((float(x), float(y)), psim.ImGuiCond_Always)
        psim.SetNextWindowSize((float(w), float(h)), psim.ImGuiCond_Always)
        flags = psim.ImGuiWindowFlags_NoMove | psim.ImGuiWindowFlags_NoResize | \
            psim.ImGuiWindowFlags_NoCollapse
        psim.Begin("irbf-editor", True, flags)
        try:
            main_panel(view)
        finally:
            psim.End()
    finally:
        psim.PopStyleColor(2)


def _open_flag(view, default_open):
    import polyscope.imgui as psim

    if view.expand_all:  # ImGui remembers a collapsed header: force it open
        psim.SetNextItemOpen(True, psim.ImGuiCond_Always)
    return psim.ImGuiTreeNodeFlags_DefaultOpen if default_open else 0


def section(view, title, default_open=True):
    import polyscope.imgui as psim

    return psim.CollapsingHeader(title, _open_flag(view, default_open))


def main_panel(view):
    import polyscope.imgui as psim

    psim.PushItemWidth(-130)
    status_lines(view)
    if section(view, "File"):
        file_section(view)
    if section(view, "Interior distance"):
        distance_section(view)
    if section(view, "Handles"):
        handles_section(view)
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
    if m.status:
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


def path_field(view, name, hint):
    """A full-width text field for a path (its content is view state)."""
    import polyscope.imgui as psim

    psim.PushItemWidth(-1)
    _, view.fields[name] = psim.InputTextWithHint(f"##{name}", hint, view.fields[name])
    psim.PopItemWidth()


def file_section(view):
    import polyscope.imgui as psim

    m = view.model
    path_field(view, "open", "mesh or session to open")
    if psim.Button("Open"):
        try_command(m, m.open_path, view.fields["open"])
    path_field(view, "save", "posed mesh file name")
    if psim.Button("Save posed (Ctrl+S)"):
        try_command(m, m.save_posed, view.fields["save"] or None)
    path_field(view, "session", "session file name")
    if psim.Button("Save session"):
        try_command(m, m.save_session, view.fields["session"] or None)
    psim.SameLine()
    if psim.Button("Load session"):
        try_command(m, m.load_session, view.fields["session"])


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
    psim.TextWrapped("Ready methods switch at once and keep the pose; the others are "
                     "precomputed in the background.")


def handles_section(view):
    import polyscope.imgui as psim

    m = view.model
    for k, h in enumerate(m.handles):
        label = f"{h.name}: {h.vertices.size} vertices" + (" (anchor)" if h.anchor else "")
        if psim.Selectable(f"{label}##{h.uid}", k == m.selected_handle):
            try_command(m, m.select_handle, k)
    k = m.selected_handle
    if k >= 0:
        if psim.Button("Delete"):
            try_command(m, m.delete_handle, k)
        psim.SameLine()
        if psim.Button("Make free" if m.handles[k].anchor else "Make anchor (P)"):
            try_command(m, m.set_anchor, k, not m.handles[k].anchor)
    if psim.Button("Undo"):
        m.undo()
    psim.SameLine()
    if psim.Button("Redo"):
        m.redo()
    psim.SameLine()
    if psim.Button("Reset pose (Alt+R)"):
        m.reset_pose()
    legend(colors.HANDLE_LEGEND)


def legend(entries):
    """Coloured squares with their meaning."""
    import polyscope.imgui as psim

    for j, (label, rgb) in enumerate(entries):
        psim.ColorButton(f"##legend{label}", (*map(float, rgb), 1.0),
                         psim.ImGuiColorEditFlags_NoTooltip, (12, 12))
        psim.SameLine()
        psim.TextUnformatted(label)
        if j % 2 == 0 and j + 1 < len(entries):
            psim.SameLine()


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
    param_slider(view, "max spheres", "max_spheres", int, 20, 1000)
    param_slider(view, "max overlap", "max_overlap", float, 0.0, 0.9)
    param_slider(view, "h", "h", float, 0.02, 0.5)
    param_slider(view, "rim weight", "rim_weight", float, 0.0, 1.0)
    param_slider(view, "log10 lambda", "lam", float, -12.0, -3.0, log=True)
    param_slider(view, "log10 constr. weight", "constraint_weight", float, 1.0, 7.0, log=True)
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
        if changed:
            try_command(m, m.set_sphere_scale, b, np.full(3, u))
        changed, xyz = psim.SliderFloat3("per-axis scale", tuple(float(v) for v in s), 0.3, 3.0)
        if changed:
            try_command(m, m.set_sphere_scale, b, np.asarray(xyz))


def display_section(view):
    import polyscope.imgui as psim

    m = view.model
    changed, value = psim.Checkbox("colour by distortion", m.display.show_distortion)
    if changed:
        m.set_display(show_distortion=value)
    if m.display.show_distortion and m.distortion is not None:
        lo, hi = colors.heat_range(m.distortion)
        color_bar(lo, hi, "edge stretch")
    if psim.Button("Frame the shape (F)"):
        view.frame_shape()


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


def rgba_u32(rgb, alpha=1.0):
    """ImGui's packed colour (IM_COL32: alpha, blue, green, red from the high byte)."""
    r, g, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgb)
    return (int(round(255 * alpha)) << 24) | (b << 16) | (g << 8) | r


def stats_section(view):
    import polyscope.imgui as psim

    m = view.model
    st = m.stats
    psim.TextUnformatted(f"step {st['step_ms']:.2f} ms, worst of last second {st['worst_step_ms']:.2f} ms")
    psim.TextUnformatted(f"solve {st['solve_ms']:.2f} ms ({m.iterations_per_frame} it), "
                         f"evaluate {st['eval_ms']:.2f} ms")
    psim.TextUnformatted(f"energy {st['energy']:.3e}")
    psim.TextUnformatted(f"constraint error {100 * st['constraint_error']:.3f}% diag")
    if m.V is not None:
        psim.TextUnformatted(f"{m.V.shape[0]} vertices, {len(m.handles)} handles")
