"""The window: its size from the screen, its remembered size in the user's config folder, the
panels' layout, and a camera that frames the shape in the space the panels leave.

Polyscope's own preference file (``.polyscope.ini``, and ImGui's ``imgui.ini``) would land in
the working folder; the editor turns it off (``polyscope.set_use_prefs_file(False)``) and keeps
what it needs (the window size) in ``platformdirs.user_config_dir("irbf-editor")``, or
``$IRBF_CONFIG_DIR``.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Window size when the screen's is unknown.
FALLBACK_SIZE = (1280, 720)
#: Share of the screen a new window takes.
SCREEN_SHARE = (0.9, 0.85)
#: Smallest window the panels are laid out for.
MIN_SIZE = (960, 600)


def config_dir():
    """The editor's config folder (not created)."""
    env = os.environ.get("IRBF_CONFIG_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_config_dir("irbf-editor", appauthor=False))


def screen_size():
    """(width, height) of the screen in pixels, or None when it cannot be asked.

    X11 through libX11 (a desktop spanning two monitors side by side counts as one of them),
    Windows through user32; elsewhere None.
    """
    try:
        if sys.platform == "win32":
            user32 = ctypes.windll.user32
            return int(user32.GetSystemMetrics(0)), int(user32.GetSystemMetrics(1))
        if os.environ.get("DISPLAY"):
            name = ctypes.util.find_library("X11") or "libX11.so.6"
            x11 = ctypes.cdll.LoadLibrary(name)
            x11.XOpenDisplay.restype = ctypes.c_void_p
            x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
            x11.XDefaultScreen.argtypes = [ctypes.c_void_p]
            x11.XDisplayWidth.argtypes = [ctypes.c_void_p, ctypes.c_int]
            x11.XDisplayHeight.argtypes = [ctypes.c_void_p, ctypes.c_int]
            x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
            display = x11.XOpenDisplay(None)
            if not display:
                return None
            try:
                s = x11.XDefaultScreen(display)
                w, h = int(x11.XDisplayWidth(display, s)), int(x11.XDisplayHeight(display, s))
            finally:
                x11.XCloseDisplay(display)
            if w > 2.4 * h:  # two monitors side by side
                w //= 2
            return w, h
    except (OSError, AttributeError):
        return None
    return None


def initial_window_size(screen=None, remembered=None):
    """The size of a new window: the remembered one if it fits the screen, else a share of
    the screen, else :data:`FALLBACK_SIZE`; never below :data:`MIN_SIZE` unless the screen is
    smaller."""
    if screen is None:
        w, h = remembered or FALLBACK_SIZE
        return int(w), int(h)
    sw, sh = screen
    if remembered is not None and remembered[0] <= sw and remembered[1] <= sh:
        return int(remembered[0]), int(remembered[1])
    w = max(min(MIN_SIZE[0], sw), int(SCREEN_SHARE[0] * sw))
    h = max(min(MIN_SIZE[1], sh), int(SCREEN_SHARE[1] * sh))
    return w, h


def load_window_prefs(folder=None):
    """Remembered (width, height), or None."""
    path = Path(folder or config_dir()) / "window.json"
    try:
        data = json.loads(path.read_text())
        w, h = int(data["width"]), int(data["height"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return (w, h) if w > 0 and h > 0 else None


def save_window_prefs(size, folder=None):
    """Remember the window size; never raises (returns the path, or None on failure)."""
    from irbf_core import atomic_write

    folder = Path(folder or config_dir())
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "window.json"
        atomic_write(path, json.dumps({"width": int(size[0]), "height": int(size[1])}).encode())
        return path
    except OSError:
        return None


@dataclass(frozen=True)
class Layout:
    """Where the panels are, in pixels (origin top left).

    Attributes
    ----------
    width, height : int
        The window.
    panel : tuple of (x, y, w, h)
        The main panel on the left.
    timeline : tuple of (x, y, w, h)
        The timeline strip along the bottom, right of the panel.
    viewport : tuple of (x, y, w, h)
        What is left for the shape.
    """

    width: int
    height: int
    panel: tuple
    timeline: tuple
    viewport: tuple


def layout(width, height, panel_width=None, timeline_height=112, margin=6):
    """Panel on the left (a third of the window, 300 to 400 px), timeline at the bottom."""
    width, height = int(width), int(height)
    pw = int(panel_width or np.clip(width // 3, 300, 400))
    panel = (margin, margin, pw, height - 2 * margin)
    tx = pw + 2 * margin
    timeline = (tx, height - timeline_height - margin, width - tx - margin, timeline_height)
    viewport = (tx, 0, width - tx, height - timeline_height - 2 * margin)
    return Layout(width, height, panel, timeline, viewport)


def framing_camera(center, radius, look, up, viewport, window, fov_vertical_deg, fill=0.8):
    """Camera position and target that show a sphere (``center``, ``radius``) centred in the
    ``viewport`` rectangle of the window, filling ``fill`` of its smaller side.

    Parameters
    ----------
    center : (3,) array
    radius : float
    look, up : (3,) arrays
        Viewing direction and up vector of the camera (kept: framing does not rotate).
    viewport : (x, y, w, h)
        Pixels, origin top left.
    window : (W, H)
    fov_vertical_deg : float

    Returns
    -------
    position, target, up : (3,) float64 arrays
        For ``polyscope.look_at_dir(position, target, up)``.
    """
    look = np.asarray(look, dtype=np.float64)
    look = look / np.linalg.norm(look)
    up = np.asarray(up, dtype=np.float64)
    up = up - look * (up @ look)
    up = up / np.linalg.norm(up)
    right = np.cross(look, up)
    W, H = window
    x, y, w, h = viewport
    tan_half = np.tan(np.radians(fov_vertical_deg) / 2.0)
    # At distance D one pixel spans 2 D tan(fov/2) / H; the sphere's diameter should span
    # fill * min(w, h) pixels.
    D = max(float(radius), 1e-9) * H / (fill * min(w, h) * tan_half)
    pixel = 2.0 * D * tan_half / H
    dx = (x + w / 2.0) - W / 2.0
    dy = (y + h / 2.0) - H / 2.0
    position = np.asarray(center, dtype=np.float64) - D * look - dx * pixel * right + dy * pixel * up
    return position, position + D * look, up
