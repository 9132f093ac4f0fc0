"""Headless pictures of posed shapes side by side, for the benchmarks' figures."""
from __future__ import annotations

import numpy as np


def render(path, shapes, F, look, panel=(400, 560), colors=None, color_range=(1.0, 3.0), up=2,
           scale_from=None, point_radius=0.003):
    """Side-by-side headless picture of (label, vertices) pairs, a label above each panel.

    Every shape is rendered alone by the same orthographic camera looking along ``look``,
    centred on the shape across the screen and on the whole set along it, so that scale and
    height are shared; the panels are cropped to their content and put side by side.
    ``colors``, when given, is one per-vertex scalar array (or None) per shape, drawn with the
    "jet" colour map over ``color_range`` (edge stretch: 1 blue, 3 and above red).
    ``F`` is one face array for all shapes, or a list of one per shape; None (or no faces)
    draws the shape as points of ``point_radius`` (relative to the scene). ``up`` is the
    coordinate axis (0, 1, 2) drawn upwards. ``scale_from`` lists the shapes (indices) that set
    the common scale (default: all); a shape far larger than those (a spike, an explosion) is
    cut by its panel's border instead of shrinking every other panel. Returns the picture (a PIL image); ``path`` None
    saves nothing.
    """
    import polyscope as ps
    from PIL import Image, ImageDraw

    look = np.asarray(look, dtype=np.float64)
    look /= np.linalg.norm(look)
    up_dir = np.eye(3)[up]
    right = np.cross(look, up_dir)  # the screen's right for this camera
    right /= np.linalg.norm(right)
    ps.set_allow_headless_backends(True)
    if not ps.is_initialized():
        ps.init("openGL3_egl")
    ps.set_ground_plane_mode("none")
    ps.set_up_dir(("x_up", "y_up", "z_up")[up])
    ps.set_SSAA_factor(2)
    ps.set_view_projection_mode("orthographic")
    ps.set_window_size(*panel)
    scale_from = list(range(len(shapes))) if scale_from is None else list(scale_from)
    allpoints = np.vstack([np.asarray(shapes[k][1]) for k in scale_from])
    common = 0.5 * (allpoints.min(axis=0) + allpoints.max(axis=0))
    extent = float(np.linalg.norm(np.ptp(allpoints, axis=0)))
    # Polyscope scales its view (the orthographic zoom among it) to the registered structures;
    # every panel has one, so the scene extents are pinned to the whole set's.
    ps.set_automatically_compute_scene_extents(False)
    ps.set_length_scale(extent)
    ps.set_bounding_box(allpoints.min(axis=0), allpoints.max(axis=0))

    def shoot(distance):
        images = []
        for k, (label, U) in enumerate(shapes):
            U = np.asarray(U, dtype=np.float64)
            middle = 0.5 * ((U @ right).min() + (U @ right).max())
            target = common + (middle - common @ right) * right
            ps.remove_all_structures()
            color = ((0.35, 0.55, 0.85) if label == "source" else
                     (0.85, 0.6, 0.3) if label.startswith("ARAP") else (0.5, 0.75, 0.45))
            faces = F[k] if isinstance(F, (list, tuple)) else F
            if faces is None or len(faces) == 0:  # a point cloud
                mesh = ps.register_point_cloud(f"shape {k}", U, color=color, radius=point_radius)
            else:
                mesh = ps.register_surface_mesh(f"shape {k}", U, faces, smooth_shade=True, color=color)
            if colors is not None and colors[k] is not None:
                mesh.add_scalar_quantity("stretch", np.asarray(colors[k]), enabled=True,
                                         cmap="jet", vminmax=color_range)
            ps.look_at_dir(tuple(target - distance * look), tuple(target), tuple(up_dir))
            images.append(np.asarray(ps.screenshot_to_buffer(transparent_bg=False))[..., :3])
        return images

    def content(image):
        ink = np.any(image < 255, axis=2)  # the background is pure white; highlights are not
        rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
        return (rows[0], rows[-1], cols[0], cols[-1]) if rows.size else (0, 0, 0, 0)

    def touches_border(b):
        return b[0] == 0 or b[2] == 0 or b[1] == panel[1] - 1 or b[3] == panel[0] - 1

    # The orthographic zoom follows the camera distance. Back off until no shape is cut by
    # the panel's border, then fit the largest one to 85% of a panel.
    distance = 2.0 * extent
    for _ in range(8):
        boxes = [content(im) for im in shoot(distance)]
        boxes = [boxes[k] for k in scale_from]
        if not any(touches_border(b) for b in boxes):
            break
        distance *= 1.6
    fill = max(max((b[1] - b[0]) / panel[1], (b[3] - b[2]) / panel[0]) for b in boxes)
    distance *= fill / 0.85
    images = shoot(distance)
    boxes = [content(im) for im in images]
    top, bottom = min(b[0] for b in boxes), max(b[1] for b in boxes)
    margin, strip = 12, 28
    crops = [Image.fromarray(im[top:bottom + 1, max(b[2] - margin, 0):b[3] + margin + 1])
             for im, b in zip(images, boxes)]
    width = sum(c.width for c in crops)
    framed = Image.new("RGB", (width, bottom - top + 1 + strip + margin), "white")
    draw = ImageDraw.Draw(framed)
    x = 0
    for (label, _), crop in zip(shapes, crops):
        framed.paste(crop, (x, strip))
        draw.text((x + crop.width / 2 - 3 * len(label), 8), label, fill="black")
        x += crop.width
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        framed.save(path)
    ps.set_automatically_compute_scene_extents(True)
    ps.set_view_projection_mode("perspective")
    return framed


def stack(path, images, titles=None):
    """Pictures one above the other (each row's title on its left), saved to ``path``."""
    from PIL import Image, ImageDraw

    titles = titles or [""] * len(images)
    gutter = 90 if any(titles) else 0
    width = gutter + max(im.width for im in images)
    out = Image.new("RGB", (width, sum(im.height for im in images)), "white")
    draw = ImageDraw.Draw(out)
    y = 0
    for im, title in zip(images, titles):
        out.paste(im, (gutter, y))
        draw.text((6, y + im.height // 2), title, fill="black")
        y += im.height
    path.parent.mkdir(parents=True, exist_ok=True)
    out.save(path)
