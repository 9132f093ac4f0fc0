"""``irbf animate``: key frames equal ``irbf pose`` with the key's transforms, the frame count
follows --fps, outputs read back, and bad input gives one line."""
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from irbf_core import load_mesh, save_mesh, tuning_fork
from irbf_core.export import read_glb_animation
from irbf_core.transforms import transform_from_fields


def run(*args):
    p = subprocess.run([sys.executable, "-m", "irbf_core", *map(str, args)], capture_output=True,
                       text=True, cwd=ROOT, timeout=600)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="module")
def fork_keys(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("animate")
    V, F = tuning_fork(subdivisions=3)
    mesh = tmp / "fork.obj"
    save_mesh(mesh, V, F)
    V, F = load_mesh(mesh)
    base = np.flatnonzero(V[:, 2] < 0.1)
    tip = np.flatnonzero((V[:, 2] > 1.45) & (V[:, 0] < 0))
    c = V[tip].mean(axis=0)
    Ts = [np.eye(4), transform_from_fields([0, 0.2, 0], [35, 0, 0], [1, 1, 1], c),
          transform_from_fields([-0.3, 0, 0.05], [-25, 10, 0], [1, 1, 1], c)]
    keys = tmp / "keys.json"
    keys.write_text(json.dumps({"handles": [{"vertices": base.tolist()}, {"vertices": tip.tolist()}],
                                "keys": [{"time": t, "transforms": [np.eye(4).tolist(), T.tolist()]}
                                         for t, T in zip((0.0, 1.0, 2.0), Ts)]}))
    return tmp, mesh, keys, V, F, base, tip, Ts


def test_key_frames_equal_irbf_pose(fork_keys):
    tmp, mesh, keys, V, F, base, tip, Ts = fork_keys
    out = tmp / "anim.glb"
    code, _, err = run("animate", mesh, "--keys", keys, "--fps", "30", "--report", tmp / "r.json",
                       "--quiet", "-o", out)
    assert code == 0, err
    F2, rest, frames, times, _ = read_glb_animation(out)
    assert frames.shape[0] == 61 and np.allclose(times, np.arange(61) / 30.0)
    report = json.loads((tmp / "r.json").read_text())
    assert report["frames"] == 61 and set(report["timings_s"]) >= {"precompute", "bake", "write"}
    diag = np.linalg.norm(np.ptp(V, axis=0))
    for frame, T in ((30, Ts[1]), (60, Ts[2])):
        pose = tmp / "pose.json"
        pose.write_text(json.dumps({"handles": [
            {"vertices": base.tolist(), "transform": np.eye(4).tolist()},
            {"vertices": tip.tolist(), "transform": T.tolist()}]}))
        posed = tmp / f"posed{frame}.obj"
        code, _, err = run("pose", mesh, "--handles", pose, "--quiet", "-o", posed)
        assert code == 0, err
        U, _ = load_mesh(posed)
        assert np.abs(frames[frame] - U).max() < 1e-3 * diag


def test_a_numbered_sequence(fork_keys):
    tmp, mesh, keys, V, F, *_ = fork_keys
    code, _, err = run("animate", mesh, "--keys", keys, "--fps", "4", "--quiet",
                       "-o", tmp / "seq" / "f_%03d.ply")
    assert code == 2 and "does not exist" in err  # said before any work
    (tmp / "seq").mkdir()
    code, _, err = run("animate", mesh, "--keys", keys, "--fps", "4", "--quiet",
                       "-o", tmp / "seq" / "f_%03d.ply")
    assert code == 0, err
    files = sorted((tmp / "seq").glob("f_*.ply"))
    assert [f.name for f in files] == [f"f_{k:03d}.ply" for k in range(9)]
    U, F2 = load_mesh(files[0])
    assert np.allclose(U, V, atol=1e-5) and np.array_equal(F2, F)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["keys"][1].update(time=0.0), "share a time"),
    (lambda d: d["handles"][0].update(vertices=[10 ** 8]), "out of range"),
    (lambda d: d["keys"][2].update(transforms=[[[1.0]]]), "key 2 needs 2"),
])
def test_bad_keys_give_one_line(fork_keys, tmp_path, change, message):
    _, mesh, keys, *_ = fork_keys
    doc = json.loads(keys.read_text())
    change(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    code, _, err = run("animate", mesh, "--keys", bad, "--quiet", "-o", tmp_path / "a.glb")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "bad.json" in lines[0] and message in lines[0], err


def test_output_must_be_glb_or_a_pattern(fork_keys, tmp_path):
    _, mesh, keys, *_ = fork_keys
    code, _, err = run("animate", mesh, "--keys", keys, "--quiet", "-o", tmp_path / "a.obj")
    assert code == 2 and "a.obj" in err and "%04d" in err


def test_a_point_cloud_is_refused_in_one_line_that_says_why(fork_keys, tmp_path):
    # A cloud is posed (irbf pose) but not animated: the line says so, rather than calling
    # .xyz an unsupported extension or a faceless PLY a surface with no triangles.
    _, mesh, keys, V, *_ = fork_keys
    cloud = tmp_path / "points.xyz"
    np.savetxt(cloud, V)
    code, _, err = run("animate", cloud, "--keys", keys, "--quiet", "-o", tmp_path / "a.glb")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert "points.xyz: a point cloud; irbf animate animates a surface mesh" in lines[0], err
