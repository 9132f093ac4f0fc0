"""Colours of the view: heat map, its legend's range, handle colours."""
import numpy as np

from irbf_editor import colors
from irbf_editor.document import EditorHandle


def test_heat_map_runs_from_the_first_to_the_last_stop_and_clamps():
    c = colors.heat_colors(np.array([0.5, 1.0, 1.5, 2.0, 9.0]), 1.0, 2.0)
    assert np.allclose(c[0], colors.HEAT_STOPS[0, 1:]) and np.allclose(c[1], colors.HEAT_STOPS[0, 1:])
    assert np.allclose(c[2], colors.HEAT_STOPS[2, 1:])
    assert np.allclose(c[3], colors.HEAT_STOPS[-1, 1:]) and np.allclose(c[4], colors.HEAT_STOPS[-1, 1:])


def test_a_stretch_keeps_its_colour_whatever_the_largest_one():
    # The legend used to run to the frame's largest value: a stretched ear looked paler once a
    # foot stretched more. It runs from 1 to the display's top, the same every frame.
    calm = colors.vertex_colors(2, [], -1, distortion=np.array([1.5, 1.5]), distortion_range=(1.0, 2.0))
    wild = colors.vertex_colors(2, [], -1, distortion=np.array([1.5, 4.0]), distortion_range=(1.0, 2.0))
    assert np.array_equal(calm[0], wild[0]) and np.allclose(wild[1], colors.HEAT_STOPS[-1, 1:])
    default = colors.vertex_colors(2, [], -1, distortion=np.array([1.5, 4.0]))
    assert np.array_equal(default, wild)


def test_handle_colours_tell_a_selected_anchor_apart():
    a = EditorHandle(vertices=np.array([0, 1]), center=np.zeros(3), anchor=True)
    b = EditorHandle(vertices=np.array([2]), center=np.zeros(3))
    c0 = colors.vertex_colors(4, [a, b], selected=-1)
    c1 = colors.vertex_colors(4, [a, b], selected=0)
    assert np.allclose(c0[0], colors.ANCHOR_COLOR) and np.allclose(c0[2], colors.HANDLE_COLOR)
    assert np.allclose(c1[0], colors.SELECTED_ANCHOR_COLOR)
    assert np.allclose(c0[3], colors.BASE_COLOR)
    # With the heat map only anchors are marked: the free handle shows its distortion.
    d = colors.vertex_colors(4, [a, b], selected=1, distortion=np.array([1.0, 1.0, 2.0, 1.0]))
    assert np.allclose(d[0], colors.ANCHOR_COLOR) and np.allclose(d[2], colors.HEAT_STOPS[-1, 1:])
    distinct = [colors.HANDLE_COLOR, colors.SELECTED_COLOR, colors.ANCHOR_COLOR, colors.SELECTED_ANCHOR_COLOR]
    assert min(np.linalg.norm(x - y) for i, x in enumerate(distinct) for y in distinct[i + 1:]) > 0.3
