"""The editor's document and every command on it, with no GUI import.

The Polyscope view calls these methods for what the mouse and keyboard do; tests call the same
methods. Commands that change the document push an undo snapshot first; a gizmo drag pushes
one snapshot when it starts (``begin_drag``), not one per frame.
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from irbf_core import Deformer, Handle, IRBFError, IRBFParams, load_mesh, save_mesh
from irbf_core.mesh_io import atomic_write

log = logging.getLogger("irbf_editor")

SESSION_VERSION = 1
#: Iterations per frame: measured on the armadillo (docs/editor.md), 10 warm-started
#: iterations keep a drag converged and cost about 2.5 ms.
ITERATIONS_PER_FRAME = 10
#: After the last change the solver keeps iterating for this many frames, then idles.
SETTLE_FRAMES = 30
#: Seconds between autosaves of a changed session.
AUTOSAVE_SECONDS = 30.0


@dataclass
class EditorHandle:
    """A handle as the editor keeps it: rest vertices, the gizmo's rest frame, its transform."""

    vertices: np.ndarray
    center: np.ndarray                      # rest position of the gizmo (centroid)
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    anchor: bool = False
    name: str = ""

    def gizmo_matrix(self):
        """World matrix of the gizmo: the handle's transform applied to its rest frame."""
        G0 = np.eye(4)
        G0[:3, 3] = self.center
        return self.transform @ G0

    def set_from_gizmo(self, G):
        G0inv = np.eye(4)
        G0inv[:3, 3] = -self.center
        self.transform = np.asarray(G, dtype=np.float64) @ G0inv


def mesh_hash(V, F):
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(V, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(F, dtype=np.int64).tobytes())
    return h.hexdigest()


