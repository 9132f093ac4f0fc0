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

from irbf_core import IRBFError, IRBFParams, atomic_write, cache_dir, parse_sphere_scales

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


def _number(data, key, default, where):
    """``data[key]`` as a finite float (``default`` when absent); IRBFError naming the field."""
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise IRBFError(f"{where}: '{key}' must be a finite number, not {json.dumps(value)}")
    return float(value)


def _integer(data, key, default, where):
    """``data[key]`` as an int (``default`` when absent); IRBFError naming the field."""
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise IRBFError(f"{where}: '{key}' must be an integer, not {json.dumps(value)}")
    return int(value)


def _container(data, key, kind, where):
    """``data[key]`` (empty when absent or null) checked to be a list or a dict (``kind``)."""
    value = data.get(key)
    if value is None:
        return kind()
    if not isinstance(value, kind):
        what = "a list" if kind is list else "an object"
        raise IRBFError(f"{where}: '{key}' must be {what}, not {json.dumps(value)[:40]}")
    return value


def _integers(value):
    """Integer indices from a JSON list (no booleans, no fractions), or None."""
    items = value if isinstance(value, list) else [value]
    if not items or any(isinstance(v, bool) or not isinstance(v, int) for v in items):
        return None
    return np.asarray(items, dtype=np.int64)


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
    vertices = _integers(item["vertices"])
    if vertices is None:
        raise IRBFError(f"{label} has non-integer vertices")
    if vertices.min() < 0 or vertices.max() >= n_vertices:
        raise IRBFError(f"{label} has vertex indices out of range")
    try:
        center = np.asarray(item.get("center", V[vertices].mean(axis=0)), dtype=np.float64)
    except (TypeError, ValueError):
        center = np.zeros(0)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise IRBFError(f"{label}: center must be three finite numbers")
    mirror = item.get("mirror")
    if mirror is not None:
        mirror = _integer(item, "mirror", None, label)
    anchor = bool(item.get("anchor", False))
    transform = _matrix(item.get("transform", np.eye(4).tolist()), label)
    if anchor and version < ANCHORS_AT_REST_BEFORE:
        transform = np.eye(4)
    return EditorHandle(vertices=vertices, center=center, transform=transform, anchor=anchor,
                        name=str(item.get("name", f"handle {k + 1}")),
                        uid=_integer(item, "uid", k + 1, label), mirror=mirror)


