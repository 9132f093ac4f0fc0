"""Keyboard and mouse bindings: one table for the view, the Help section and the README.

Keys follow Maya's gizmo keys (W, E, R) and common editor conventions where they do not clash
with the camera (polyscope: left drag rotates, right drag pans, wheel zooms).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Binding:
    """A key chord and the action it triggers.

    Attributes
    ----------
    action : str
        Name the view dispatches on.
    key : str
        ImGui key name without the ``ImGuiKey_`` prefix ("Z", "Delete", "LeftArrow").
    ctrl, shift, alt : bool
        Modifiers that must be held (the others must not be, except where ``loose``).
    label : str
        How the chord is written in Help.
    help : str
    """

    action: str
    key: str
    ctrl: bool = False
    shift: bool = False
    alt: bool = False
    label: str = ""
    help: str = ""


KEY_BINDINGS = (
    Binding("undo", "Z", ctrl=True, label="Ctrl+Z", help="undo"),
    Binding("redo", "Y", ctrl=True, label="Ctrl+Y", help="redo"),
    Binding("redo", "Z", ctrl=True, shift=True, label="Ctrl+Shift+Z", help="redo"),
    Binding("save_posed", "S", ctrl=True, label="Ctrl+S", help="save the posed mesh (in the save folder)"),
    Binding("save_session", "S", ctrl=True, shift=True, label="Ctrl+Shift+S", help="save the session"),
    Binding("gizmo_translate", "W", label="W", help="gizmo moves"),
    Binding("gizmo_rotate", "E", label="E", help="gizmo rotates"),
    Binding("gizmo_scale", "R", label="R", help="gizmo scales"),
    Binding("reset_pose", "R", alt=True, label="Alt+R", help="reset the pose"),
    Binding("toggle_anchor", "P", label="P", help="pin: make the selected handle an anchor, or free it"),
    Binding("delete_handle", "Delete", label="Delete", help="delete the selected handle"),
    Binding("delete_handle", "X", label="X", help="delete the selected handle"),
    Binding("mirror_handle", "M", label="M", help="mirror the selected handle across the symmetry plane"),
    Binding("select_part", "L", label="L", help="add a handle for the whole part (limb) under the cursor"),
    Binding("grow_region", "Equal", ctrl=True, label="Ctrl+=", help="grow the selected region by one ring"),
    Binding("shrink_region", "Minus", ctrl=True, label="Ctrl+-", help="shrink the selected region by one ring"),
    Binding("brush_tool", "B", label="B", help="brush: left drag on the surface paints the selected region"),
    Binding("brush_smaller", "LeftBracket", label="[", help="smaller brush"),
    Binding("brush_larger", "RightBracket", label="]", help="larger brush"),
    Binding("frame_shape", "F", label="F", help="frame the shape in the free part of the window"),
    Binding("play", "Space", label="Space", help="play / stop the animation"),
    Binding("add_key", "I", label="I", help="key the pose at the current time"),
    Binding("add_key", "K", label="K", help="key the pose at the current time"),
    Binding("delete_key", "I", alt=True, label="Alt+I", help="delete the key at the current time"),
    Binding("previous_frame", "LeftArrow", label="Left", help="one frame back"),
    Binding("next_frame", "RightArrow", label="Right", help="one frame on"),
    Binding("previous_key", "DownArrow", label="Down", help="previous key"),
    Binding("next_key", "UpArrow", label="Up", help="next key"),
    Binding("cancel", "Escape", label="Esc", help="cancel a pending overwrite, back to the select tool"),
)

#: Mouse gestures (written in Help and the README; the view implements them).
MOUSE_BINDINGS = (
    ("Shift+click", "add a handle: a geodesic disc of the region radius around the click"),
    ("Alt+click", "select the handle under the cursor"),
    ("Ctrl+click", "select the sphere under the cursor (spheres shown)"),
    ("drag a gizmo", "pose its handle, which becomes the selected one (every free handle has one; "
                     "W/E/R: move, rotate, scale)"),
    ("brush: left drag", "paint the selected handle's region (Ctrl: erase); a new handle if none"),
    ("density brush: left drag", "paint centre density (Ctrl: erase)"),
    ("brush: wheel over the shape", "brush radius"),
    ("left drag", "rotate the camera"),
    ("right drag, or Shift+left drag off the shape", "pan the camera"),
    ("wheel, or Ctrl+Shift+left drag off the shape", "zoom"),
    ("double-click", "set the camera's orbit centre"),
    ("Shift+wheel", "move the near clipping plane"),
    ("Ctrl+C / Ctrl+V", "copy / paste the camera (as JSON, through the clipboard)"),
)


def chord_matches(binding, ctrl, shift, alt):
    """Whether the held modifiers are exactly those of ``binding``."""
    return binding.ctrl == bool(ctrl) and binding.shift == bool(shift) and binding.alt == bool(alt)


def help_lines():
    """(chord, what it does) pairs for Help, keys then mouse, duplicates of an action merged."""
    merged = {}
    order = []
    for b in KEY_BINDINGS:
        if b.action not in merged:
            merged[b.action] = [b.label, b.help]
            order.append(b.action)
        else:
            merged[b.action][0] += f" / {b.label}"
    return list(MOUSE_BINDINGS) + [tuple(merged[a]) for a in order]
