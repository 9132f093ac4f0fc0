"""Animations written as glTF binaries with morph targets, or as numbered mesh sequences."""
import json
import shutil
import subprocess

import numpy as np
import pytest

from irbf_core import IRBFError, load_mesh, tuning_fork
from irbf_core.export import (frame_path, glb_bytes, is_sequence_pattern, read_glb_animation,
                              stale_frames, write_glb, write_sequence)


def frames_of(V, count=5):
    return np.array([V + [0.1 * k, 0, 0.05 * k * k] for k in range(count)], dtype=np.float32)


def test_glb_round_trip(tmp_path):
    V, F = tuning_fork(subdivisions=1)
    frames = frames_of(V)
    times = np.arange(5) / 30.0
    out = write_glb(tmp_path / "a.glb", F, V, frames, times)
    F2, rest, back, t2, w = read_glb_animation(out)
    assert np.array_equal(F2, F) and np.allclose(rest, V.astype(np.float32))
    assert np.allclose(back, frames, atol=1e-6) and np.allclose(t2, times)
    assert np.array_equal(w, np.eye(5))  # frame k's time shows target k only
    data = out.read_bytes()
    assert data[:4] == b"glTF" and len(data) % 4 == 0
    doc = json.loads(data[20:20 + int.from_bytes(data[12:16], "little")])
    pos = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    assert "min" in pos and "max" in pos  # required for POSITION accessors
    with pytest.raises(IRBFError):
        glb_bytes(F, V, frames, times[::-1])
    bad = tmp_path / "b.glb"
    bad.write_bytes(b"nope")
    with pytest.raises(IRBFError, match="b.glb"):
        read_glb_animation(bad)


def test_numbered_sequences(tmp_path):
    V, F = tuning_fork(subdivisions=1)
    assert is_sequence_pattern("out_%04d.obj") and is_sequence_pattern("f{frame:03d}.ply")
    assert not is_sequence_pattern("out.glb")
    paths = write_sequence(tmp_path / "f_%03d.ply", F, frames_of(V, 3))
    assert [p.name for p in paths] == ["f_000.ply", "f_001.ply", "f_002.ply"]
    U, F2 = load_mesh(paths[2])
    assert np.allclose(U, frames_of(V, 3)[2], atol=1e-5) and np.array_equal(F2, F)
    assert frame_path("x{frame:02d}.obj", 7).name == "x07.obj"


def test_a_shorter_sequence_replaces_a_longer_one(tmp_path):
    # Exported again with fewer frames (a lower fps), the pattern must hold the new animation
    # only: the earlier export's frames after the new last one go, up to the first gap (files
    # after a gap are not part of that run and stay).
    V, F = tuning_fork(subdivisions=1)
    pattern = tmp_path / "s_%02d.obj"
    write_sequence(pattern, F, frames_of(V, 6))
    keep = tmp_path / "s_09.obj"
    keep.write_text("not a frame of that run")
    assert [p.name for p in stale_frames(pattern, 2)] == ["s_02.obj", "s_03.obj", "s_04.obj", "s_05.obj"]
    write_sequence(pattern, F, frames_of(V, 2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s_00.obj", "s_01.obj", "s_09.obj"]
    assert stale_frames(pattern, 2) == []


BLENDER_SCRIPT = r'''
import sys, json
import numpy
numpy.bool = bool  # the glTF importer of Blender 3.x uses it
import bpy
path, out, frame = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = 30
bpy.ops.import_scene.gltf(filepath=path)
obj = [o for o in bpy.context.scene.objects if o.type == "MESH"][0]
action = obj.data.shape_keys.animation_data.action
bpy.context.scene.frame_set(int(frame))
me = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
json.dump({"shape_keys": len(obj.data.shape_keys.key_blocks), "frame_range": list(action.frame_range),
           "vertices": [list(obj.matrix_world @ v.co) for v in me.vertices]}, open(out, "w"))
'''


@pytest.mark.skipif(shutil.which("blender") is None, reason="needs blender")
def test_blender_imports_the_glb_frames(tmp_path):
    V, F = tuning_fork(subdivisions=2)
    frames = np.array([V + [0.0, 0.0, 0.02 * k] + 0.01 * k * np.sin(V) for k in range(31)], dtype=np.float32)
    glb = write_glb(tmp_path / "a.glb", F, V, frames, np.arange(31) / 30.0)
    script = tmp_path / "check.py"
    script.write_text(BLENDER_SCRIPT)
    out = tmp_path / "blender.json"
    p = subprocess.run(["blender", "-b", "--python", str(script), "--", str(glb), str(out), "17"],
                       capture_output=True, text=True, timeout=300)
    assert out.exists(), p.stdout[-2000:] + p.stderr[-2000:]
    got = json.loads(out.read_text())
    assert got["shape_keys"] == 32 and got["frame_range"] == [0.0, 30.0]  # basis + one per frame
    B = np.array(got["vertices"])
    ours = np.column_stack([B[:, 0], B[:, 2], -B[:, 1]])  # Blender is z up, glTF y up
    assert np.abs(ours - frames[17]).max() < 1e-5
