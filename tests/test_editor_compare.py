"""Two distance methods side by side: the second solved from the same handles, live."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams
from irbf_editor import EditorModel


def test_the_compared_method_follows_the_handles(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path, subdivisions=2))
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.15)
    with pytest.raises(IRBFError, match="another"):
        m.set_display(compare_method="euclidean")
    m.set_display(compare_method="fmm", compare_every=2)
    T = np.eye(4)
    T[1, 3] = 0.4
    m.set_handle_transform(k, T, record=True)
    m.settle()
    tip = m.handles[k].vertices
    other = m.V[:, 0] > 0.02  # the right prong: Euclidean distances drag it along, FMM's do not
    assert np.allclose(m.compare_posed[tip, 1] - V[tip, 1], 0.4, atol=0.02)
    moved_euclid = np.abs(m.posed[other, 1] - V[other, 1]).max()
    moved_fmm = np.abs(m.compare_posed[other, 1] - V[other, 1]).max()
    assert moved_fmm < 0.5 * moved_euclid
    # switching to the compared method swaps the two
    fmm = m.compare["deformer"]
    m.set_distance("fmm")
    assert m.deformer is fmm and m.display.compare_method == "euclidean"
    m.settle()
    assert np.allclose(m.posed[tip, 1] - V[tip, 1], 0.4, atol=0.02)
    m.set_display(compare_method=None)
    assert m.compare is None and m.compare_posed is None
