"""Handle regions as the editor makes them: geodesic clicks, whole parts, grow and shrink,
brush strokes, painted density for adaptive centres."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams, creature, geodesic_disc, save_mesh
from irbf_editor import EditorModel
from irbf_editor.document import documents_equal


@pytest.fixture()
def model(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path))
    return m


def test_a_click_takes_a_geodesic_disc_that_stays_on_its_prong(model):
    V = model.V
    point = np.array([0.0125 + 0.02, 0.0, 1.4])  # the right prong's inner front edge, near the gap
    point = V[np.argmin(np.linalg.norm(V - point, axis=1))]
    k = model.add_handle_at(point, radius=0.1)
    region = model.handles[k].vertices
    assert np.all(V[region, 0] > 0)  # the other prong is 0.02 away in space, far on the surface
    euclid = np.flatnonzero(np.linalg.norm(V - point, axis=1) <= 0.1)
    assert np.any(V[euclid, 0] < 0)  # (a Euclidean ball would have crossed the gap)
    # A click inside that handle adds nothing: its vertices have a target already.
    with pytest.raises(IRBFError, match="belongs to a handle already"):
        model.add_handle_at(point, radius=0.02)
    # a wider click over it takes the rest of its disc and leaves the first handle's vertices
    k3 = model.add_handle_at(point, radius=0.2)
    assert np.intersect1d(model.handles[k3].vertices, region).size == 0
    assert np.all(np.isin(geodesic_disc(model.graph(), point, 0.2), np.r_[region, model.handles[k3].vertices]))
    assert "in other handles, left to those" in model.status
    model.delete_handle(k3)
    model.delete_handle(k)
    k2 = model.add_handle_at(point)  # the default radius
    assert model.handles[k2].vertices.size >= 5 and "added" in model.status


def test_whole_part_grow_shrink_and_undo(tmp_path):
    V, F = creature()
    path = tmp_path / "creature.obj"
    save_mesh(path, V, F)
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(path)
    V = m.V
    foot = V[np.argmin(np.linalg.norm(V - [0.8, 0.55, 0.0], axis=1))]
    k = m.add_part_handle(foot)
    leg = m.handles[k].vertices
    assert V[leg, 2].max() < 0.6 and np.all(V[leg, 1] > 0.2) and leg.size > 300
    before = m.doc.copy()
    m.grow_handle(k)
    grown = m.handles[k].vertices
    assert grown.size > leg.size and np.all(np.isin(leg, grown))
    m.shrink_handle(k)
    assert np.array_equal(m.handles[k].vertices, leg) or np.all(np.isin(m.handles[k].vertices, grown))
    m.undo()
    m.undo()
    assert documents_equal(m.doc, before)
    with pytest.raises(IRBFError, match="limb"):
        m.add_part_handle(V[np.argmin(np.linalg.norm(V - [0.0, 0.0, 1.45], axis=1))])  # the back
    # A part taken over an anchored toe leaves the toe to the anchor: one target per vertex.
    m.delete_handle(k)
    toe = m.add_handle_at(foot, radius=0.05, anchor=True)
    toe_vertices = m.handles[toe].vertices
    k = m.add_part_handle(foot)
    assert np.intersect1d(m.handles[k].vertices, toe_vertices).size == 0
    assert np.array_equal(np.union1d(m.handles[k].vertices, toe_vertices), np.union1d(leg, toe_vertices))
    assert f"{toe_vertices.size} of the part's in other handles" in m.status
    with pytest.raises(IRBFError, match="belongs to a handle already"):
        m.add_part_handle(foot)  # the whole leg is taken


def test_a_brush_stroke_paints_a_region_and_is_one_undo_step(model):
    V = model.V
    model.select_handle(-1)
    model.begin_stroke("region")
    path = [V[np.argmin(np.linalg.norm(V - [0.13, 0.0, z], axis=1))] for z in np.linspace(0.6, 1.2, 7)]
    for p in path:
        model.paint(p)
    model.end_stroke()
    assert len(model.handles) == 1 and len(model.undo_stack) == 1
    region = model.handles[0].vertices
    assert V[region, 2].min() < 0.65 and V[region, 2].max() > 1.15
    # erase the upper half with the modifier, in a second stroke
    model.begin_stroke("region")
    for p in path[4:]:
        model.paint(p, erase=True)
    model.end_stroke()
    assert model.handles[0].vertices.size < region.size and V[model.handles[0].vertices, 2].max() < 1.1
    model.undo()
    assert np.array_equal(model.handles[0].vertices, region)
    # a stroke that erases everything deletes the handle
    model.begin_stroke("region")
    for p in path:
        model.paint(p, erase=True)
    model.end_stroke()
    assert model.handles == []
    # painting over another handle leaves its vertices to it
    model.undo()
    anchor = model.add_handle_at(path[3], radius=0.1, anchor=True)
    model.select_handle(0)
    model.begin_stroke("region")
    for p in path:
        model.paint(p)
    model.end_stroke()
    assert np.intersect1d(model.handles[0].vertices, model.handles[anchor].vertices).size == 0


def test_painted_density_drives_adaptive_centres(model):
    V = model.V
    with pytest.raises(IRBFError, match="paint"):
        model.set_param("sampling", "adaptive")
    before = model.deformer.center_positions()
    model.set_display(tool="density", brush_radius=0.15, density_value=16.0)
    model.begin_stroke()
    tip = V[np.argmax(V[:, 2] - 10 * V[:, 0])]
    model.paint(tip)
    model.end_stroke()
    assert model.doc.density.max() == 16.0 and model.doc.density.min() == 1.0
    model.use_painted_density()
    d = model.deformer
    assert d.params.sampling == "adaptive"
    near = lambda C: np.sum(np.linalg.norm(C - tip, axis=1) < 0.3)  # noqa: E731
    assert near(d.center_positions()) > near(before) + 3  # more centres where painted
    model.undo()
    assert model.deformer.params.sampling == "fps"
