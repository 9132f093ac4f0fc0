"""Bad and awkward inputs, made here: the CLI and the editor answer each with a valid result or
a one-line error that names the file and the problem; never a traceback, never a hang."""
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import ROOT, capsule

from irbf_core import IRBFError
from irbf_core.mesh_io import save_mesh
from irbf_editor import EditorModel


def write_obj(path, V, F=()):
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(V, dtype=float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(F, dtype=int).reshape(-1, 3)]
    path.write_text("\n".join(lines) + "\n")
    return path


def corpus(tmp):
    """name -> (path, expected) where expected is "ok" or a fragment of the one-line error."""
    V, F = capsule(count=(16, 16))
    cases = {}
    cases["missing file"] = (tmp / "missing.obj", "no such file")
    (tmp / "empty.obj").write_text("")
    cases["empty file"] = (tmp / "empty.obj", "empty")
    (tmp / "random.ply").write_bytes(np.random.default_rng(1).bytes(5000))
    cases["random bytes"] = (tmp / "random.ply", "random.ply")
    (tmp / "mesh.3ds").write_text("x")
    cases["unsupported extension"] = (tmp / "mesh.3ds", "unsupported extension")
    cases["vertices, no faces"] = (write_obj(tmp / "cloud.obj", V), "ok")  # a point cloud
    cases["a flat cloud"] = (write_obj(tmp / "flatcloud.obj", V * [1, 1, 0]), "one plane")
    cases["a flat mesh"] = (write_obj(tmp / "flat.obj", V * [1, 0, 1], F), "ok")
    bad = V.copy()
    bad[5] = [np.nan, 0, np.inf]
    cases["NaN and inf coordinates"] = (write_obj(tmp / "nan.obj", bad, F), "NaN or infinite")
    broken = F.copy()
    broken[3, 1] = V.shape[0] + 10
    cases["face index out of range"] = (write_obj(tmp / "range.obj", V, broken), "out of range")
    messy = np.vstack([F, F[:10], [[0, 0, 1], [2, 2, 2]]])
    cases["degenerate and duplicate faces"] = (write_obj(tmp / "messy.obj", V, messy), "ok")
    fin = np.vstack([F, [[F[0, 0], F[0, 1], V.shape[0]]]])
    cases["non-manifold edge"] = (write_obj(tmp / "fin.obj", np.vstack([V, [[0.0, 2.0, 0.0]]]), fin), "ok")
    cases["open surface"] = (write_obj(tmp / "open.obj", V, F[V[F].mean(axis=1)[:, 2] < 0.8]), "ok")
    parts = [trimesh.creation.icosphere(subdivisions=1) for _ in range(40)]
    for k, p in enumerate(parts):
        p.apply_translation([3.0 * (k % 8), 3.0 * (k // 8), 0])
    many = trimesh.util.concatenate(parts)
    cases["40 disconnected parts"] = (write_obj(tmp / "parts.obj", many.vertices, many.faces), "ok")
    cases["inverted orientation"] = (write_obj(tmp / "inverted.obj", V, F[:, ::-1]), "ok")
    cases["1e-6 scale"] = (write_obj(tmp / "tiny.obj", V * 1e-6, F), "ok")
    cases["1e6 scale"] = (write_obj(tmp / "huge.obj", V * 1e6 + 3e6, F), "ok")
    return cases


CASES = ["missing file", "empty file", "random bytes", "unsupported extension",
         "vertices, no faces", "a flat cloud", "a flat mesh", "NaN and inf coordinates",
         "face index out of range",
         "degenerate and duplicate faces", "non-manifold edge", "open surface",
         "40 disconnected parts", "inverted orientation", "1e-6 scale", "1e6 scale"]


def anchor_and_move(V, fraction=0.15):
    """A pose file: the lowest vertices stay, the highest move by 10% of the size."""
    z = V[:, 2]
    lo, hi = np.quantile(z, [fraction, 1 - fraction])
    T = np.eye(4)
    T[0, 3] = 0.1 * float(np.ptp(V, axis=0).max())
    return {"handles": [{"vertices": np.flatnonzero(z <= lo).tolist()},
                        {"vertices": np.flatnonzero(z >= hi).tolist(), "transform": T.tolist()}]}


def run_cli(*args, timeout=300):
    p = subprocess.run([sys.executable, "-m", "irbf_core", *map(str, args)], capture_output=True,
                       text=True, cwd=ROOT, timeout=timeout)
    return p.returncode, p.stderr


@pytest.mark.parametrize("case", CASES)
def test_cli_and_editor_answer_every_input(tmp_path, case):
    path, expected = corpus(tmp_path)[case]
    out = tmp_path / "out.ply"
    pose = tmp_path / "pose.json"
    if expected == "ok":
        from irbf_core.objects import load_object

        V = load_object(path).points
        pose.write_text(json.dumps(anchor_and_move(V)))
    else:
        pose.write_text(json.dumps({"handles": [{"vertices": [0]}]}))
    code, err = run_cli("pose", path, "--handles", pose, "--iterations", "20", "--no-cache",
                        "--quiet", "-o", out)
    assert "Traceback" not in err
    model = EditorModel(cache=False, background=False)
    if expected == "ok":
        assert code == 0, err
        from irbf_core.objects import load_attachment

        U = load_attachment(out).points
        assert U.shape == V.shape and np.all(np.isfinite(U))
        model.open_mesh(path)
        assert model.deformer is not None and not model.error
    else:
        assert code == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and path.name in lines[0] and expected in lines[0], err
        with pytest.raises(IRBFError) as info:
            model.open_mesh(path)
        assert path.name in str(info.value) and expected in str(info.value)
        assert "\n" not in str(info.value)


@pytest.mark.parametrize("content, expected", [
    ({"handles": [{"vertices": [10 ** 7]}]}, "out of range"),
    ({"handles": [{"vertices": []}]}, "no vertices"),
    ({"handles": [{"vertices": [0], "transform": [[float("nan")] * 4] * 4}]}, "NaN"),
    ({"handles": [{"vertices": [0], "transform": np.diag([1.0, 1, 0, 1]).tolist()}]}, "singular"),
    ({"handles": [{"vertices": [0], "transform": [[1, 0], [0, 1]]}]}, "4x4"),
    ({"handles": "everything"}, "list 'handles'"),
    ("{not json", "not valid JSON"),
    ({"handles": [{"vertices": [0.5]}]}, "non-integer"),
])
def test_bad_pose_files_are_one_line_errors(tmp_path, content, expected):
    V, F = capsule(count=(12, 12))
    mesh = tmp_path / "m.obj"
    save_mesh(mesh, V, F)
    pose = tmp_path / "pose.json"
    pose.write_text(content if isinstance(content, str) else json.dumps(content))
    code, err = run_cli("pose", mesh, "--handles", pose, "--no-cache", "--quiet",
                        "-o", tmp_path / "o.obj")
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and expected in err, err


@pytest.mark.parametrize("name", ["overlapping", "coinciding", "dragged 100x", "every vertex",
                                  "no handles"])
def test_awkward_poses_give_finite_results(tmp_path, name):
    V, F = capsule(count=(12, 12))
    mesh = tmp_path / "m.obj"
    save_mesh(mesh, V, F)
    z = V[:, 2]
    T = np.eye(4)
    T[:3, 3] = [0.3, 0, 0]
    low, high = np.flatnonzero(z < -0.8).tolist(), np.flatnonzero(z > 0.8).tolist()
    handles = {
        "overlapping": [{"vertices": low}, {"vertices": low[: len(low) // 2] + high, "transform": T.tolist()}],
        "coinciding": [{"vertices": high}, {"vertices": high, "transform": T.tolist()}],
        "dragged 100x": [{"vertices": low}, {"vertices": high, "transform": (np.eye(4) + np.pad(
            [[0, 0, 0, 260.0]], ((0, 3), (0, 0)))).tolist()}],
        "every vertex": [{"vertices": list(range(V.shape[0])), "transform": T.tolist()}],
        "no handles": [],
    }[name]
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"handles": handles}))
    out = tmp_path / "o.ply"
    code, err = run_cli("pose", mesh, "--handles", pose, "--no-cache", "--quiet", "-o", out)
    assert code == 0, err
    from irbf_core import load_mesh

    U, _ = load_mesh(out)
    assert np.all(np.isfinite(U))
    if name == "no handles":
        assert np.allclose(U, V)
    if name == "every vertex":
        assert np.allclose(U, V + [0.3, 0, 0], atol=1e-3)


def test_a_mesh_of_two_million_vertices_works(tmp_path):
    # 2.6M vertices: a perfect sphere, the slowest shape for the medial balls' nearest-point
    # queries (every triangle is about as near as the nearest).
    m = trimesh.creation.icosphere(subdivisions=9)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    assert V.shape[0] >= 2_000_000
    mesh = tmp_path / "big.ply"
    save_mesh(mesh, V, F)
    z = V[:, 2]
    T = np.eye(4)
    T[2, 3] = 0.2
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"handles": [{"vertices": np.flatnonzero(z < -0.95).tolist()},
                                            {"vertices": np.flatnonzero(z > 0.95).tolist(),
                                             "transform": T.tolist()}]}))
    out = tmp_path / "out.ply"
    # Into the tests' cache, which the editor below reads back: both paths, and a cache entry
    # of 2.6M vertices, for one precomputation.
    code, err = run_cli("pose", mesh, "--handles", pose, "--iterations", "10", "--quiet",
                        "-o", out, timeout=900)
    assert code == 0, err
    from irbf_core import load_mesh

    U, _ = load_mesh(out)
    assert U.shape == V.shape and np.all(np.isfinite(U))
    assert np.allclose(U[z > 0.95, 2] - V[z > 0.95, 2], 0.2, atol=0.02)
    model = EditorModel(cache=True, background=False)
    model.open_mesh(mesh)
    assert model.deformer.cache_hit
    model.add_handle(V[np.argmax(z)], 0.1)
    model.set_handle_transform(0, T)
    model.step()
    assert np.all(np.isfinite(model.posed)) and not model.error


def test_editor_without_a_display_says_so_in_one_line():
    # The whole output is one line (Polyscope's own messages of the failed start are held
    # back), and it says whether no display is set or the one set does not answer.
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    for display, expected in ((None, "cannot open a window: no display (DISPLAY is not set)"),
                              (":4321", "cannot open a window on display ':4321' "
                                        "(is an X server running there?)")):
        p = subprocess.run([sys.executable, "-m", "irbf_editor"], capture_output=True, text=True,
                           cwd=ROOT, env=env if display is None else {**env, "DISPLAY": display},
                           timeout=120)
        assert p.returncode == 2
        assert (p.stdout + p.stderr).splitlines() == [f"irbf-editor: error: {expected}"], p.stderr
