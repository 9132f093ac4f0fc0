"""Writing animations: a glTF binary (.glb) with one morph target per frame, or a numbered
sequence of meshes (``OUT_%04d.obj``, any format :func:`irbf_core.save_mesh` writes).

The .glb holds the rest mesh, one morph target per frame (its displacement from the rest
mesh) and an animation of the morph weights that switches to frame k at its time (linear
between neighbouring frames), which is what Blender (shape keys) and three.js (morph targets)
import.
"""
from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np

from .errors import IRBFError

_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942


def plural(count, noun):
    """``"1 frame"``, ``"3 frames"``: a count with its noun."""
    return f"{count} {noun}" + ("" if count == 1 else "s")


def is_sequence_pattern(path):
    """Whether ``path`` names a numbered sequence (``%d``, ``%04d`` or ``{frame}``)."""
    name = Path(path).name
    return bool(re.search(r"%0?\d*d", name)) or "{frame" in name


def frame_path(pattern, k):
    """The file of frame ``k`` of a sequence pattern."""
    pattern = str(pattern)
    if "{frame" in pattern:
        return Path(pattern.format(frame=k))
    return Path(pattern % k)


def write_sequence(pattern, F, frames):
    """Write frame k to ``frame_path(pattern, k)``; returns the paths.

    The sequence replaces one written there before: the frames of the same pattern that follow
    the last one written, as long as they run on without a gap, are removed (a shorter export
    over a longer one left the longer one's last frames, a mixed animation). Their paths are
    :func:`stale_frames` of the pattern before writing.
    """
    from .mesh_io import save_mesh

    paths = []
    for k, U in enumerate(frames):
        path = frame_path(pattern, k)
        save_mesh(path, np.asarray(U, dtype=np.float64), F)
        paths.append(path)
    for path in stale_frames(pattern, len(paths)):
        path.unlink()
    return paths


def stale_frames(pattern, count):
    """The files of the frames ``count``, ``count + 1``, ... of a sequence pattern, up to the
    first that does not exist: what a sequence of ``count`` frames leaves of a longer one."""
    stale = []
    while frame_path(pattern, count + len(stale)).is_file():
        stale.append(frame_path(pattern, count + len(stale)))
    return stale


def _pad(data, fill=b"\x00"):
    return data + fill * (-len(data) % 4)


def glb_bytes(F, rest, frames, times, name="irbf"):
    """The .glb file contents of an animation.

    Parameters
    ----------
    F : (f, 3) int array
    rest : (n, 3) float array
        The mesh without morphing.
    frames : (nf, n, 3) float array
        Posed vertices of every frame.
    times : (nf,) float array
        Seconds, increasing.
    name : str
    """
    F = np.ascontiguousarray(F, dtype=np.uint32)
    rest = np.ascontiguousarray(rest, dtype=np.float32)
    frames = np.asarray(frames, dtype=np.float32)
    times = np.ascontiguousarray(times, dtype=np.float32).reshape(-1)
    nf = frames.shape[0]
    if frames.shape[1:] != rest.shape or times.size != nf or nf == 0:
        raise IRBFError("an animation needs frames of the mesh's shape and one time per frame")
    if nf > 1 and np.any(np.diff(times) <= 0):
        raise IRBFError("frame times must increase")
    blob = bytearray()
    views, accessors = [], []

    def add(array, kind, target=None, bounds=False):
        offset = len(blob)
        raw = np.ascontiguousarray(array).tobytes()
        blob.extend(_pad(raw))
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        views.append(view)
        a = np.asarray(array)
        acc = {"bufferView": len(views) - 1, "componentType": _UINT if a.dtype == np.uint32 else _FLOAT,
               "count": int(a.shape[0]), "type": kind}
        if bounds:
            flat = a.reshape(a.shape[0], -1)
            acc["min"] = flat.min(axis=0).astype(np.float64).tolist()
            acc["max"] = flat.max(axis=0).astype(np.float64).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    indices = add(F.reshape(-1), "SCALAR", _ELEMENT_ARRAY_BUFFER)
    position = add(rest, "VEC3", _ARRAY_BUFFER, bounds=True)
    targets = [{"POSITION": add(np.ascontiguousarray(frames[k] - rest), "VEC3", _ARRAY_BUFFER,
                                bounds=True)} for k in range(nf)]
    weights = np.eye(nf, dtype=np.float32).reshape(-1)  # at frame k's time: only target k
    t_acc = add(times, "SCALAR", bounds=True)
    w_acc = add(weights, "SCALAR")
    doc = {
        "asset": {"version": "2.0", "generator": "irbf animate"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [{"name": name, "weights": [0.0] * nf,
                    "extras": {"targetNames": [f"frame_{k:04d}" for k in range(nf)]},
                    "primitives": [{"attributes": {"POSITION": position}, "indices": indices,
                                    "mode": 4, "targets": targets}]}],
        "animations": [{"name": "pose", "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
                        "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "LINEAR"}]}],
        "buffers": [{"byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    js = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    binary = bytes(blob)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (struct.pack("<III", _GLB_MAGIC, 2, total) + struct.pack("<II", len(js), _JSON_CHUNK) + js
            + struct.pack("<II", len(binary), _BIN_CHUNK) + binary)


def write_glb(path, F, rest, frames, times, name="irbf"):
    """Write an animation as a .glb (atomically)."""
    from .mesh_io import atomic_write

    atomic_write(path, glb_bytes(F, rest, frames, times, name))
    return Path(path)


def read_glb_animation(path):
    """Read back what :func:`write_glb` writes.

    Returns
    -------
    F : (f, 3) int64 array
    rest : (n, 3) float32 array
    frames : (nf, n, 3) float32 array
        Rest plus each morph target.
    times : (nf,) float32 array
    weights : (nf, nf) float32 array
        The animation's weight vector at each time.
    """
    data = Path(path).read_bytes()
    try:
        magic, version, total = struct.unpack_from("<III", data, 0)
        if magic != _GLB_MAGIC or version != 2 or total != len(data):
            raise ValueError("not a glTF 2 binary")
        jlen, jtype = struct.unpack_from("<II", data, 12)
        doc = json.loads(data[20:20 + jlen])
        blen, btype = struct.unpack_from("<II", data, 20 + jlen)
        if jtype != _JSON_CHUNK or btype != _BIN_CHUNK:
            raise ValueError("unexpected chunks")
        binary = data[28 + jlen:28 + jlen + blen]
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise IRBFError(f"{path}: not a glTF binary ({exc})") from None

    def read(index):
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        dtype = np.uint32 if acc["componentType"] == _UINT else np.float32
        width = {"SCALAR": 1, "VEC3": 3}[acc["type"]]
        a = np.frombuffer(binary, dtype=dtype, count=acc["count"] * width,
                          offset=view["byteOffset"] + acc.get("byteOffset", 0))
        return a.reshape(acc["count"], width) if width > 1 else a

    prim = doc["meshes"][0]["primitives"][0]
    F = read(prim["indices"]).astype(np.int64).reshape(-1, 3)
    rest = read(prim["attributes"]["POSITION"])
    frames = np.array([rest + read(t["POSITION"]) for t in prim["targets"]], dtype=np.float32)
    sampler = doc["animations"][0]["samplers"][0]
    times = read(sampler["input"])
    weights = read(sampler["output"]).reshape(times.size, -1)
    return F, rest, frames, times, weights
