"""Property-based: whatever handles and transforms, the solver returns finite positions and
never raises."""
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from irbf_core import Deformer, Handle, IRBFParams
from conftest import capsule

V, F = capsule(count=(10, 10))
DEFORMER = Deformer(V, F, IRBFParams(n_centers=30, grid_resolution=24, max_spheres=60))


def rotation(q):
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z]])


finite = st.floats(-1.0, 1.0, allow_nan=False)
transforms = st.builds(
    lambda q, s, t: np.vstack([np.hstack([s * rotation(q), np.asarray(t)[:, None]]), [0, 0, 0, 1]]),
    st.tuples(finite, finite, finite, finite).filter(lambda q: np.linalg.norm(q) > 0.1),
    st.floats(0.2, 5.0),
    st.tuples(*[st.floats(-30.0, 30.0, allow_nan=False)] * 3))
handle_sets = st.lists(st.tuples(st.lists(st.integers(0, V.shape[0] - 1), min_size=1, max_size=40),
                                 transforms), min_size=0, max_size=5)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(handle_sets, st.sampled_from(["auto", "soft", "hard"]), st.integers(0, 30))
def test_output_is_always_finite(handles, mode, iterations):
    d = DEFORMER
    d.set_params(constraint_mode="soft" if mode == "hard" and sum(len(v) for v, _ in handles) > 6
                 else mode)
    d.reset_pose()
    d.set_handles([Handle(np.array(v), T) for v, T in handles])
    d.solve(iterations)
    assert np.all(np.isfinite(d.vertices()))
    assert np.all(np.isfinite(d.display_vertices()))
    assert np.isfinite(d.energy())
