"""Session files and autosaves: a :class:`~irbf_editor.document.Document` as JSON and back.

A session names its mesh, cloud or tetrahedral mesh (path and content hash) and stores the
whole document: parameters, handles, sphere scales, keys, the pose library, the symmetry plane,
the painted density and the attached objects (their paths).
Floats are written with Python's shortest round-trip representation, so a saved session loads
back to an equal document. Version 1 files (handles, parameters and sphere scales only) still
load.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from irbf_core import IRBFError, IRBFParams, atomic_write, cache_dir

from .document import Document, EditorHandle, Key, mesh_hash

log = logging.getLogger("irbf_editor")

SESSION_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
#: Before version 3 an anchor held its vertices at rest whatever its transform: such an
#: anchor loads with the identity, so that the session shows the pose it saved.
ANCHORS_AT_REST_BEFORE = 3


# ---------------------------------------------------------------------- document <-> dict
def _handle_to_dict(h):
    return {"name": h.name, "uid": int(h.uid), "vertices": h.vertices.tolist(),
            "center": h.center.tolist(), "transform": h.transform.tolist(),
            "anchor": bool(h.anchor), "mirror": None if h.mirror is None else int(h.mirror)}


def _matrix(value, where):
    try:
        T = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise IRBFError(f"{where}: transform is not numeric") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise IRBFError(f"{where}: transform must be a finite 4x4 matrix")
    return T


def _handle_from_dict(item, k, n_vertices, V, where, version=SESSION_VERSION):
    label = f"{where}: handle {k}"
    if not isinstance(item, dict) or "vertices" not in item:
        raise IRBFError(f"{label} needs a 'vertices' list")
    try:
        vertices = np.asarray(item["vertices"], dtype=np.int64).reshape(-1)
    except (TypeError, ValueError):
        raise IRBFError(f"{label} has non-integer vertices") from None
    if vertices.size == 0 or vertices.min() < 0 or vertices.max() >= n_vertices:
        raise IRBFError(f"{label} has vertex indices out of range")
    center = np.asarray(item.get("center", V[vertices].mean(axis=0)), dtype=np.float64)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise IRBFError(f"{label}: center must be three finite numbers")
    mirror = item.get("mirror")
    anchor = bool(item.get("anchor", False))
    transform = _matrix(item.get("transform", np.eye(4).tolist()), label)
    if anchor and version < ANCHORS_AT_REST_BEFORE:
        transform = np.eye(4)
    return EditorHandle(vertices=vertices, center=center, transform=transform, anchor=anchor,
                        name=str(item.get("name", f"handle {k + 1}")),
                        uid=int(item.get("uid", k + 1)),
                        mirror=None if mirror is None else int(mirror))


def document_to_dict(doc, mesh_path, V, F):
    """The session JSON object of a document on mesh (V, F) read from ``mesh_path``."""
    S = [] if doc.sphere_scales is None else [
        {"index": int(b), "scale": doc.sphere_scales[b].tolist()}
        for b in np.flatnonzero(np.any(doc.sphere_scales != 1.0, axis=1))]
    density = None
    if doc.density is not None:
        ids = np.flatnonzero(doc.density != 1.0)
        density = {"size": int(doc.density.size), "indices": ids.tolist(),
                   "values": doc.density[ids].tolist()}
    return {
        "version": SESSION_VERSION,
        "mesh": str(Path(mesh_path).resolve()) if mesh_path else None,
        "mesh_sha256": mesh_hash(V, F),
        "params": doc.params.to_dict(),
        "handles": [_handle_to_dict(h) for h in doc.handles],
        "selected_handle": int(doc.selected_handle),
        "sphere_scales": S,
        "keys": [{"time": float(key.time),
                  "transforms": {str(uid): T.tolist() for uid, T in key.transforms.items()}}
                 for key in doc.keys],
        "time": float(doc.time),
        "poses": {name: [_handle_to_dict(h) for h in hs] for name, hs in doc.poses.items()},
        "symmetry": None if doc.symmetry is None else doc.symmetry.tolist(),
        "mirror_posing": bool(doc.mirror_posing),
        "density": density,
        "fps": float(doc.fps),
        "next_uid": int(doc.next_uid),
        "attachments": [str(Path(p).resolve()) for p in doc.attachments],
    }


def document_from_dict(data, V, where):
    """A Document and the sphere scales still to apply (list of {"index", "scale"}) from a
    session JSON object; raises IRBFError naming ``where`` on bad content."""
    n = V.shape[0]
    saved = dict(data.get("params", {}))
    if saved.get("fine_width") and "fine_gap" not in saved:
        saved["fine_gap"] = 0.0  # saved before fine_gap: a fine function at every centre
    try:
        params = IRBFParams.from_dict(saved)
    except TypeError as exc:
        raise IRBFError(f"{where}: bad parameters ({exc})") from None
    except IRBFError as exc:
        raise IRBFError(f"{where}: {exc}") from None
    version = int(data.get("version", SESSION_VERSION))
    handles = [_handle_from_dict(item, k, n, V, where, version)
               for k, item in enumerate(data.get("handles", []))]
    if len({h.uid for h in handles}) != len(handles):
        raise IRBFError(f"{where}: two handles share a uid")
    keys = []
    for j, item in enumerate(data.get("keys", [])):
        try:
            time = float(item["time"])
            transforms = {int(uid): _matrix(T, f"{where}: key {j}")
                          for uid, T in item["transforms"].items()}
        except (KeyError, TypeError, ValueError, AttributeError):
            raise IRBFError(f"{where}: key {j} needs a time and transforms") from None
        if not np.isfinite(time):
            raise IRBFError(f"{where}: key {j} has a non-finite time")
        keys.append(Key(time, transforms))
    keys.sort(key=lambda key: key.time)
    poses = {}
    for name, items in (data.get("poses") or {}).items():
        poses[str(name)] = [_handle_from_dict(item, k, n, V, f"{where}: pose '{name}'", version)
                            for k, item in enumerate(items)]
    symmetry = data.get("symmetry")
    if symmetry is not None:
        symmetry = np.asarray(symmetry, dtype=np.float64)
        if symmetry.shape != (4,) or not np.all(np.isfinite(symmetry)):
            raise IRBFError(f"{where}: symmetry must be a plane (nx, ny, nz, d)")
    density = None
    dens = data.get("density")
    if dens is not None:
        try:
            density = np.ones(n)
            ids = np.asarray(dens["indices"], dtype=np.int64)
            density[ids] = np.asarray(dens["values"], dtype=np.float64)
        except (KeyError, TypeError, ValueError, IndexError):
            raise IRBFError(f"{where}: density does not fit the mesh") from None
        if int(dens.get("size", n)) != n or not np.all(np.isfinite(density)) or density.min() <= 0:
            raise IRBFError(f"{where}: density must be one positive value per vertex")
    used = max([h.uid for h in handles] + [h.uid for hs in poses.values() for h in hs] + [0])
    try:
        fps = float(data.get("fps", 30.0))
    except (TypeError, ValueError):
        fps = float("nan")
    if not (np.isfinite(fps) and fps > 0):
        raise IRBFError(f"{where}: fps must be a positive number")
    attachments = data.get("attachments") or []
    if not isinstance(attachments, list) or not all(isinstance(a, str) for a in attachments):
        raise IRBFError(f"{where}: attachments must be a list of paths")
    doc = Document(params=params, handles=handles, keys=keys, time=float(data.get("time", 0.0)),
                   attachments=list(attachments),
                   poses=poses, symmetry=symmetry, mirror_posing=bool(data.get("mirror_posing", False)),
                   density=density, fps=fps, next_uid=max(int(data.get("next_uid", 1)), used + 1),
                   selected_handle=min(int(data.get("selected_handle", -1)), len(handles) - 1))
    return doc, list(data.get("sphere_scales", []))


# ---------------------------------------------------------------------- files
def write_session(path, doc, mesh_path, V, F):
    """Write the session of ``doc`` to ``path`` atomically."""
    atomic_write(path, json.dumps(document_to_dict(doc, mesh_path, V, F), indent=1).encode())


def read_session(path):
    """Read a session file of a mesh: :func:`read_session_object` with the object's points and
    triangles, ``(mesh_path, V, F, doc, pending_scales)``."""
    mesh, obj, doc, pending = read_session_object(path)
    return mesh, obj.points, obj.faces, doc, pending


def read_session_object(path):
    """Read a session file.

    Returns
    -------
    mesh_path : str
    obj : irbf_core.objects.PoseObject
        The mesh, cloud or tetrahedral mesh the session poses.
    doc : Document
    pending_scales : list of dict
        Sphere scales to apply once the spheres exist.

    Raises
    ------
    IRBFError
        One line naming the file: missing, not JSON, not a session, its mesh missing or changed.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise IRBFError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise IRBFError(f"{path}: is a folder, not a session file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise IRBFError(f"{path}: not a session file ({exc})") from None
    if not isinstance(data, dict) or data.get("version") not in READABLE_VERSIONS:
        raise IRBFError(f"{path}: not an irbf-editor session (version {SESSION_VERSION})")
    mesh = Path(data.get("mesh") or "")
    if not mesh.is_absolute():
        mesh = path.parent / mesh
    from irbf_core import load_object

    obj = load_object(mesh)
    if data.get("mesh_sha256") and data["mesh_sha256"] != mesh_hash(obj.points, obj.faces):
        raise IRBFError(f"{mesh}: changed since the session was saved (content hash differs)")
    doc, pending = document_from_dict(data, obj.points, str(path))
    return str(mesh), obj, doc, pending


def is_session_file(path):
    """True when ``path`` holds a session (a JSON object with a known ``version``)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(data, dict) and data.get("version") in READABLE_VERSIONS


# ---------------------------------------------------------------------- autosave
def default_autosave_folder():
    return cache_dir() / "autosave"


def autosave_path(V, F, folder=None):
    """Where the session of mesh (V, F) is autosaved: one file per mesh content."""
    folder = Path(folder) if folder is not None else default_autosave_folder()
    return folder / f"{mesh_hash(V, F)[:20]}.json"


def write_autosave(path, doc, mesh_path, V, F):
    """Write an autosave; never raises (a failed autosave is logged and returns False)."""
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        write_session(path, doc, mesh_path, V, F)
    except (OSError, IRBFError) as exc:
        log.warning("autosave failed: %s", exc)
        return False
    return True


def discard_autosave(path):
    try:
        Path(path).unlink()
    except OSError:
        pass