class EditorModel:
    """Document (mesh, handles, parameters, sphere transforms), history, and the solver.

    Parameters
    ----------
    params : IRBFParams or None
    cache : bool or path
        Passed to :class:`irbf_core.Deformer`.
    background : bool
        Precompute in a worker thread (the GUI); ``False`` computes synchronously (tests, CLI).
    """

    def __init__(self, params=None, cache=True, background=True):
        self.params = params or IRBFParams()
        self.cache = cache
        self.background = background
        self.iterations_per_frame = ITERATIONS_PER_FRAME
        self.mesh_path = None
        self.V = self.F = None
        self.deformer = None
        self.handles = []
        self.sphere_scales = None   # (nb, 3) per-axis scale of S_b (diagonal)
        self.selected_handle = -1
        self.selected_sphere = -1
        self.posed = None           # (n, 3) float32 displayed positions
        self.undo_stack, self.redo_stack = [], []
        self.status = ""
        self.error = ""
        self.stats = {"solve_ms": 0.0, "eval_ms": 0.0, "energy": 0.0, "constraint_error": 0.0}
        self.progress = None        # (fraction, stage) while precomputing
        self._job = None
        self._pending_scales = None
        self._settle = 0
        self._handles_changed = True
        self.version = 0            # bumps whenever what is drawn (besides positions) changes
        self.autosave_folder = None  # default: <cache>/autosave
        self.restore_offer = None   # path of an autosave the user may restore
        self._autosaved_version = 0
        self._autosaved_at = time.monotonic()

    # ------------------------------------------------------------------ mesh and precompute
    def open_mesh(self, path):
        """Open a mesh file; on a bad file the current scene stays and IRBFError says why.
        An autosaved session of this mesh is offered for restoring (``restore_offer``)."""
        V, F = load_mesh(path)
        self.autosave(force=True)  # the session being left
        self._set_mesh(V, F, str(path))
        self.undo_stack.clear()
        self.redo_stack.clear()
        self.status = f"opened {path}: {V.shape[0]} vertices"
        self._autosaved_version = self.version
        candidate = self.autosave_path()
        self.restore_offer = candidate if candidate is not None and candidate.exists() else None

    # ------------------------------------------------------------------ autosave
    def autosave_path(self):
        """Where this mesh's session is autosaved (one file per mesh content)."""
        if self.V is None:
            return None
        if self.autosave_folder is not None:
            folder = Path(self.autosave_folder)
        else:
            from irbf_core.cache import cache_dir

            folder = cache_dir() / "autosave"
        return folder / f"{mesh_hash(self.V, self.F)[:20]}.json"

    def autosave(self, force=False):
        """Write the session to :meth:`autosave_path` when it changed, at most every
        AUTOSAVE_SECONDS unless ``force`` (on exit, before opening another mesh). Never raises:
        a failed autosave is logged."""
        if self.V is None or not self.handles or self.version == self._autosaved_version:
            return None
        if not force and time.monotonic() - self._autosaved_at < AUTOSAVE_SECONDS:
            return None
        path = self.autosave_path()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, json.dumps(self.session_dict(), indent=1).encode())
        except (OSError, IRBFError) as exc:
            log.warning("autosave failed: %s", exc)
            return None
        self._autosaved_version = self.version
        self._autosaved_at = time.monotonic()
        return path

    def restore_autosave(self):
        """Open the offered autosaved session."""
        path, self.restore_offer = self.restore_offer, None
        if path is not None:
            self.load_session(path)
            self.status = f"restored the autosaved session ({path.name})"

    def discard_autosave(self):
        path, self.restore_offer = self.restore_offer, None
        if path is not None:
            try:
                path.unlink()
            except OSError:
                pass

    def _set_mesh(self, V, F, path):
        self.mesh_path = path
        self.V, self.F = V, F
        self.handles = []
        self.selected_handle = self.selected_sphere = -1
        self.posed = V.astype(np.float32)
        self.deformer = None
        self.sphere_scales = None
        self._rebuild()

    def _rebuild(self):
        """Start the precomputation for the current mesh and parameters; the old deformer keeps
        serving frames until the new one is ready."""
        V, F, params = self.V, self.F, copy.deepcopy(self.params)
        state = {"cancel": False}

        def report(fraction, stage):
            self.progress = (fraction, stage)
            return not state["cancel"]

        def work():
            try:
                d = Deformer(V, F, params, progress=report, cache=self.cache)
                state["result"] = d
            except Exception as exc:  # shown in the panel by poll()
                state["error"] = exc

        if self._job is not None:
            self._job["cancel"] = True
        self._job = state
        self.progress = (0.0, "starting")
        if self.background:
            state["thread"] = threading.Thread(target=work, daemon=True)
            state["thread"].start()
        else:
            work()
            self.poll()

    def busy(self):
        return self._job is not None

    def wait(self, timeout=None):
        """Block until the running precomputation finishes (tests and scripts)."""
        job = self._job
        if job is not None and "thread" in job:
            job["thread"].join(timeout)
        self.poll()

    def poll(self):
        """Install a finished precomputation (called every frame)."""
        job = self._job
        if job is None or ("thread" in job and job["thread"].is_alive()):
            return
        self._job = None
        self.progress = None
        if job.get("cancel"):
            return
        if "error" in job:
            exc = job["error"]
            self.error = str(exc) if isinstance(exc, IRBFError) else f"{type(exc).__name__}: {exc}"
            log.error("precomputation failed: %s", self.error)
            return
        d = job["result"]
        old = self.deformer
        self.deformer = d
        nb = len(d.spheres)
        if self.sphere_scales is None or self.sphere_scales.shape[0] != nb:
            self.sphere_scales = np.ones((nb, 3))
        self._apply_pending_scales()
        self._apply_sphere_scales()
        if old is not None and old.m == d.m and old.rank == d.rank:
            d.X = old.X.copy()  # keep the pose as a warm start
        self._handles_changed = True
        self._settle = SETTLE_FRAMES
        self.version += 1
        self.status = (f"ready: {d.params.distance} distance, {d.m} centres, {nb} spheres"
                       + (" (from cache)" if d.cache_hit else ""))
        log.info(self.status)

    # ------------------------------------------------------------------ history
    def _snapshot(self):
        return {"handles": copy.deepcopy(self.handles), "params": copy.deepcopy(self.params),
                "sphere_scales": None if self.sphere_scales is None else self.sphere_scales.copy(),
                "selected_handle": self.selected_handle}

    def _push_undo(self):
        self.undo_stack.append(self._snapshot())
        self.redo_stack.clear()
        if len(self.undo_stack) > 200:
            self.undo_stack.pop(0)

    def _restore(self, snap):
        precompute_changed = any(getattr(snap["params"], k) != getattr(self.params, k)
                                 for k in IRBFParams.PRECOMPUTE_KEYS)
        solve_changed = snap["params"] != self.params
        self.handles = copy.deepcopy(snap["handles"])
        self.params = copy.deepcopy(snap["params"])
        self.sphere_scales = None if snap["sphere_scales"] is None else snap["sphere_scales"].copy()
        self.selected_handle = min(snap["selected_handle"], len(self.handles) - 1)
        if precompute_changed:
            self._rebuild()
        elif solve_changed and self.deformer is not None:
            self.deformer.set_params(**{k: getattr(self.params, k) for k in _SOLVE_KEYS})
        self._apply_sphere_scales()
        if self.deformer is not None:
            # A jump, not a drag: start again from the handles (rotation seeding) instead of
            # warm-starting from a pose that no longer relates to them.
            self.deformer.reset_pose()
        self._changed()

    def undo(self):
        if not self.undo_stack:
            self.status = "nothing to undo"
            return False
        self.redo_stack.append(self._snapshot())
        self._restore(self.undo_stack.pop())
        self.status = "undone"
        return True

    def redo(self):
        if not self.redo_stack:
            self.status = "nothing to redo"
            return False
        self.undo_stack.append(self._snapshot())
        self._restore(self.redo_stack.pop())
        self.status = "redone"
        return True

    def _changed(self, topology=True):
        self._handles_changed = self._handles_changed or topology
        self._settle = SETTLE_FRAMES
        self.version += 1

    # ------------------------------------------------------------------ handles
    def add_handle(self, point, radius, anchor=False):
        """Add a handle of the vertices within ``radius`` of ``point`` (at least the nearest
        one); returns its index."""
        self._require_mesh()
        point = np.asarray(point, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(point)) or not np.isfinite(radius) or radius < 0:
            raise IRBFError("a handle needs a finite point and a non-negative radius")
        d = np.linalg.norm(self.V - point, axis=1)
        vertices = np.flatnonzero(d <= radius)
        if vertices.size == 0:
            vertices = np.array([int(np.argmin(d))])
        self._push_undo()
        posed_center = None
        if self.deformer is not None and self.posed is not None:
            posed_center = self.posed[vertices].astype(np.float64).mean(axis=0)
        h = EditorHandle(vertices=vertices, center=self.V[vertices].mean(axis=0), anchor=anchor,
                         name=f"handle {len(self.handles) + 1}")
        if posed_center is not None:
            # A handle added on a posed shape holds its vertices where they are now.
            h.transform[:3, 3] = posed_center - h.center
        self.handles.append(h)
        self.selected_handle = len(self.handles) - 1
        self._changed()
        log.info("added %s: %d vertices%s", h.name, vertices.size, " (anchor)" if anchor else "")
        return self.selected_handle

    def delete_handle(self, k):
        self._check_handle(k)
        self._push_undo()
        self.handles.pop(k)
        self.selected_handle = min(self.selected_handle, len(self.handles) - 1)
        self._changed()

    def select_handle(self, k):
        if k != -1:
            self._check_handle(k)
        self.selected_handle = k
        self.version += 1

    def set_anchor(self, k, anchor=True):
        """An anchor stays where it is: its transform is frozen and its gizmo hidden."""
        self._check_handle(k)
        self._push_undo()
        self.handles[k].anchor = bool(anchor)
        self._changed(topology=False)

    def begin_drag(self):
        """Call once when a gizmo drag starts: one undo step per drag."""
        self._push_undo()
        log.info("drag started")

    def set_handle_transform(self, k, T, record=False):
        """Move handle k to the 4x4 transform T (user frame)."""
        self._check_handle(k)
        T = np.asarray(T, dtype=np.float64).reshape(4, 4)
        if not np.all(np.isfinite(T)) or abs(np.linalg.det(T[:3, :3])) < 1e-12:
            raise IRBFError("handle transform must be finite and invertible")
        if record:
            self._push_undo()
        self.handles[k].transform = T.copy()
        self._changed(topology=False)

    def set_handle_from_gizmo(self, k, G):
        self._check_handle(k)
        self.handles[k].set_from_gizmo(G)
        self._changed(topology=False)

    def reset_pose(self):
        """All handles back to the identity; the mesh to its rest shape."""
        self._push_undo()
        for h in self.handles:
            h.transform = np.eye(4)
        if self.deformer is not None:
            self.deformer.reset_pose()
        self.posed = None if self.V is None else self.V.astype(np.float32)
        self._changed(topology=False)

    def _check_handle(self, k):
        if not 0 <= k < len(self.handles):
            raise IRBFError(f"no handle {k} (there are {len(self.handles)})")

    def _require_mesh(self):
        if self.V is None:
            raise IRBFError("open a mesh first")

    # ------------------------------------------------------------------ parameters
    def set_param(self, name, value):
        """Change one IRBFParams field; precomputation parameters recompute in the background,
        the pose and handles are kept."""
        if not hasattr(self.params, name):
            raise IRBFError(f"unknown parameter '{name}'")
        if getattr(self.params, name) == value:
            return
        new = copy.deepcopy(self.params)
        setattr(new, name, value)
        new.check()
        self._push_undo()
        self.params = new
        if name in IRBFParams.PRECOMPUTE_KEYS:
            if self.V is not None:
                self._rebuild()
        elif self.deformer is not None:
            self.deformer.set_params(**{name: value})
        self._changed(topology=False)

    def set_distance(self, name):
        self.set_param("distance", name)

    def set_sphere_scale(self, b, scale):
        """Prescribed transform S_b = diag(scale) of sphere b: a number scales uniformly, three
        numbers per axis (local shape and volume control)."""
        if self.sphere_scales is None:
            raise IRBFError("no spheres yet (the precomputation is running)")
        if not 0 <= b < self.sphere_scales.shape[0]:
            raise IRBFError(f"no sphere {b} (there are {self.sphere_scales.shape[0]})")
        s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise IRBFError("sphere scales must be positive")
        self._push_undo()
        self.sphere_scales[b] = s
        self.selected_sphere = b
        self._apply_sphere_scales()
        self._changed(topology=False)

    def _apply_sphere_scales(self):
        if self.deformer is not None and self.sphere_scales is not None \
                and self.sphere_scales.shape[0] == len(self.deformer.spheres):
            S = np.zeros((self.sphere_scales.shape[0], 3, 3))
            S[:, [0, 1, 2], [0, 1, 2]] = self.sphere_scales
            self.deformer.set_sphere_transforms(S)

    # ------------------------------------------------------------------ the frame
    def step(self):
        """One frame of work: install finished precomputations, solve if anything moved.
        Returns True when the displayed positions changed."""
        self.poll()
        d = self.deformer
        if d is None or not self.handles:
            return False
        if self._settle <= 0:
            return False
        self._settle -= 1
        if self._handles_changed:
            d.set_handles([Handle(h.vertices, np.eye(4) if h.anchor else h.transform)
                           for h in self.handles])
            self._handles_changed = False
        else:
            d.set_handle_transforms([np.eye(4) if h.anchor else h.transform for h in self.handles])
        t = time.perf_counter()
        d.solve(self.iterations_per_frame)
        t1 = time.perf_counter()
        self.posed = d.display_vertices()
        t2 = time.perf_counter()
        self.stats["solve_ms"] = 1e3 * (t1 - t)
        self.stats["eval_ms"] = 1e3 * (t2 - t1)
        return True

    def update_stats(self):
        """Energy and constraint error of the current pose (not every frame: they cost)."""
        d = self.deformer
        if d is None or not self.handles or self.posed is None:
            return
        self.stats["energy"] = d.energy()
        diag = float(np.linalg.norm(np.ptp(self.V, axis=0)))
        worst = 0.0
        for h in self.handles:
            T = np.eye(4) if h.anchor else h.transform
            target = self.V[h.vertices] @ T[:3, :3].T + T[:3, 3]
            worst = max(worst, float(np.linalg.norm(self.posed[h.vertices] - target, axis=1).max()))
        self.stats["constraint_error"] = worst / diag

    def settle(self, frames=200):
        """Run frames until the solver idles (tests and scripts)."""
        for _ in range(frames):
            if not self.step() and self._settle <= 0:
                break

    # ------------------------------------------------------------------ files
    def posed_vertices(self):
        """The posed mesh in float64 (what is saved)."""
        if self.deformer is None or not self.handles:
            return None if self.V is None else self.V.copy()
        return self.deformer.vertices()

    def save_posed(self, path, overwrite_input=False):
        """Write the posed mesh (format by extension), atomically; never over the input mesh
        unless asked."""
        self._require_mesh()
        path = Path(path)
        if self.mesh_path and path.resolve() == Path(self.mesh_path).resolve() and not overwrite_input:
            raise IRBFError(f"{path}: is the input mesh; save under another name")
        save_mesh(path, self.posed_vertices(), self.F)
        self.status = f"saved {path}"

    def session_dict(self):
        self._require_mesh()
        S = [] if self.sphere_scales is None else [
            {"index": int(b), "scale": self.sphere_scales[b].tolist()}
            for b in np.flatnonzero(np.any(self.sphere_scales != 1.0, axis=1))]
        return {"version": SESSION_VERSION, "mesh": str(Path(self.mesh_path).resolve())
                if self.mesh_path else None,
                "mesh_sha256": mesh_hash(self.V, self.F), "params": self.params.to_dict(),
                "handles": [{"name": h.name, "vertices": h.vertices.tolist(),
                             "center": h.center.tolist(), "transform": h.transform.tolist(),
                             "anchor": h.anchor} for h in self.handles],
                "sphere_scales": S}

    def save_session(self, path):
        atomic_write(path, json.dumps(self.session_dict(), indent=1).encode())
        self.status = f"saved session {path}"

    def load_session(self, path):
        """Open a session: its mesh (checked against the stored hash), parameters, handles and
        sphere scales. A bad file leaves the current scene as it was."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except FileNotFoundError:
            raise IRBFError(f"{path}: no such file") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise IRBFError(f"{path}: not a session file ({exc})") from None
        if not isinstance(doc, dict) or doc.get("version") != SESSION_VERSION:
            raise IRBFError(f"{path}: not an irbf-editor session (version {SESSION_VERSION})")
        mesh = Path(doc.get("mesh") or "")
        if not mesh.is_absolute():
            mesh = path.parent / mesh
        V, F = load_mesh(mesh)
        if doc.get("mesh_sha256") and doc["mesh_sha256"] != mesh_hash(V, F):
            raise IRBFError(f"{mesh}: changed since the session was saved (content hash differs)")
        params = IRBFParams.from_dict(doc.get("params", {}))
        handles = []
        for k, item in enumerate(doc.get("handles", [])):
            vertices = np.asarray(item["vertices"], dtype=np.int64)
            if vertices.size == 0 or vertices.min() < 0 or vertices.max() >= V.shape[0]:
                raise IRBFError(f"{path}: handle {k} has vertex indices out of range")
            handles.append(EditorHandle(vertices=vertices,
                                        center=np.asarray(item.get("center", V[vertices].mean(0)),
                                                          dtype=np.float64),
                                        transform=np.asarray(item["transform"], dtype=np.float64),
                                        anchor=bool(item.get("anchor", False)),
                                        name=str(item.get("name", f"handle {k + 1}"))))
        self.params = params
        self._set_mesh(V, F, str(mesh))
        self.handles = handles
        self._pending_scales = doc.get("sphere_scales", [])
        self.undo_stack.clear()
        self.redo_stack.clear()
        if not self.background:
            self._apply_pending_scales()
        self._changed()
        self.status = f"opened session {path}"

    def _apply_pending_scales(self):
        pending = getattr(self, "_pending_scales", None)
        if pending and self.sphere_scales is not None:
            for item in pending:
                b = int(item["index"])
                if 0 <= b < self.sphere_scales.shape[0]:
                    self.sphere_scales[b] = item["scale"]
            self._apply_sphere_scales()
            self._pending_scales = None


_SOLVE_KEYS = ("h", "rim_weight", "lam", "kernel", "rank_tol", "weight_power", "constraint_weight",
               "constraint_mode", "iterations")
