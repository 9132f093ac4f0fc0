"""What the view shows and how the mouse acts: the editor's settings besides the document.

They are not undone and not saved in a session; :meth:`irbf_editor.EditorModel.set_display`
changes them (the panel and tests alike).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from irbf_core import IRBFError

GIZMO_MODES = ("translate", "rotate", "scale")
GIZMO_SPACES = ("world", "local")
TOOLS = ("select", "brush", "density")
COMPARE_LAYOUTS = ("beside", "ghost")


@dataclass
class DisplaySettings:
    """Attributes
    ----------
    show_spheres, show_centers : bool
        Draw the rigidity spheres / the IRBF centres.
    sphere_transparency : float
        In (0, 1].
    show_distortion : bool
        Colour the mesh by per-vertex edge stretch (a heat map with its legend).
    distortion_top : float
        The stretch shown darkest red (and above it); the heat map runs from 1 to it, the same
        every frame, so that a colour means one stretch throughout a drag. 2: the corpus's
        target for the 99.9th percentile (docs/benchmarks.md).
    gizmo_mode : {"translate", "rotate", "scale"}
    gizmo_space : {"world", "local"}
        Axes of the gizmo and of the transform fields' drags.
    tool : {"select", "brush", "density"}
        What a left drag on the surface does: nothing special (select), paint the selected
        handle's region (brush), paint centre density (density).
    brush_radius : float
        Fraction of the bounding-box diagonal.
    region_radius : float or None
        Geodesic radius of a clicked handle, fraction of the diagonal (None: the mesh's
        default, see :func:`irbf_core.default_region_radius`).
    density_value : float
        What the density brush paints (centres per area relative to 1).
    compare_method : str or None
        A second distance method whose pose is shown too.
    compare_layout : {"beside", "ghost"}
    compare_every : int
        The comparison is solved every this many frames.
    """

    show_spheres: bool = False
    show_centers: bool = False
    sphere_transparency: float = 0.35
    show_distortion: bool = False
    distortion_top: float = 2.0
    gizmo_mode: str = "translate"
    gizmo_space: str = "world"
    tool: str = "select"
    brush_radius: float = 0.04
    region_radius: float | None = None
    density_value: float = 4.0
    compare_method: str | None = None
    compare_layout: str = "beside"
    compare_every: int = 3

    def changed(self, **changes):
        """A copy with ``changes`` applied; IRBFError on an unknown name or a bad value."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise IRBFError(f"unknown display setting '{name}'")
        new = DisplaySettings(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})
        choices = {"gizmo_mode": GIZMO_MODES, "gizmo_space": GIZMO_SPACES, "tool": TOOLS,
                   "compare_layout": COMPARE_LAYOUTS}
        for name, allowed in choices.items():
            if getattr(new, name) not in allowed:
                raise IRBFError(f"{name} '{getattr(new, name)}' is not one of: {', '.join(allowed)}")
        if not 0.0 < new.sphere_transparency <= 1.0:
            raise IRBFError("sphere transparency must be in (0, 1]")
        if not 1.0 < new.distortion_top <= 100.0:
            raise IRBFError("the heat map's top must be a stretch in (1, 100]")
        if not 0.0 < new.brush_radius <= 1.0:
            raise IRBFError("brush radius must be in (0, 1] of the diagonal")
        if new.region_radius is not None and not 0.0 <= new.region_radius <= 1.0:
            raise IRBFError("region radius must be in [0, 1] of the diagonal")
        if not 0.0 < new.density_value <= 100.0:
            raise IRBFError("painted density must be in (0, 100]")
        if new.compare_every < 1:
            raise IRBFError("compare_every must be at least 1")
        return new
