"""Colours of the view: the distortion heat map and its legend."""
from __future__ import annotations

import numpy as np

#: Heat map stops from "as rigid as the rest" (light) to "most stretched" (dark red):
#: (position, RGB). No blue in it, so anchors stay visible on top.
HEAT_STOPS = np.array([
    [0.00, 0.93, 0.92, 0.88],
    [0.25, 0.99, 0.85, 0.46],
    [0.50, 0.99, 0.55, 0.24],
    [0.75, 0.89, 0.19, 0.11],
    [1.00, 0.50, 0.00, 0.15],
])


def heat_colors(values, lo, hi):
    """RGB colours (n, 3) float64 of ``values`` (n,) on the heat map from ``lo`` to ``hi``
    (values outside are clamped)."""
    values = np.asarray(values, dtype=np.float64)
    span = max(float(hi) - float(lo), 1e-12)
    u = np.clip((values - float(lo)) / span, 0.0, 1.0)
    return np.column_stack([np.interp(u, HEAT_STOPS[:, 0], HEAT_STOPS[:, c]) for c in (1, 2, 3)])


BASE_COLOR = np.array([0.85, 0.78, 0.62])
#: Attached objects (eyes, clothes, a copy) that ride along: a cool grey-blue.
ATTACHED_COLOR = np.array([0.55, 0.62, 0.72])
HANDLE_COLOR = np.array([0.95, 0.45, 0.1])
SELECTED_COLOR = np.array([1.0, 0.85, 0.1])
ANCHOR_COLOR = np.array([0.15, 0.3, 0.85])
SELECTED_ANCHOR_COLOR = np.array([0.3, 0.95, 1.0])
#: What each handle colour means (the panel's legend).
HANDLE_LEGEND = (("handle", HANDLE_COLOR), ("selected handle", SELECTED_COLOR),
                 ("anchor", ANCHOR_COLOR), ("selected anchor", SELECTED_ANCHOR_COLOR))


def vertex_colors(n, handles, selected, distortion=None, distortion_range=None):
    """Per-vertex RGB (n, 3) of the shape: the base colour with every handle's region in its
    colour (orange, anchors blue; the selected one yellow, or cyan for an anchor); or the heat
    map of ``distortion`` with only the anchors marked (the gizmos show the free handles).

    Parameters
    ----------
    n : int
    handles : list of EditorHandle
    selected : int
        Index of the selected handle or -1.
    distortion : (n,) float array or None
    distortion_range : (lo, hi) or None
        The stretch shown lightest and darkest (default 1 and 2: the editor's default).
    """
    if distortion is not None:
        lo, hi = distortion_range or (1.0, 2.0)
        colors = heat_colors(distortion, lo, hi)
    else:
        colors = np.tile(BASE_COLOR, (n, 1))
    for k, h in enumerate(handles):
        if distortion is not None and not h.anchor:
            continue
        if k == selected:
            color = SELECTED_ANCHOR_COLOR if h.anchor else SELECTED_COLOR
        else:
            color = ANCHOR_COLOR if h.anchor else HANDLE_COLOR
        colors[h.vertices] = color
    return colors


def density_colors(density, base=BASE_COLOR):
    """RGB (n, 3) showing painted density: the base colour where it is 1, towards green as it
    grows (log scale up to 16x) and towards grey below 1."""
    density = np.asarray(density, dtype=np.float64)
    u = np.clip(np.log2(np.maximum(density, 1e-6)) / 4.0, -1.0, 1.0)[:, None]
    green = np.array([0.15, 0.75, 0.3])
    grey = np.array([0.55, 0.55, 0.55])
    return np.where(u >= 0, base + u * (green - base), base - u * (grey - base))
