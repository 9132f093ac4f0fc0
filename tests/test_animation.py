"""Keyframes: interpolation between keys, keys files, baked frames."""
import json

import numpy as np
import pytest

from irbf_core import Deformer, Handle, IRBFError, IRBFParams, tuning_fork
from irbf_core.animation import Animation, bake, load_keys_json, pivots_of
from irbf_core.transforms import matrix_from_euler, transform_from_fields


def test_pose_at_holds_outside_and_interpolates_between_keys():
    c = np.array([[0.0, 0.0, 1.0]])
    T1 = transform_from_fields([0.4, 0, 0], [0, 0, 60], [1, 1, 1], c[0])
    anim = Animation([0.0, 2.0], np.array([[np.eye(4)], [T1]]), c)
    assert np.allclose(anim.pose_at(-1.0)[0], np.eye(4)) and np.allclose(anim.pose_at(5.0)[0], T1)
    mid = anim.pose_at(1.0)[0]
    assert np.allclose(mid[:3, :3] @ c[0] + mid[:3, 3], c[0] + [0.2, 0, 0])
    assert np.allclose(mid[:3, :3], matrix_from_euler([0, 0, 30]))
    assert np.allclose(anim.frame_times(30), np.arange(61) / 30)
    with pytest.raises(IRBFError):
        Animation([1.0, 1.0], np.array([[np.eye(4)], [T1]]), c)


def keys_file(tmp_path, V, base, tip, times=(0.0, 1.0, 2.0)):
    c = V[tip].mean(axis=0)
    T1 = transform_from_fields([0, 0.2, 0], [35, 0, 0], [1, 1, 1], c)
    T2 = transform_from_fields([-0.3, 0, 0], [-25, 0, 0], [1, 1, 1], c)
    doc = {"handles": [{"vertices": base.tolist()}, {"vertices": tip.tolist()}],
           "keys": [{"time": t, "transforms": [np.eye(4).tolist(), T.tolist()]}
                    for t, T in zip(times, (np.eye(4), T1, T2))]}
    path = tmp_path / "keys.json"
    path.write_text(json.dumps(doc))
    return path, (np.eye(4), T1, T2)


def test_keys_file_and_bad_ones(tmp_path):
    V, F = tuning_fork(subdivisions=2)
    base, tip = np.flatnonzero(V[:, 2] < 0.1), np.flatnonzero(V[:, 2] > 1.5)
    path, Ts = keys_file(tmp_path, V, base, tip)
    handles, anim = load_keys_json(path, V)
    assert len(handles) == 2 and np.array_equal(handles[1].vertices, tip)
    assert np.allclose(anim.pivots, pivots_of(V, handles)) and np.allclose(anim.transforms[2, 1], Ts[2])
    doc = json.loads(path.read_text())
    doc["keys"][1]["transforms"] = [np.eye(4).tolist()]
    path.write_text(json.dumps(doc))
    with pytest.raises(IRBFError, match="keys.json: key 1 needs 2"):
        load_keys_json(path, V)
    doc["keys"][1]["transforms"] = [np.eye(4).tolist(), np.zeros((4, 4)).tolist()]
    path.write_text(json.dumps(doc))
    with pytest.raises(IRBFError, match="singular|last row"):
        load_keys_json(path, V)


def test_baked_frames_at_keys_equal_a_posed_solve(tmp_path):
    V, F = tuning_fork(subdivisions=2)
    base, tip = np.flatnonzero(V[:, 2] < 0.1), np.flatnonzero(V[:, 2] > 1.5)
    path, Ts = keys_file(tmp_path, V, base, tip)
    handles, anim = load_keys_json(path, V)
    params = IRBFParams(n_centers=60)
    d = Deformer(V, F, params)
    d.set_handles([Handle(h.vertices, T) for h, T in zip(handles, anim.transforms[0])])
    times, frames, its = bake(d, anim, 10)
    assert frames.shape == (21, V.shape[0], 3) and np.allclose(times, np.arange(21) / 10)
    diag = np.linalg.norm(np.ptp(V, axis=0))
    for frame, T in ((10, Ts[1]), (20, Ts[2])):
        ref = Deformer(V, F, params)
        ref.set_handles([Handle(base), Handle(tip, T)])
        ref.solve(200)
        assert np.abs(frames[frame] - ref.vertices()).max() < 1e-3 * diag
    assert np.abs(frames[0] - V).max() < 1e-6 * diag  # the first key is the rest pose