def _check_links(handles, where):
    """Each handle's uid its own, and each mirror link to another handle of the list."""
    uids = {h.uid for h in handles}
    if len(uids) != len(handles):
        raise IRBFError(f"{where}: two handles share a uid")
    for k, h in enumerate(handles):
        if h.mirror is not None and (h.mirror not in uids or h.mirror == h.uid):
            raise IRBFError(f"{where}: handle {k}'s mirror {h.mirror} is not another handle")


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
    saved = dict(_container(data, "params", dict, where))
    if saved.get("fine_width") and "fine_gap" not in saved:
        saved["fine_gap"] = 0.0  # saved before fine_gap: a fine function at every centre
    try:
        params = IRBFParams.from_dict(saved)
    except (TypeError, ValueError) as exc:
        raise IRBFError(f"{where}: bad parameters ({exc})") from None
    except IRBFError as exc:
        raise IRBFError(f"{where}: {exc}") from None
    version = _integer(data, "version", SESSION_VERSION, where)
    handles = [_handle_from_dict(item, k, n, V, where, version)
               for k, item in enumerate(_container(data, "handles", list, where))]
    _check_links(handles, where)
    keys = []
    for j, item in enumerate(_container(data, "keys", list, where)):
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
    for name, items in _container(data, "poses", dict, where).items():
        label = f"{where}: pose '{name}'"
        if not isinstance(items, list):
            raise IRBFError(f"{label} must be a list of handles")
        poses[str(name)] = [_handle_from_dict(item, k, n, V, label, version)
                            for k, item in enumerate(items)]
        _check_links(poses[str(name)], label)
    symmetry = data.get("symmetry")
    if symmetry is not None:
        try:
            symmetry = np.asarray(symmetry, dtype=np.float64)
        except (TypeError, ValueError):
            symmetry = np.zeros(0)
        if symmetry.shape != (4,) or not np.all(np.isfinite(symmetry)) or not np.any(symmetry[:3]):
            raise IRBFError(f"{where}: symmetry must be a plane (nx, ny, nz, d)")
    density = None
    dens = data.get("density")
    if dens is not None:
        try:
            density = np.ones(n)
            ids = np.asarray(dens["indices"], dtype=np.int64)
            density[ids] = np.asarray(dens["values"], dtype=np.float64)
            size = int(dens.get("size", n))
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            raise IRBFError(f"{where}: density does not fit the mesh") from None
        if size != n or not np.all(np.isfinite(density)) or density.min() <= 0:
            raise IRBFError(f"{where}: density must be one positive value per vertex")
    used = max([h.uid for h in handles] + [h.uid for hs in poses.values() for h in hs] + [0])
    fps = _number(data, "fps", 30.0, where)
    if fps <= 0:
        raise IRBFError(f"{where}: fps must be a positive number")
    attachments = _container(data, "attachments", list, where)
    if not all(isinstance(a, str) for a in attachments):
        raise IRBFError(f"{where}: attachments must be a list of paths")
    scales = parse_sphere_scales(_container(data, "sphere_scales", list, where), where)
    doc = Document(params=params, handles=handles, keys=keys, time=_number(data, "time", 0.0, where),
                   attachments=list(attachments),
                   poses=poses, symmetry=symmetry, mirror_posing=bool(data.get("mirror_posing", False)),
                   density=density, fps=fps,
                   next_uid=max(_integer(data, "next_uid", 1, where), used + 1),
                   selected_handle=min(_integer(data, "selected_handle", -1, where), len(handles) - 1))
    return doc, [{"index": b, "scale": scale.tolist()} for b, scale in scales]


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
    if not isinstance(data, dict) or "version" not in data:
        raise IRBFError(f"{path}: not an irbf-editor session (a JSON object with a 'version')")
    if data["version"] not in READABLE_VERSIONS:
        readable = ", ".join(str(v) for v in READABLE_VERSIONS)
        raise IRBFError(f"{path}: session version {json.dumps(data['version'])} is not one this "
                        f"editor reads ({readable})")
    named = data.get("mesh")
    if not isinstance(named, str) or not named:
        raise IRBFError(f"{path}: the session names no mesh file ('mesh' is {json.dumps(named)})")
    mesh, obj = session_mesh(path, named, data.get("mesh_sha256"))
    if data.get("mesh_sha256") and data["mesh_sha256"] != mesh_hash(obj.points, obj.faces):
        raise IRBFError(f"{path}: its mesh {mesh} changed since the session was saved "
                        "(content hash differs)")
    try:
        doc, pending = document_from_dict(data, obj.points, str(path))
    except IRBFError:  # already one line naming the file and the field (a ValueError too)
        raise
    except (TypeError, ValueError, KeyError, AttributeError, IndexError) as exc:
        # a field of a kind no check above foresaw: still one line, naming the file
        raise IRBFError(f"{path}: not a readable session ({type(exc).__name__}: {exc})") from None
    return str(mesh), obj, doc, pending


def session_mesh(path, named, sha256=None):
    """The mesh a session at ``path`` names (``named``: absolute, or relative to the session's
    folder), read: ``(mesh_path, PoseObject)``. When that file is gone, a file of the same
    name beside the session whose content hash is the saved one (a project folder moved or
    shared with its mesh) stands in. IRBFError naming the session when neither reads."""
    from irbf_core import load_object

    mesh = Path(named)
    if not mesh.is_absolute():
        mesh = Path(path).parent / mesh
    beside = Path(path).parent / mesh.name
    if not mesh.exists() and sha256 and beside.is_file():
        try:
            obj = load_object(beside)
        except IRBFError:
            obj = None
        if obj is not None and mesh_hash(obj.points, obj.faces) == sha256:
            log.info("%s: its mesh %s is gone; using %s beside it (the same content)", path, mesh, beside)
            return beside, obj
    try:
        return mesh, load_object(mesh)
    except IRBFError as exc:
        raise IRBFError(f"{path}: its mesh {exc}") from None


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
