"""The ``irbf pose`` contract: outputs, report fields, and one-line errors."""
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, capsule, end_handles, shared_data

from irbf_core.cli import main
from irbf_core.mesh_io import load_mesh, save_mesh

REPORT_KEYS = {"vertices", "centers", "spheres", "distance", "iterations",
               "max_constraint_error", "volume_ratio", "boundary_edges", "timings_s",
               "max_edge_stretch", "p999_edge_stretch"}
TIMING_KEYS = {"load", "precompute", "factor", "solve", "eval"}


@pytest.fixture()
def capsule_files(tmp_path):
    V, F = capsule()
    mesh = tmp_path / "capsule.obj"
    save_mesh(mesh, V, F)
    bottom, top = end_handles(V)
    T = np.eye(4)
    T[:3, 3] = [0.4, 0.0, 0.0]
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"handles": [
        {"vertices": bottom.tolist(), "transform": np.eye(4).tolist()},
        {"vertices": top.tolist(), "transform": T.tolist()}]}))
    return mesh, pose, V, F, bottom, top


def run(*args):
    """Run the CLI in a subprocess: exit code, stdout, stderr."""
    p = subprocess.run([sys.executable, "-m", "irbf_core", *map(str, args)], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_pose_json_writes_mesh_and_report(capsule_files, tmp_path):
    mesh, pose, V, F, bottom, top = capsule_files
    out, report = tmp_path / "posed.ply", tmp_path / "report.json"
    assert main(["pose", str(mesh), "--handles", str(pose), "--centers", "60", "--iterations",
                 "30", "--report", str(report), "-o", str(out), "--quiet"]) == 0
    U, F2 = load_mesh(out)
    assert U.shape == V.shape and np.array_equal(F2, F)
    assert np.allclose(U[top], V[top] + [0.4, 0, 0], atol=0.005 * np.linalg.norm(np.ptp(V, 0)))
    assert np.allclose(U[bottom], V[bottom], atol=0.005 * np.linalg.norm(np.ptp(V, 0)))
    r = json.loads(report.read_text())
    assert REPORT_KEYS <= set(r) and TIMING_KEYS <= set(r["timings_s"])
    assert r["vertices"] == V.shape[0] and r["centers"] == 60 and r["iterations"] == 30
    assert r["max_constraint_error"] < 0.005
    assert 0.97 <= r["volume_ratio"] <= 1.03
    assert r["boundary_edges"] == 0
    # the report's distortion is that of the mesh written
    from irbf_core.metrics import stretch_summary

    s = stretch_summary(V, U, F)
    assert r["max_edge_stretch"] == pytest.approx(s["max_edge_stretch"], rel=1e-4)  # PLY: float32
    assert 1.0 <= r["p999_edge_stretch"] <= r["max_edge_stretch"] < 2.0


def test_pose_fine_width_is_used_and_checked(capsule_files, tmp_path, capsys):
    mesh, pose, V, F, bottom, top = capsule_files
    out, report = tmp_path / "posed.obj", tmp_path / "report.json"
    assert main(["pose", str(mesh), "--handles", str(pose), "--centers", "40", "--fine-width", "0.5",
                 "--fine-gap", "0.4", "--report", str(report), "-o", str(out), "--quiet"]) == 0
    r = json.loads(report.read_text())
    assert r["params"]["fine_width"] == 0.5 and r["params"]["fine_gap"] == 0.4
    U, _ = load_mesh(out)
    assert np.allclose(U[top], V[top] + [0.4, 0, 0], atol=0.005 * np.linalg.norm(np.ptp(V, 0)))
    assert main(["pose", str(mesh), "--handles", str(pose), "--fine-width", "1.5",
                 "-o", str(tmp_path / "bad.obj"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fine_width" in err[0]
    assert main(["pose", str(mesh), "--handles", str(pose), "--fine-width", "0.5", "--fine-gap", "-1",
                 "-o", str(tmp_path / "bad.obj"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fine_gap" in err[0]
    assert not (tmp_path / "bad.obj").exists()


@pytest.mark.parametrize("name", ["bar", "cylinder", "cactus"])
def test_survey_solids_meet_the_targets(name, tmp_path):
    survey = shared_data("survey")
    out, report = tmp_path / f"{name}.off", tmp_path / "report.json"
    code, _, err = run("pose", survey / f"{name}.off", "--sel", survey / f"{name}.sel", "--def",
                       survey / f"{name}.def", "--report", report, "-o", out, "--quiet")
    assert code == 0, err
    r = json.loads(report.read_text())
    assert 0.97 <= r["volume_ratio"] <= 1.03
    assert r["max_constraint_error"] <= 0.005
    U, _ = load_mesh(out)
    assert U.shape[0] == r["vertices"]


def test_survey_plane_runs(tmp_path):
    survey = shared_data("survey")
    out, report = tmp_path / "plane.obj", tmp_path / "report.json"
    code, _, err = run("pose", survey / "plane.off", "--sel", survey / "plane.sel", "--def",
                       survey / "plane.def", "--report", report, "-o", out, "--quiet")
    assert code == 0, err
    r = json.loads(report.read_text())
    assert r["max_constraint_error"] <= 0.01
    assert r["boundary_edges"] > 0  # an open height field: its volume ratio means little
    assert np.all(np.isfinite(load_mesh(out)[0]))


def error_cases(tmp_path, mesh, pose):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{handles: [")
    out_of_range = tmp_path / "range.json"
    out_of_range.write_text(json.dumps({"handles": [{"vertices": [0, 10 ** 6]}]}))
    nan = tmp_path / "nan.json"
    T = np.eye(4).tolist()
    T[0][3] = float("nan")
    nan.write_text(json.dumps({"handles": [{"vertices": [0, 1], "transform": T}]}))
    garbage = tmp_path / "garbage.obj"
    garbage.write_bytes(np.random.default_rng(0).bytes(4096))
    empty = tmp_path / "empty.off"
    empty.write_text("")
    booleans = tmp_path / "booleans.json"
    booleans.write_text(json.dumps({"handles": [{"vertices": [True, False]}]}))
    bad_scale = tmp_path / "scale.json"
    bad_scale.write_text(json.dumps({"handles": [{"vertices": [0]}],
                                     "sphere_scales": [{"index": 0, "scale": [1, -1, 1]}]}))
    far_sphere = tmp_path / "far.json"
    far_sphere.write_text(json.dumps({"handles": [{"vertices": [0]}, {"vertices": [5]}],
                                      "sphere_scales": [{"index": 10 ** 6, "scale": 2}]}))
    return {
        "booleans as vertices": ([mesh, "--handles", booleans], "true/false"),
        "negative sphere scale": ([mesh, "--handles", bad_scale], "scales must be positive"),
        "sphere past the last": ([mesh, "--handles", far_sphere, "--centers", "40", "--quiet"],
                                 "sphere 1000000"),
        "missing mesh": ([tmp_path / "nope.obj", "--handles", pose], "no such file"),
        "missing pose": ([mesh, "--handles", tmp_path / "nope.json"], "no such file"),
        "unreadable mesh": ([garbage, "--handles", pose], "garbage.obj"),
        "empty mesh": ([empty, "--handles", pose], "empty"),
        "bad json": ([mesh, "--handles", bad_json], "not valid JSON"),
        "index out of range": ([mesh, "--handles", out_of_range], "out of range"),
        "nan transform": ([mesh, "--handles", nan], "NaN"),
        "unsupported extension": ([tmp_path / "mesh.xyz", "--handles", pose], "no such file"),
    }


@pytest.mark.parametrize("case", ["missing mesh", "missing pose", "unreadable mesh", "empty mesh",
                                  "bad json", "index out of range", "nan transform",
                                  "booleans as vertices", "negative sphere scale", "sphere past the last"])
def test_errors_are_one_line_without_traceback(capsule_files, tmp_path, case):
    mesh, pose, *_ = capsule_files
    args, expected = error_cases(tmp_path, mesh, pose)[case]
    code, out, err = run("pose", *args, "-o", tmp_path / "out.obj")
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("irbf: error:"), err
    assert expected in lines[0]
    assert not (tmp_path / "out.obj").exists()


def test_unsupported_extension_is_named(capsule_files, tmp_path, capsys):
    mesh, pose, *_ = capsule_files
    other = tmp_path / "mesh.dat"
    other.write_text("1 2 3\n")
    assert main(["pose", str(other), "--handles", str(pose), "-o", str(tmp_path / "o.obj")]) == 2
    assert "unsupported extension '.dat'" in capsys.readouterr().err


def test_a_one_point_cloud_is_a_one_line_error(capsule_files, tmp_path, capsys):
    mesh, pose, *_ = capsule_files
    other = tmp_path / "mesh.xyz"
    other.write_text("1 2 3\n")
    assert main(["pose", str(other), "--handles", str(pose), "-o", str(tmp_path / "o.obj")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mesh.xyz: 1 distinct points" in err[0]


def test_attach_writes_every_object_moved_by_the_map(capsule_files, tmp_path):
    mesh, pose, V, F, bottom, top = capsule_files
    inner = V * [0.5, 0.5, 0.9]           # a smaller copy inside the capsule
    save_mesh(tmp_path / "inner.obj", inner, F)
    np.savetxt(tmp_path / "halo.xyz", V * 1.2)  # points outside it
    report = tmp_path / "report.json"
    args = ["pose", str(mesh), "--handles", str(pose), "--centers", "60", "--iterations", "30",
            "--attach", f"{tmp_path / 'inner.obj'}:{tmp_path / 'inner-posed.ply'}",
            "--attach", f"{tmp_path / 'halo.xyz'}:{tmp_path / 'halo-posed.xyz'}",
            "--report", str(report), "--quiet", "-o", str(tmp_path / "posed.obj")]
    assert main(args) == 0
    U, F2 = load_mesh(tmp_path / "inner-posed.ply")
    assert U.shape == inner.shape and np.array_equal(F2, F)
    halo = np.loadtxt(tmp_path / "halo-posed.xyz")
    assert halo.shape == V.shape and np.all(np.isfinite(halo))
    r = json.loads(report.read_text())
    assert [a["points"] for a in r["attached"]] == [V.shape[0]] * 2
    assert r["attached"][0]["outside"] == 0 and r["attached"][1]["outside"] == V.shape[0]
    # the translation of the top moves the inner copy's top and the halo's top along
    assert (U[top, 0] - inner[top, 0]).mean() > 0.3 and (halo[top, 0] - 1.2 * V[top, 0]).mean() > 0.3


def test_attach_refuses_to_overwrite_an_input(capsule_files, tmp_path, capsys):
    mesh, pose, *_ = capsule_files
    args = ["pose", str(mesh), "--handles", str(pose), "--attach", f"{mesh}:{mesh}",
            "-o", str(tmp_path / "o.obj")]
    assert main(args) == 2
    assert "is an input" in capsys.readouterr().err
    assert main(args[:3] + [str(pose), "--attach", "nocolon", "-o", str(tmp_path / "o.obj")]) == 2
    assert "give IN:OUT" in capsys.readouterr().err


def test_input_mesh_is_not_overwritten(capsule_files, capsys):
    mesh, pose, *_ = capsule_files
    before = mesh.read_bytes()
    assert main(["pose", str(mesh), "--handles", str(pose), "-o", str(mesh), "--quiet"]) == 2
    assert "is the input mesh" in capsys.readouterr().err
    assert mesh.read_bytes() == before
