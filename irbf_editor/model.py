"""The editor's document and every command on it, with no GUI import.

The Polyscope view calls these methods for what the mouse and keyboard do; tests call the same
methods. Commands that change the document record an undo step first; a drag (gizmo, transform
field, timeline scrub) records one step when it starts (``begin_drag``), not one per frame.
The model composes: the document (:mod:`.document`), its history (:mod:`.history`), session
files (:mod:`.session`) and the background precomputation (:mod:`.worker`).
"""
from __future__ import annotations

import logging
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from irbf_core import (DISTANCE_LABELS, DISTANCE_METHODS, CloudGraph, Handle, IRBFError, IRBFParams,
                       attachment_tracker, is_cached, neighbour_edges,
                       SurfaceGraph, VertexStretch, bake, default_region_radius, detect_symmetry,
                       frame_path, geodesic_disc, grow_region, is_sequence_pattern, mirror_map, mirror_plane,
                       mirror_region, nudge, part_at, reflect_transform, save_pose_json,
                       shrink_region, transform_fields, transform_from_fields, write_glb,
                       plural, single_threaded, stale_frames, write_sequence)

from . import poses, saving, session, timeline
from .document import Document, EditorHandle, documents_equal, mesh_hash, precompute_key
from .frametimes import FrameTimes
from .history import History
from .settings import DisplaySettings
from .worker import Precomputer, Warmer

log = logging.getLogger("irbf_editor")

__all__ = ["EditorModel", "EditorHandle", "Document", "documents_equal", "mesh_hash"]

#: Iterations per frame: measured on the armadillo (README), 10 warm-started iterations keep a
#: drag converged.
ITERATIONS_PER_FRAME = 10
#: After the last change the solver keeps iterating for this many frames, then idles.
SETTLE_FRAMES = 30
#: Seconds between autosaves of a changed session.
AUTOSAVE_SECONDS = 30.0
#: Memory that Deformers of warmed methods may take when loaded ahead of a switch (about 1.5 kB
#: per vertex each with 150 centres: 65 MB on the armadillo).
PRELOAD_BYTES = 1_000_000_000
#: Parameters that only change the solve: every one but IRBFParams.PRECOMPUTE_KEYS, so a new
#: parameter needs no second list here.
SOLVE_KEYS = tuple(f.name for f in fields(IRBFParams) if f.name not in IRBFParams.PRECOMPUTE_KEYS)


class EditorModel:
    """Document (mesh, handles, parameters, sphere transforms, ...), history, and the solver.

    Parameters
    ----------
    params : IRBFParams or None
    cache : bool or path
        Passed to :class:`irbf_core.Deformer`.
    background : bool
        Precompute in a worker thread (the GUI); ``False`` computes synchronously (tests, CLI).
    warm_others : bool or None
        Precompute the other distance methods into the cache in a low-priority process
        (default: when ``background`` and ``cache``).
    clock : callable
        Seconds, monotonic: playback and step-time statistics (tests pass their own).
    """

    def __init__(self, params=None, cache=True, background=True, warm_others=None,
                 clock=time.monotonic):
        self.doc = Document(params=(params or IRBFParams()).check())
        self.history = History()
        self._unlabelled_step = False  # the newest undo step waits for its command's words
        self.cache = cache
        self.background = background
        self.precomputer = Precomputer(background)
        self.warmer = Warmer(cache, enabled=(background if warm_others is None else warm_others))
        self.display = DisplaySettings()
        self.iterations_per_frame = ITERATIONS_PER_FRAME
        self.mesh_path = None
        self.V = self.F = None
        self.object = None          # the PoseObject (mesh, cloud or tetrahedra) being posed
        self.attached = []          # PoseObjects that ride along (the document lists their paths)
        self.attached_posed = []    # (k, 3) float32 positions of each, under the current pose
        self._attach_trackers = None  # (deformer, [tracker per attached object])
        self.deformer = None
        self._deformer_key = None   # precompute key of the installed deformer
        self._target_key = None     # the key the document asks for
        self._deformers = {}        # key -> Deformer kept in memory (instant switches)
        self._not_cached = set()    # warmed keys whose cache entry is missing: not preloaded
        self.selected_sphere = -1
        self.posed = None           # (n, 3) float32 displayed positions
        self.pose_version = 0       # bumps whenever ``posed`` changes
        self.distortion = None      # (n,) per-vertex edge stretch when shown
        self._stretch = None        # VertexStretch of the mesh
        self.status = ""
        self.error = ""
        self.clock = clock
        self._reset_stats()
        self._pending_scales = None
        self._settle = 0
        self._handles_changed = True
        self.version = 0            # bumps whenever what is drawn (besides positions) changes
        self.autosave_folder = None  # default: <cache>/autosave
        self.restore_offer = None   # path of an autosave the user may restore
        self._autosaved_version = 0
        self._autosaved_at = time.monotonic()
        self._graph = None          # SurfaceGraph of the mesh (regions)
        self._mirror = None         # (plane bytes, vertex mirror map)
        self._stroke = None         # the brush stroke under way: "region" or "density"
        self.playing = False
        self._play_clock = None
        self.compare = None         # the comparison: {"method", "deformer", "topology", "frames"}
        self.compare_posed = None   # (n, 3) float32 positions under the compared method
        self.compare_version = 0    # bumps when compare_posed changes
        self.save_folder = saving.default_save_folder()
        self.pending_save = None    # a save over an existing file, waiting for confirmation
        self.save_log = []          # SaveRecord of every save

    # ------------------------------------------------------------------ document fields
    @property
    def handles(self):
        return self.doc.handles

    @property
    def params(self):
        return self.doc.params

    @property
    def sphere_scales(self):
        return self.doc.sphere_scales

    @property
    def selected_handle(self):
        return self.doc.selected_handle

    @property
    def undo_stack(self):
        return self.history.undo_stack

    @property
    def redo_stack(self):
        return self.history.redo_stack

    @property
    def progress(self):
        """(fraction, stage) of the running precomputation of the method in use, or None."""
        job = self.precomputer.running("main")
        return None if job is None else job.progress

    def diagonal(self):
        """Bounding-box diagonal of the rest mesh (1 without a mesh)."""
        return float(np.linalg.norm(np.ptp(self.V, axis=0))) if self.V is not None else 1.0

    def _record(self, label=None):
        """Undo step: the document as it is before the command that follows, named ``label``
        or by what that command says next."""
        self.history.record(self.doc)
        self._unlabelled_step = label is None
        if label is not None:
            self.history.label_last(label)

    def _changed(self, topology=True):
        """The document changed: solve again (refactor when ``topology``), redraw."""
        self._handles_changed = self._handles_changed or topology
        if self.compare is not None:
            self.compare["topology"] = self.compare.get("topology", False) or topology
            self.compare["settle"] = SETTLE_FRAMES
        self._settle = SETTLE_FRAMES
        self.version += 1

    def _say(self, text):
        """Every command ends by saying what it did (the panel's status line, and the log)."""
        self.status = text
        self.error = ""
        log.info("%s", text)
        if self._unlabelled_step:
            self.history.label_last(text)
            self._unlabelled_step = False

    def note(self, text):
        """Put a hint on the status line."""
        self._say(str(text))

    def report_error(self, text):
        """Show an error in the panel (a refused command, an exception inside a frame)."""
        self.error = str(text).splitlines()[0] if str(text) else "error"
        log.warning("%s", self.error)

    def dismiss_error(self):
        self.error = ""

    # ------------------------------------------------------------------ mesh and precompute
    def open_mesh(self, path):
        """Open a mesh, a point cloud or a tetrahedral mesh (:func:`irbf_core.objects.load_object`);
        on a bad file the current scene stays and IRBFError says why. An autosaved session of
        this object is offered for restoring (``restore_offer``)."""
        from irbf_core import load_object

        obj = load_object(path)
        self.autosave(force=True)  # the session being left
        self.doc = Document(params=self.doc.params)
        self.attached = []
        self._set_mesh(obj.points, obj.faces, str(path), obj)
        self.history.clear()
        self._say(f"opened {path}: {obj.describe()}")
        self._autosaved_version = self.version
        candidate = self.autosave_path()
        self.restore_offer = candidate if candidate is not None and candidate.exists() else None

    def _set_mesh(self, V, F, path, obj=None):
        from irbf_core import PoseObject

        self._reset_stats()  # the last mesh's step times, energy and error are not this one's
        self.mesh_path = path
        self.V, self.F = V, F
        self.object = obj if obj is not None else PoseObject("mesh", V, F, path=str(path))
        self._attach_trackers = None
        self.attached_posed = [a.points.astype(np.float32) for a in self.attached]
        self.selected_sphere = -1
        self.posed = V.astype(np.float32)
        self.pose_version += 1
        self.distortion = None
        self._stretch = None
        self.precomputer.cancel()
        self.warmer.forget()
        self._not_cached = set()
        self.deformer = None
        self._deformer_key = self._target_key = None
        self._deformers = {}
        self._graph = None
        self._mirror = None
        self._stroke = None
        self.playing = False
        self.compare = None
        self.compare_posed = None
        self.display = self.display.changed(compare_method=None)
        self._rebuild()

    def _current_key(self):
        return precompute_key(self.doc.params, self.doc.density)

    def _density_for(self, params):
        return self.doc.density if params.sampling == "adaptive" else None

    def _rebuild(self):
        """Get a Deformer for the current mesh and precomputation parameters: from memory at
        once, else in the background (the old one keeps serving frames until then)."""
        if self.V is None:
            return
        key = self._current_key()
        self._target_key = key
        self.warmer.cancel_pending()  # a precomputation parameter changed: the queue is stale
        if key in self._deformers:
            self.precomputer.cancel("main")
            self._install(self._deformers[key], key)
            return
        preload = self.precomputer.running("preload")
        if preload is not None and preload.key == key:
            return  # already loading in the thread: poll installs it
        self.precomputer.cancel("preload")
        params = replace(self.doc.params)
        self.precomputer.start("main", key, self.V, self.F, params, self._density_for(params),
                               self.cache, support=self.object.support)
        if not self.background:
            self.poll()

    def _sync_deformer(self):
        """Rebuild when the document asks for another precomputation than the one in use."""
        if self.V is not None and self._current_key() != self._target_key:
            self._rebuild()

    def busy(self):
        """Whether the document waits for a precomputation (of the method asked for)."""
        if self.precomputer.running("main") is not None:
            return True
        preload = self.precomputer.running("preload")
        return preload is not None and preload.key == self._target_key != self._deformer_key

    def background_work(self):
        """Whether a precomputation runs in this process's background thread (the view then
        gives it part of each frame)."""
        return self.precomputer.any_running(tags=("main", "compare")) or self.busy()

    def wait(self, timeout=None):
        """Block until the running precomputations finish (tests and scripts)."""
        self.precomputer.wait(timeout)
        self.poll()

    def poll(self):
        """Install finished precomputations (called every frame)."""
        for job in self.precomputer.finished():
            if job.cancelled:
                continue
            if job.error:
                if job.tag == "preload" and job.key != self._target_key:
                    # nobody asked for it yet: a switch computes it again and shows any error
                    log.warning("loading a warmed method failed: %s", job.error)
                    self._not_cached.add(job.key)
                    continue
                self.error = job.error
                log.error("precomputation failed: %s", job.error)
                continue
            d = job.result()
            if d is None:
                continue
            self._keep(job.key, d)
            if job.tag in ("main", "preload") and job.key == self._target_key:
                self._install(d, job.key)
            elif job.tag == "compare" and self.compare is not None and job.key == self._compare_key():
                self._attach_compare(d)
        self._preload_warmed()

    def _preload_warmed(self):
        """Load a method the warming process has put in the cache into memory while the thread
        is idle, so that a switch to it installs at once (a load takes about a second on the
        armadillo: the cache entry and the basis). One at a time, within PRELOAD_BYTES."""
        solving = bool(self.doc.handles) and self._settle > 0
        if not self.background or self.deformer is None or self.precomputer.any_running() \
                or solving or self.playing:  # never beside a drag or playback
            return
        if self._preload_bytes() * (len(self._deformers) + 1) > PRELOAD_BYTES:
            return
        for name in DISTANCE_METHODS:
            params = replace(self.doc.params, distance=name)
            key = precompute_key(params, self.doc.density)
            if key in self._deformers or key == self._deformer_key or \
                    self.warmer.status(key) != "ready" or key in self._not_cached:
                continue
            if not is_cached(self.V, self.F, params, self._density_for(params), self.cache,
                             self.object.support):
                # warmed but not stored (a cache that cannot be written): loading would
                # compute it all in this process, beside the window
                self._not_cached.add(key)
                continue
            self.precomputer.start("preload", key, self.V, self.F, params,
                                   self._density_for(params), self.cache,
                                   support=self.object.support)
            return

    def _preload_bytes(self):
        """Bytes of the arrays that grow with the mesh in the installed Deformer."""
        d = self.deformer
        proxy = d.pre.proxy
        arrays = [d.pre.Vn, d.pre.D_vertices, getattr(d.basis, "display_T", None),
                  getattr(d.basis, "proxy_T", None), None if proxy is None else proxy.nearest,
                  None if proxy is None else proxy.offsets]
        codes = getattr(d.basis, "display_codes", None)
        return sum(a.nbytes for a in arrays if a is not None) + (codes.nbytes if codes is not None else 0)

    def _keep(self, key, d):
        """Keep a Deformer in memory; drop those of other precomputation settings."""
        self._deformers = {k: v for k, v in self._deformers.items() if k[1:] == key[1:]}
        self._deformers[key] = d

    def _install(self, d, key):
        old = self.deformer
        self.deformer = d
        self._deformer_key = key
        nb = len(d.spheres)
        note = ""
        if self.doc.sphere_scales is None or self.doc.sphere_scales.shape[0] != nb:
            if self.doc.sphere_scales is not None and np.any(self.doc.sphere_scales != 1.0):
                note = "; the sphere scales were reset: the spheres changed (undo brings them back)"
            self.doc.sphere_scales = np.ones((nb, 3))
        note += self._apply_pending_scales()
        self._apply_sphere_scales()
        if old is not None and old is not d:
            d.adopt_pose(old)  # the next solve lands on the pose at once
        if d.params != self.doc.params:
            d.set_params(**{k: getattr(self.doc.params, k) for k in SOLVE_KEYS})
        self._handles_changed = True
        self._settle = SETTLE_FRAMES
        self.version += 1
        self._say(f"ready: {DISTANCE_LABELS.get(d.params.distance, d.params.distance)} distance, "
                  f"{d.m} centres, {nb} spheres" + (" (from cache)" if d.cache_hit else "") + note)
        if self.compare is not None and self.compare["method"] == d.params.distance and old is not None:
            # Switched to the method shown beside: show the one left instead.
            self.display = self.display.changed(compare_method=old.params.distance)
            self.compare = {"method": old.params.distance, "deformer": None}
            self._attach_compare(old)
        self._schedule_warm()

    def _schedule_warm(self):
        """Queue the other distance methods (same settings) for the warming process."""
        if self.V is None or not self.warmer.enabled:
            return
        for name in DISTANCE_METHODS:
            params = replace(self.doc.params, distance=name)
            key = precompute_key(params, self.doc.density)
            if key == self._deformer_key or key in self._deformers:
                continue
            self.warmer.schedule(key, self.V, self.F, params, self._density_for(params),
                                 support=self.object.support)

    def method_status(self, name):
        """How far distance method ``name`` is: 'in use', 'loading', 'ready' (in memory or in
        the cache), 'computing', 'queued', 'failed: ...' or ''."""
        key = precompute_key(replace(self.doc.params, distance=name), self.doc.density)
        if key == self._deformer_key and key == self._target_key:
            return "in use"
        for tag in ("main", "preload"):
            job = self.precomputer.running(tag)
            if job is not None and job.key == key:
                return "loading"
        if key in self._deformers:
            return "ready"
        return self.warmer.status(key)

    def shutdown(self):
        """Stop background work (the editor is closing)."""
        self.precomputer.shutdown()
        self.warmer.shutdown()

    # ------------------------------------------------------------------ autosave
    def autosave_path(self):
        """Where this mesh's session is autosaved (one file per mesh content)."""
        if self.V is None:
            return None
        return session.autosave_path(self.V, self.F, self.autosave_folder)

    def autosave(self, force=False):
        """Write the session to :meth:`autosave_path` when it changed, at most every
        AUTOSAVE_SECONDS unless ``force`` (on exit, before opening another mesh). Never raises:
        a failed autosave is logged."""
        if self.V is None or not self.doc.handles or self.version == self._autosaved_version:
            return None
        if not force and time.monotonic() - self._autosaved_at < AUTOSAVE_SECONDS:
            return None
        path = self.autosave_path()
        if not session.write_autosave(path, self.doc, self.mesh_path, self.V, self.F):
            return None
        self._autosaved_version = self.version
        self._autosaved_at = time.monotonic()
        return path

    def restore_autosave(self):
        """Open the offered autosaved session."""
        path, self.restore_offer = self.restore_offer, None
        if path is not None:
            self.load_session(path)
            self._say(f"restored the autosaved session ({path.name})")

    def discard_autosave(self):
        path, self.restore_offer = self.restore_offer, None
        if path is not None:
            session.discard_autosave(path)
            self._say("discarded the autosaved session")

    # ------------------------------------------------------------------ history
    def _restore(self, doc):
        """Make ``doc`` the document (undo, redo): precompute if it needs other settings, set
        the solve parameters and sphere scales, and start the solve from its handles."""
        solve_changed = doc.params != self.doc.params
        self.doc = doc
        self.doc.selected_handle = min(self.doc.selected_handle, len(self.doc.handles) - 1)
        if [a.path for a in self.attached] != self.doc.attachments:
            self._load_attached()
        self._sync_deformer()
        if solve_changed and self.deformer is not None:
            self.deformer.set_params(**{k: getattr(self.doc.params, k) for k in SOLVE_KEYS})
        self._apply_sphere_scales()
        if self.deformer is not None:
            # A jump, not a drag: start again from the handles (rotation seeding) instead of
            # warm-starting from a pose that no longer relates to them.
            self.deformer.reset_pose()
        self._changed()

    def undo(self):
        doc, label = self.history.undo(self.doc)
        if doc is None:
            self._say("nothing to undo")
            return False
        self._restore(doc)
        self._say(f"undone: {label}" if label else "undone")
        return True

    def redo(self):
        doc, label = self.history.redo(self.doc)
        if doc is None:
            self._say("nothing to redo")
            return False
        self._restore(doc)
        self._say(f"redone: {label}" if label else "redone")
        return True

    # ------------------------------------------------------------------ handles
    def _new_handle(self, vertices, anchor=False, name=None):
        """An EditorHandle of ``vertices`` that holds them where they are now (on a posed
        shape: translated to their current centroid)."""
        vertices = np.unique(np.asarray(vertices, dtype=np.int64))
        uid = self.doc.next_uid
        self.doc.next_uid += 1
        h = EditorHandle(vertices=vertices, center=self.V[vertices].mean(axis=0), anchor=anchor,
                         name=name or f"handle {uid}", uid=uid)
        if self.deformer is not None and self.posed is not None and self.doc.handles:
            shift = self.posed[vertices].astype(np.float64).mean(axis=0) - h.center
            if np.linalg.norm(shift) > 1e-6 * self.diagonal():  # float32 display noise at rest
                h.transform[:3, 3] = shift
        return h

    def _append_handle(self, h, what="", left_out=0, region="region"):
        """Add handle ``h`` and select it; the status names ``what`` it took and how many
        vertices of its ``region`` were ``left_out`` to other handles."""
        self.doc.handles.append(h)
        self.doc.selected_handle = len(self.doc.handles) - 1
        self._changed()
        note = f" ({left_out} of the {region}'s in other handles, left to those)" if left_out else ""
        self._say(f"added {h.name}: {what}{h.vertices.size} vertices" + (" (anchor)" if h.anchor else "")
                  + note)
        return self.doc.selected_handle

    def add_handle(self, point, radius, anchor=False):
        """Add a handle of the vertices within Euclidean ``radius`` of ``point`` (at least the
        nearest one); returns its index."""
        self._require_mesh()
        point = np.asarray(point, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(point)) or not np.isfinite(radius) or radius < 0:
            raise IRBFError("a handle needs a finite point and a non-negative radius")
        d = np.linalg.norm(self.V - point, axis=1)
        vertices = np.flatnonzero(d <= radius)
        if vertices.size == 0:
            vertices = np.array([int(np.argmin(d))])
        self._record()
        return self._append_handle(self._new_handle(vertices, anchor))

    def add_handle_vertices(self, vertices, anchor=False, name=None):
        """Add a handle of the given vertex ids; returns its index."""
        self._require_mesh()
        vertices = self._check_vertices(vertices)
        self._record()
        return self._append_handle(self._new_handle(vertices, anchor, name))

    def set_handle_vertices(self, k, vertices):
        """Give handle k another region (its transform is kept, its pivot moves to the new
        region's centroid)."""
        self._check_handle(k)
        vertices = self._check_vertices(vertices)
        self._record()
        self._set_region(k, vertices)
        self._say(f"{self.doc.handles[k].name}: {vertices.size} vertices")

    def _set_region(self, k, vertices):
        h = self.doc.handles[k]
        h.vertices = np.unique(np.asarray(vertices, dtype=np.int64))
        h.center = self.V[h.vertices].mean(axis=0)
        self._changed()

    def _check_vertices(self, vertices):
        vertices = np.unique(np.asarray(vertices, dtype=np.int64).reshape(-1))
        if vertices.size == 0:
            raise IRBFError("a handle needs at least one vertex")
        if vertices.min() < 0 or vertices.max() >= self.V.shape[0]:
            raise IRBFError(f"vertex ids out of range (the mesh has {self.V.shape[0]} vertices)")
        return vertices

    def delete_handle(self, k):
        self._check_handle(k)
        self._record()
        h = self.doc.handles.pop(k)
        for other in self.doc.handles:
            if other.mirror == h.uid:
                other.mirror = None
        for key in self.doc.keys:
            key.transforms.pop(h.uid, None)
        self.doc.selected_handle = min(self.doc.selected_handle, len(self.doc.handles) - 1)
        self._changed()
        self._say(f"deleted {h.name}")

    def select_handle(self, k):
        if k != -1:
            self._check_handle(k)
        self.doc.selected_handle = k
        self.version += 1
        self._say("no handle selected" if k == -1 else f"selected {self.doc.handles[k].name}")

    def select_sphere(self, b):
        """Select sphere ``b`` (-1: none) for its scale controls."""
        if b != -1:
            nb = 0 if self.doc.sphere_scales is None else self.doc.sphere_scales.shape[0]
            if not 0 <= b < nb:
                raise IRBFError(f"no sphere {b} (there are {nb})")
        self.selected_sphere = int(b)
        self.version += 1
        self._say("no sphere selected" if b == -1 else f"selected sphere {b}")

    def set_anchor(self, k, anchor=True):
        """An anchor stays where it is: its transform is frozen and its gizmo hidden."""
        self._check_handle(k)
        self._record()
        self.doc.handles[k].anchor = bool(anchor)
        partner = self._partner(k)
        if partner >= 0:
            self.doc.handles[partner].anchor = bool(anchor)
        self._changed(topology=False)
        self._say(f"{self.doc.handles[k].name} is {'an anchor' if anchor else 'free'}")

    def begin_drag(self):
        """Call once when a drag starts (gizmo, transform field, timeline): one undo step."""
        self._record("a drag")
        log.info("drag started")

    def set_handle_transform(self, k, T, record=False):
        """Move handle k to the 4x4 transform T (user frame)."""
        self._check_handle(k)
        T = np.asarray(T, dtype=np.float64).reshape(4, 4)
        if not np.all(np.isfinite(T)) or abs(np.linalg.det(T[:3, :3])) < 1e-12 \
                or not np.allclose(T[3], [0, 0, 0, 1]):
            raise IRBFError("handle transform must be finite, affine and invertible")
        if record:
            self._record(f"{self.doc.handles[k].name} moved")
        self._move_handle(k, T)

    def _move_handle(self, k, T):
        h = self.doc.handles[k]
        h.transform = np.array(T, dtype=np.float64)
        partner = self._partner(k)
        if partner >= 0:
            self.doc.handles[partner].transform = reflect_transform(h.transform, self.doc.symmetry)
        self._changed(topology=False)

    def _partner(self, k):
        """Index of handle k's mirror partner when mirror posing is on, else -1."""
        h = self.doc.handles[k]
        if not self.doc.mirror_posing or self.doc.symmetry is None or h.mirror is None:
            return -1
        return self.doc.handle_index(h.mirror)

    def set_handle_from_gizmo(self, k, G):
        """The gizmo of handle k is at world matrix G (what a gizmo drag reports)."""
        self._check_handle(k)
        self.set_handle_transform(k, self.doc.handles[k].transform_from_gizmo(G))

    def reset_pose(self):
        """All handles back to the identity; the mesh to its rest shape."""
        self._record()
        for h in self.doc.handles:
            h.transform = np.eye(4)
        if self.deformer is not None:
            self.deformer.reset_pose()
        self.posed = None if self.V is None else self.V.astype(np.float32)
        self.pose_version += 1
        self._changed(topology=False)
        self._say("pose reset")

    def _check_handle(self, k):
        if not 0 <= k < len(self.doc.handles):
            raise IRBFError(f"no handle {k} (there are {len(self.doc.handles)})")

    def _require_mesh(self):
        if self.V is None:
            raise IRBFError("open a mesh first")

    # ------------------------------------------------------------------ parameters
    def set_param(self, name, value):
        """Change one IRBFParams field; precomputation parameters recompute in the background,
        the pose and handles are kept."""
        if name not in IRBFParams.__dataclass_fields__:
            raise IRBFError(f"unknown parameter '{name}'")
        if getattr(self.doc.params, name) == value:
            return
        if name == "sampling" and value == "adaptive" and self.doc.density is None:
            raise IRBFError("adaptive sampling follows a painted density: paint one first")
        new = replace(self.doc.params, **{name: value}).check()
        self._record()
        self.doc.params = new
        if name in IRBFParams.PRECOMPUTE_KEYS:
            self._sync_deformer()
        elif self.deformer is not None:
            self.deformer.set_params(**{name: value})
        self._changed(topology=False)
        if name not in IRBFParams.PRECOMPUTE_KEYS:
            self._say(f"{name} = {value}")
        elif self._deformer_key != self._target_key:
            self._say(f"{name} = {value}: computing in the background")
        # else: installed at once, and _install said so

    def set_distance(self, name):
        self.set_param("distance", name)

    def set_iterations_per_frame(self, n):
        n = int(n)
        if not 1 <= n <= 1000:
            raise IRBFError("iterations per frame must be between 1 and 1000")
        self.iterations_per_frame = n
        self._settle = SETTLE_FRAMES
        self._say(f"{n} iterations per frame")

    def set_sphere_scale(self, b, scale, record=True):
        """Prescribed transform S_b = diag(scale) of sphere b: a number scales uniformly, three
        numbers per axis (local shape and volume control). ``record=False``: part of a slider
        drag whose first change recorded the undo step."""
        if self.doc.sphere_scales is None:
            raise IRBFError("no spheres yet (the precomputation is running)")
        if not 0 <= b < self.doc.sphere_scales.shape[0]:
            raise IRBFError(f"no sphere {b} (there are {self.doc.sphere_scales.shape[0]})")
        s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise IRBFError("sphere scales must be positive")
        if record:
            self._record(f"sphere {b} scaled")
        self.doc.sphere_scales[b] = s
        self.selected_sphere = b
        self._apply_sphere_scales()
        self._changed(topology=False)
        self._say(f"sphere {b} scaled to {np.round(s, 3).tolist()}")

    def _sphere_matrices(self, nb):
        """(nb, 3, 3) prescribed sphere transforms of the document (identity without scales)."""
        S = np.tile(np.eye(3), (nb, 1, 1))
        scales = self.doc.sphere_scales
        if scales is not None and scales.shape[0] == nb:
            S[:, [0, 1, 2], [0, 1, 2]] = scales
        return S

    def _apply_sphere_scales(self):
        for d in self._solving_deformers():
            d.set_sphere_transforms(self._sphere_matrices(len(d.spheres)))

    def _solving_deformers(self):
        out = [] if self.deformer is None else [self.deformer]
        if self.compare is not None and self.compare.get("deformer") is not None:
            out.append(self.compare["deformer"])
        return out

    def _apply_pending_scales(self):
        pending = self._pending_scales
        if pending and self.doc.sphere_scales is not None:
            nb = self.doc.sphere_scales.shape[0]
            beyond = [int(item["index"]) for item in pending if int(item["index"]) >= nb]
            for item in pending:
                if int(item["index"]) < nb:
                    self.doc.sphere_scales[int(item["index"])] = item["scale"]
            self._pending_scales = None
            if beyond:  # saved with other spheres (other parameters, another version)
                return (f"; the session's scales of {plural(len(beyond), 'sphere')} past the last "
                        f"sphere were not applied")
        return ""

    # ------------------------------------------------------------------ display settings
    def set_display(self, **changes):
        """Change what the view shows or what the mouse does (see DisplaySettings)."""
        if changes.get("compare_method") is not None:
            if changes["compare_method"] not in DISTANCE_METHODS:
                raise IRBFError(f"unknown distance '{changes['compare_method']}'")
            if changes["compare_method"] == self.doc.params.distance:
                raise IRBFError("compare with another distance method than the one in use")
        new = self.display.changed(**changes)
        old, self.display = self.display, new
        self.version += 1
        if new.show_distortion and not old.show_distortion:
            self._update_distortion()
        if new.compare_method != old.compare_method:
            self._start_compare(new.compare_method)
        def said(value):
            if isinstance(value, (bool, type(None))):
                return {True: "on", False: "off", None: "none"}[value]
            return f"{value:.3g}" if isinstance(value, float) else value

        self._say(", ".join(f"{k.replace('_', ' ')}: {said(v)}" for k, v in changes.items()))

    def _precise_posed(self):
        """The displayed positions without the display's 16-bit rounding, for what measures
        the shape: edge stretch divides the rounding by edge lengths."""
        d = self.deformer
        if d is None or self.posed is None:
            return self.posed
        precise = d.display_vertices(precise=True)
        return precise if precise.shape == self.posed.shape else self.posed

    def _update_distortion(self):
        if self.V is None or self.posed is None:
            self.distortion = None
            return
        if self._stretch is None:
            edges = neighbour_edges(self.V) if self.is_cloud else None
            self._stretch = VertexStretch(self.V, self.F, edges=edges)
        self.distortion = self._stretch(self._precise_posed())


    # ------------------------------------------------------------------ regions
    def graph(self):
        """The surface graph of the mesh (built on first use)."""
        self._require_mesh()
        if self._graph is None:
            self._graph = CloudGraph(self.V) if self.is_cloud else SurfaceGraph(self.V, self.F)
        return self._graph

    @property
    def is_cloud(self):
        """Whether a point cloud is open (drawn as points, regions along its neighbour graph)."""
        return self.object is not None and self.object.kind == "cloud"

    def flat_plane(self):
        """``(normal, point)`` of the plane of a flat shape, or None."""
        from irbf_core import flat_plane

        return None if self.V is None or self.is_cloud else flat_plane(self.V)

    def region_radius(self, point=None):
        """Geodesic radius of a clicked handle: the display setting (a fraction of the
        diagonal) or the mesh's default at ``point``."""
        if self.display.region_radius is not None:
            return self.display.region_radius * self.diagonal()
        return default_region_radius(self.graph(), point)

    def _rest_point(self, point):
        """The rest position of the vertex nearest ``point`` on the shape as drawn (posed)."""
        P = self.posed if self.posed is not None else self.V
        return self.V[int(np.argmin(np.linalg.norm(P - np.asarray(point, dtype=np.float64), axis=1)))]

    def add_handle_at(self, point, radius=None, anchor=False):
        """Shift+click: a handle of the geodesic disc around ``point`` (on the shape as drawn);
        ``radius`` defaults to :meth:`region_radius`. Returns its index."""
        self._require_mesh()
        rest = self._rest_point(point)
        r = self.region_radius(rest) if radius is None else float(radius)
        vertices, left_out = self._outside_other_handles(geodesic_disc(self.graph(), rest, r))
        self._record()
        return self._append_handle(self._new_handle(vertices, anchor), left_out=left_out, region="patch")

    def add_part_handle(self, point, anchor=False):
        """A handle of the whole part (limb, tail, head) under ``point``: cut where it is
        narrowest for its size (:func:`irbf_core.part_at`)."""
        self._require_mesh()
        if self.is_cloud:
            raise IRBFError("a point cloud has no surface to cut a part from: Shift+click or "
                            "paint a region instead")
        vertices = part_at(self.graph(), self._rest_point(point))
        vertices, left_out = self._outside_other_handles(vertices)
        self._record()
        return self._append_handle(self._new_handle(vertices, anchor), "the part under the cursor, ",
                                   left_out=left_out, region="part")

    def _outside_other_handles(self, vertices):
        """``vertices`` without those another handle holds (a part taken over an anchor made
        two targets for its vertices, and the constraints fought: 1.4% of the diagonal off),
        and how many were left out; IRBFError when nothing is left."""
        free = np.setdiff1d(vertices, self._held_by_others())
        if free.size == 0:
            raise IRBFError("every vertex there belongs to a handle already: Alt+click selects it")
        return free, int(vertices.size - free.size)

    def _held_by_others(self, k=-1):
        """The vertices (j,) of every handle but handle ``k``."""
        others = [h.vertices for j, h in enumerate(self.doc.handles) if j != k]
        return np.concatenate(others) if others else np.zeros(0, np.int64)

    def grow_handle(self, k):
        """Handle k's region and its neighbours (one ring)."""
        self._check_handle(k)
        grown = grow_region(self.graph(), self.doc.handles[k].vertices)
        self._record()
        self._set_region(k, grown)
        self._say(f"{self.doc.handles[k].name} grown to {grown.size} vertices")

    def shrink_handle(self, k):
        """Handle k's region without its outer ring (refused when nothing would be left)."""
        self._check_handle(k)
        shrunk = shrink_region(self.graph(), self.doc.handles[k].vertices)
        if shrunk.size == 0:
            raise IRBFError(f"{self.doc.handles[k].name} is one ring thin: nothing would be left")
        self._record()
        self._set_region(k, shrunk)
        self._say(f"{self.doc.handles[k].name} shrunk to {shrunk.size} vertices")

    # ------------------------------------------------------------------ brushes
    def begin_stroke(self, kind=None):
        """Start a brush stroke ("region": paint the selected handle's region, a new handle if
        none is selected; "density": paint centre density). One undo step per stroke; the
        solve waits for the stroke's end."""
        self._require_mesh()
        kind = kind or ("density" if self.display.tool == "density" else "region")
        if kind not in ("region", "density"):
            raise IRBFError(f"unknown brush '{kind}'")
        self._record()
        self._stroke = kind
        self._stroke_new_handle = kind == "region" and self.doc.selected_handle < 0
        self._say(f"painting {kind}")

    def paint(self, point, erase=False):
        """One dab of the brush at ``point`` (on the shape as drawn), radius
        ``display.brush_radius`` of the diagonal: adds to (or, with ``erase``, removes from) the
        region, or sets the density to ``display.density_value`` (erase: back to 1)."""
        if self._stroke is None:
            raise IRBFError("begin a stroke first")
        rest = self._rest_point(point)
        disc = geodesic_disc(self.graph(), rest, self.display.brush_radius * self.diagonal())
        if self._stroke == "density":
            if self.doc.density is None:
                self.doc.density = np.ones(self.V.shape[0])
            self.doc.density[disc] = 1.0 if erase else self.display.density_value
            self.version += 1
            return
        k = -1 if self._stroke_new_handle else self.doc.selected_handle
        if not erase:  # other handles' vertices stay theirs: one target per vertex
            disc = np.setdiff1d(disc, self._held_by_others(k))
        if self._stroke_new_handle:
            if erase or disc.size == 0:
                return
            self._append_handle(self._new_handle(disc))
            self._stroke_new_handle = False
            return
        h = self.doc.handles[k]
        region = np.setdiff1d(h.vertices, disc) if erase else np.union1d(h.vertices, disc)
        h.vertices = region.astype(np.int64)
        self.version += 1

    def end_stroke(self):
        """Finish the stroke: the painted region takes effect (a handle painted away is
        deleted), or the density does (recomputed when sampling is adaptive)."""
        kind, self._stroke = self._stroke, None
        if kind is None:
            return
        if kind == "density":
            self._sync_deformer()
            self._changed(topology=False)
            self._say("density painted" + (": recomputing the centres" if self.busy() else
                                           " (use it: Recompute with painted density)"))
            return
        k = self.doc.selected_handle
        if k >= 0:
            h = self.doc.handles[k]
            if h.vertices.size == 0:
                self.doc.handles.pop(k)
                self.doc.selected_handle = len(self.doc.handles) - 1
                self._say(f"{h.name} painted away")
            else:
                self._set_region(k, h.vertices)
                self._say(f"{h.name}: {h.vertices.size} vertices")
        self._changed()

    def use_painted_density(self):
        """Recompute the centres by adaptive sampling of the painted density."""
        if self.doc.density is None:
            raise IRBFError("paint a density first (the density brush)")
        if self.doc.params.sampling == "adaptive":
            self._sync_deformer()
            self._say("centres follow the painted density")
            return
        self.set_param("sampling", "adaptive")

    def clear_density(self):
        if self.doc.density is None:
            self._say("no density painted")
            return
        self._record()
        self.doc.density = None
        if self.doc.params.sampling == "adaptive":
            self.doc.params = replace(self.doc.params, sampling="fps")
        self._sync_deformer()
        self._changed(topology=False)
        self._say("density cleared")

    # ------------------------------------------------------------------ symmetry
    def detect_symmetry(self):
        """Find the shape's mirror plane (principal planes refined by ICP) and use it."""
        self._require_mesh()
        p, error = detect_symmetry(*self.object.surface)
        self._record()
        self.doc.symmetry = p
        self._mirror = None
        self.version += 1
        self._say(f"mirror plane n = {np.round(p[:3], 3).tolist()}, d = {p[3]:.4g} "
                  f"(mirrored surface within {100 * error:.2f}% of the diagonal, rms)")
        return error

    def set_symmetry_plane(self, normal, offset):
        """Use the plane ``normal . x = offset`` as the mirror."""
        p = mirror_plane(normal, offset)
        self._record()
        self.doc.symmetry = p
        self._mirror = None
        self.version += 1
        self._say(f"mirror plane n = {np.round(p[:3], 3).tolist()}, d = {p[3]:.4g}")

    def set_mirror_posing(self, on=True):
        """With mirror posing on, moving a mirrored handle moves its partner by the reflected
        transform."""
        if on and self.doc.symmetry is None:
            raise IRBFError("set or detect a mirror plane first")
        self._record()
        self.doc.mirror_posing = bool(on)
        if on:  # partners take the reflection of the handle that has one
            for h in self.doc.handles:
                j = self.doc.handle_index(h.mirror) if h.mirror is not None else -1
                if j >= 0 and h.uid < self.doc.handles[j].uid:
                    self.doc.handles[j].transform = reflect_transform(h.transform, self.doc.symmetry)
        self._changed(topology=False)
        self._say("mirror posing " + ("on" if on else "off"))

    def mirror_map(self):
        """Vertex mirror map (n,) of the current plane (cached)."""
        if self.doc.symmetry is None:
            raise IRBFError("set or detect a mirror plane first")
        key = self.doc.symmetry.tobytes()
        if self._mirror is None or self._mirror[0] != key:
            self._mirror = (key, mirror_map(self.V, self.doc.symmetry)[0])
        return self._mirror[1]

    def mirror_handle(self, k):
        """Add the mirror image of handle k (its region mirrored, its transform reflected),
        linked to it for mirror posing. Returns the new handle's index."""
        self._check_handle(k)
        h = self.doc.handles[k]
        if h.mirror is not None and self.doc.handle_index(h.mirror) >= 0:
            raise IRBFError(f"{h.name} has a mirror already")
        vertices = mirror_region(h.vertices, self.mirror_map())
        if np.intersect1d(vertices, h.vertices).size > 0.5 * h.vertices.size:
            raise IRBFError(f"{h.name} lies on the mirror plane: its mirror image is itself")
        self._record()
        m = self._new_handle(vertices, h.anchor, name=f"{h.name} (mirror)")
        m.transform = reflect_transform(h.transform, self.doc.symmetry)
        m.mirror, h.mirror = h.uid, m.uid
        return self._append_handle(m)

    # ------------------------------------------------------------------ transform fields
    def handle_fields(self, k):
        """(translate (3,), rotate in degrees (3,), scale (3,)) of handle k about its pivot."""
        self._check_handle(k)
        h = self.doc.handles[k]
        return tuple(np.where(np.abs(v) < 5e-9, 0.0, v) for v in transform_fields(h.transform, h.center))

    def set_handle_fields(self, k, translate, rotate, scale, record=True):
        """Type the transform of handle k: translation of its pivot, Euler degrees (x, y, z of
        the world), scale along its axes."""
        self._check_handle(k)
        T = transform_from_fields(translate, rotate, scale, self.doc.handles[k].center)
        self.set_handle_transform(k, T, record=record)
        self._say(f"{self.doc.handles[k].name}: moved to typed values")

    def nudge_handle(self, k, kind, delta, space=None, record=True):
        """Drag a transform field of handle k by ``delta`` (3,): translate, rotate (degrees)
        or scale, along world or local axes (default: the gizmo's)."""
        self._check_handle(k)
        h = self.doc.handles[k]
        T = nudge(h.transform, h.center, kind, delta, space or self.display.gizmo_space)
        self.set_handle_transform(k, T, record=record)
        self._say(f"{h.name}: {kind} by {np.round(np.asarray(delta, float), 4).tolist()}")

    # ------------------------------------------------------------------ timeline
    def set_fps(self, fps):
        fps = float(fps)
        if not (np.isfinite(fps) and 1 <= fps <= 240):
            raise IRBFError("fps must be between 1 and 240")
        self._record()
        self.doc.fps = fps
        self.version += 1
        self._say(f"{fps:g} frames per second")

    def add_key(self, time=None):
        """Key the handles' transforms at ``time`` (default: the current time)."""
        t = self.doc.time if time is None else float(time)
        self._record()
        j = timeline.add_key(self.doc, t)
        self.doc.time = t
        self.version += 1
        self._say(f"key {j + 1} of {len(self.doc.keys)} at {t:.3f} s")
        return j

    def delete_key(self, index=None):
        """Delete key ``index`` (default: the one at the current time)."""
        j = timeline.key_index(self.doc, self.doc.time) if index is None else int(index)
        if j < 0:
            raise IRBFError("no key at the current time")
        if not 0 <= j < len(self.doc.keys):
            raise IRBFError(f"no key {j} (there are {len(self.doc.keys)})")
        self._record()
        key = timeline.delete_key(self.doc, j)
        self.version += 1
        self._say(f"deleted the key at {key.time:.3f} s")

    def set_time(self, t, record=True):
        """Go to time ``t`` (seconds): keyed handles take their interpolated transforms. A
        scrub records one undo step (``begin_drag``, then ``record=False``)."""
        t = float(t)
        if not np.isfinite(t) or t < 0:
            raise IRBFError("time must be finite and non-negative")
        if record:
            self._record()
        timeline.apply_time(self.doc, t)
        self._changed(topology=False)
        self._say(f"time {t:.3f} s")

    def step_frame(self, direction):
        self.set_time(max(0.0, self.doc.time + np.sign(direction) / self.doc.fps))

    def jump_key(self, direction):
        t = timeline.neighbour_key_time(self.doc, self.doc.time, direction)
        if t is None:
            self._say("no key " + ("after" if direction > 0 else "before") + " this time")
            return
        self.set_time(t)

    def play(self):
        """Play the keys from the current time (looping from the first key at the last)."""
        if len(self.doc.keys) < 2:
            raise IRBFError("key at least two poses to play")
        self._record()
        self.playing = True
        self._play_clock = self.clock()
        start, end = timeline.time_range(self.doc)
        if not start <= self.doc.time < end:
            timeline.apply_time(self.doc, start)
        self._say("playing")

    def stop(self):
        self.playing = False
        self._say(f"stopped at {self.doc.time:.3f} s")

    def toggle_play(self):
        self.stop() if self.playing else self.play()

    def advance(self, dt):
        """Playback moves on by ``dt`` seconds (the frame loop passes the wall-clock time)."""
        start, end = timeline.time_range(self.doc)
        t = self.doc.time + float(dt)
        if t > end:
            t = start + (t - start) % max(end - start, 1e-9)
        timeline.apply_time(self.doc, t)
        self._changed(topology=False)

    def _advance_playback(self):
        now = self.clock()
        dt, self._play_clock = now - (self._play_clock or now), now
        self.advance(min(dt, 0.25))  # a slow frame does not skip a whole motion

    # ------------------------------------------------------------------ pose library
    def store_pose(self, name):
        """Store the handles under ``name`` in the session's pose library."""
        self._record()
        name = poses.store_pose(self.doc, name)
        self.version += 1
        self._say(f"stored pose '{name}'")

    def apply_pose(self, name):
        """Give the handles the transforms of stored pose ``name`` (adding its missing handles)."""
        if name not in self.doc.poses:
            raise IRBFError(f"no pose named '{name}'")
        self._record()
        set_count, added = poses.apply_pose(self.doc, name)
        if self.deformer is not None:
            self.deformer.reset_pose()  # a jump: start again from the handles
        self._changed(topology=added > 0)
        self._say(f"applied pose '{name}': {set_count} handles set, {added} added")

    def delete_pose(self, name):
        if name not in self.doc.poses:
            raise IRBFError(f"no pose named '{name}'")
        self._record()
        poses.delete_pose(self.doc, name)
        self.version += 1
        self._say(f"deleted pose '{name}'")

    # ------------------------------------------------------------------ comparison
    def _compare_key(self):
        return precompute_key(replace(self.doc.params, distance=self.compare["method"]), self.doc.density)

    def _start_compare(self, method):
        """Show the pose under ``method`` too (None: stop)."""
        if method is None:
            self.compare = None
            self.compare_posed = None
            self.precomputer.cancel("compare")
            return
        self.compare = {"method": method, "deformer": None}
        key = self._compare_key()
        if key in self._deformers and self._deformers[key] is not self.deformer:
            self._attach_compare(self._deformers[key])
            return
        params = replace(self.doc.params, distance=method)
        self.precomputer.start("compare", key, self.V, self.F, params, self._density_for(params),
                               self.cache, support=self.object.support)
        if not self.background:
            self.poll()

    def _attach_compare(self, d):
        c = self.compare
        c["deformer"] = d
        c["topology"], c["frames"], c["settle"] = True, 0, SETTLE_FRAMES
        if self.deformer is not None and self.deformer.handles:
            d.adopt_pose(self.deformer)
        d.set_sphere_transforms(self._sphere_matrices(len(d.spheres)))
        if d.params != self.doc.params:
            d.set_params(**{k: getattr(self.doc.params, k) for k in SOLVE_KEYS})
        self.version += 1

    def _solve_compare(self, moved):
        """Solve the compared method every ``display.compare_every`` frames while it settles."""
        c = self.compare
        if c is None or c.get("deformer") is None or not self.doc.handles:
            return
        c["frames"] += 1
        if c["settle"] <= 0 or (c["frames"] % self.display.compare_every and not c["topology"]):
            return
        c["settle"] -= self.display.compare_every
        d = c["deformer"]
        if c["topology"]:
            d.set_handles(self._solver_handles())
            c["topology"] = False
        else:
            d.set_handle_transforms([h.transform for h in self.doc.handles])
        d.solve(self.iterations_per_frame)
        self.compare_posed = d.display_vertices()
        self.compare_version += 1

    # ------------------------------------------------------------------ the frame
    def _solver_handles(self):
        return [Handle(h.vertices, h.transform) for h in self.doc.handles]

    def step(self):
        """One frame of work: install finished precomputations, solve if anything moved.
        Returns True when the displayed positions changed."""
        self.poll()
        if self.playing:
            self._advance_playback()
        d = self.deformer
        if d is None or not self.doc.handles or self._settle <= 0 or self._stroke is not None:
            self._solve_compare(False)
            return False
        self._settle -= 1
        t = time.perf_counter()
        with single_threaded():  # the frame's thread limits, set once for solve and display
            if self._handles_changed:
                d.set_handles(self._solver_handles())
                self._handles_changed = False
            else:
                d.set_handle_transforms([h.transform for h in self.doc.handles])
            d.solve(self.iterations_per_frame)
            t1 = time.perf_counter()
            self.posed = d.display_vertices()
        self._pose_attached(d)
        self.pose_version += 1
        t2 = time.perf_counter()
        self.stats["solve_ms"] = 1e3 * (t1 - t)
        self.stats["eval_ms"] = 1e3 * (t2 - t1)
        self.stats["step_ms"] = 1e3 * (t2 - t)
        self.frame_times.record(self.stats["step_ms"])
        self.stats["worst_step_ms"] = self.frame_times.worst()
        if self.display.show_distortion:
            t3 = time.perf_counter()
            self._update_distortion()
            self.stats["distortion_ms"] = 1e3 * (time.perf_counter() - t3)
        self._solve_compare(True)
        return True

    def _reset_stats(self):
        """The Stats panel's numbers of no pose yet (a new mesh starts from these)."""
        self.stats = {"solve_ms": 0.0, "eval_ms": 0.0, "step_ms": 0.0, "worst_step_ms": 0.0,
                      "distortion_ms": 0.0, "energy": 0.0, "constraint_error": 0.0}
        self.frame_times = FrameTimes(clock=self.clock)

    def update_stats(self):
        """Energy and constraint error of the current pose (not every frame: they cost)."""
        d = self.deformer
        self.stats["worst_step_ms"] = self.frame_times.worst()
        if d is None or not self.doc.handles or self.posed is None:
            self.stats["energy"] = self.stats["constraint_error"] = 0.0
            return
        self.stats["energy"] = d.energy()
        posed = self._precise_posed()
        worst = 0.0
        for h in self.doc.handles:
            T = h.transform
            target = self.V[h.vertices] @ T[:3, :3].T + T[:3, 3]
            worst = max(worst, float(np.linalg.norm(posed[h.vertices] - target, axis=1).max()))
        self.stats["constraint_error"] = worst / self.diagonal()

    def settle(self, frames=200):
        """Run frames until the solver idles (tests and scripts)."""
        for _ in range(frames):
            if not self.step() and self._settle <= 0:
                break

    # ------------------------------------------------------------------ files
    def posed_vertices(self):
        """The posed mesh in float64 (what is saved)."""
        if self.deformer is None or not self.doc.handles:
            return None if self.V is None else self.V.copy()
        return self.deformer.vertices()

    def stem(self):
        """The mesh file's name without its extension (default save names start with it)."""
        return Path(self.mesh_path).stem if self.mesh_path else "mesh"

    def set_save_folder(self, folder):
        """Where saves go (relative names are in it); never inside the installed package."""
        self.save_folder = saving.check_save_folder(folder)
        self._say(f"saves go to {self.save_folder}")

    def _save(self, kind, path, write, confirmed=False):
        """Write now, or, over an existing file, keep the save pending until confirmed.
        Returns "saved" or "needs confirmation"."""
        if Path(path).exists() and not confirmed:
            self.pending_save = saving.PendingSave(kind, Path(path), write)
            self._say(f"{path} exists: overwrite it? (confirm or cancel)")
            return "needs confirmation"
        write()
        self.pending_save = None
        self.save_log.append(saving.record(kind, path))
        self._say(f"saved {kind}: {path}")  # the status line and the log, once
        return "saved"

    def confirm_save(self):
        """Overwrite the file of the pending save."""
        pending = self.pending_save
        if pending is None:
            raise IRBFError("no save is waiting for confirmation")
        return self._save(pending.kind, pending.path, pending.write, confirmed=True)

    def cancel_save(self):
        pending, self.pending_save = self.pending_save, None
        self._say("save cancelled" if pending is not None else "nothing to cancel")

    def _own_extension(self, obj):
        """The extension a posed object is saved with by default: a cloud's or a tetrahedral
        mesh's own format, OBJ for a mesh."""
        return Path(obj.path).suffix.lower() if obj.kind != "mesh" and obj.path else ".obj"

    def save_posed(self, path=None, overwrite_input=False):
        """Write the posed mesh, cloud (normals turned, attributes kept) or tetrahedra (format
        by extension) in the save folder, atomically, and every attached object posed beside
        it (``NAME-posed`` in its own format); never over an input unless asked; over another
        existing file only once confirmed."""
        from irbf_core import attached_normals, evaluate_anywhere, posed_normals, save_object

        self._require_mesh()
        obj = self.object
        target = saving.save_target(path, self.save_folder,
                                    f"{self.stem()}-posed{self._own_extension(obj)}")
        inputs = {Path(p).resolve() for p in [self.mesh_path, *self.doc.attachments] if p}
        if target.resolve() in inputs and not overwrite_input:
            raise IRBFError(f"{target}: is the input mesh; save under another name")
        U = self.posed_vertices()
        d = self.deformer if self.doc.handles else None
        normals = obj.normals
        if normals is not None and d is not None:
            normals = posed_normals(d, obj.points, normals)
        extras = []
        for a in self.attached:
            out = target.parent / f"{Path(a.path).stem}-posed{self._own_extension(a)}"
            if out.resolve() in inputs or out.resolve() == target.resolve():
                raise IRBFError(f"{out}: would overwrite an input; rename the attached object")
            Ua = a.points.copy() if d is None else evaluate_anywhere(d, a.points)
            Na = a.normals if a.normals is None or d is None else attached_normals(d, a.points, a.normals)
            extras.append((out, a, Ua, Na))

        def write():
            save_object(target, obj, U, normals)
            for out, a, Ua, Na in extras:
                save_object(out, a, Ua, Na)

        kind = {"mesh": "posed mesh", "cloud": "posed cloud", "volume": "posed tetrahedra"}[obj.kind]
        return self._save(kind + (f" and {len(extras)} attached" if extras else ""), target, write)

    # ------------------------------------------------------------------ attached objects
    def attach(self, path):
        """Add a mesh, cloud or tetrahedral mesh that rides along with the shape (eyes,
        clothes, a high-resolution copy): moved by the map inside the shape and by its
        first-order extension outside (:mod:`irbf_core.attach`), saved with the pose."""
        from irbf_core import load_attachment

        self._require_mesh()
        path = str(path).strip()
        if not path:
            raise IRBFError("type the path of a mesh or cloud to attach")
        if self.mesh_path and Path(path).resolve() == Path(self.mesh_path).resolve():
            raise IRBFError(f"{path}: is the shape itself")
        if any(Path(path).resolve() == Path(p).resolve() for p in self.doc.attachments):
            raise IRBFError(f"{path}: is attached already")
        obj = load_attachment(path)
        self._record()
        self.doc.attachments.append(path)
        self._load_attached()
        self._changed(topology=False)
        self._say(f"attached {Path(path).name}: {obj.describe()}")

    def detach(self, k):
        """Remove attached object k."""
        if not 0 <= k < len(self.doc.attachments):
            raise IRBFError(f"no attached object {k}")
        self._record()
        name = Path(self.doc.attachments.pop(k)).name
        self._load_attached()
        self._changed(topology=False)
        self._say(f"detached {name}")

    def _load_attached(self):
        """Read the document's attached objects (those already read are kept); one that can no
        longer be read is dropped from the list, and the status line says so."""
        from irbf_core import load_attachment

        known = {a.path: a for a in self.attached}
        kept, missing = [], []
        for path in self.doc.attachments:
            try:
                kept.append(known[path] if path in known else load_attachment(path))
            except IRBFError as exc:
                missing.append(str(exc))
        if missing:
            self.doc.attachments = [a.path for a in kept]
            self.report_error(f"attached objects not found: {'; '.join(missing)}")
        self.attached = kept
        self._attach_trackers = None
        self.attached_posed = [a.points.astype(np.float32) for a in kept]
        if self.deformer is not None and self.doc.handles:
            self._pose_attached(self.deformer)
        return missing

    def _pose_attached(self, d):
        """Positions of the attached objects under ``d``'s current map (rows built once per
        deformer, then one product each)."""
        if not self.attached:
            return
        if self._attach_trackers is None or self._attach_trackers[0] is not d:
            self._attach_trackers = (d, [attachment_tracker(d, a.points, np.float32)
                                         for a in self.attached])
        self.attached_posed = [track().astype(np.float32) for track in self._attach_trackers[1]]

    def save_session(self, path=None):
        self._require_mesh()
        target = saving.save_target(path, self.save_folder, f"{self.stem()}-session.json")
        doc, mesh, V, F = self.doc.copy(), self.mesh_path, self.V, self.F
        return self._save("session", target, lambda: session.write_session(target, doc, mesh, V, F))

    def export_pose(self, path=None):
        """Write the handles, the parameters and the sphere scales as a POSE.json: ``irbf pose
        MESH --handles POSE.json`` then gives the editor's pose."""
        self._require_mesh()
        if not self.doc.handles:
            raise IRBFError("no handles to export")
        target = saving.save_target(path, self.save_folder, f"{self.stem()}-pose.json")
        handles = [Handle(h.vertices, h.transform, name=h.name) for h in self.doc.handles]
        params, scales = self.doc.params, self.doc.sphere_scales
        return self._save("pose", target, lambda: save_pose_json(target, handles, params, scales))

    def export_animation(self, path=None):
        """Bake the keys at the timeline's fps (every frame solved warm-started until converged)
        and write a .glb with morph targets, or a numbered sequence (``NAME_%04d.obj``)."""
        self._require_mesh()
        if self.deformer is None:
            raise IRBFError("wait for the precomputation to finish")
        if self.is_cloud:
            raise IRBFError("an animation is exported as meshes; a point cloud has no triangles")
        anim = timeline.animation(self.doc)
        target = saving.save_target(path, self.save_folder, f"{self.stem()}-animation.glb")
        sequence = is_sequence_pattern(target)
        if not sequence and target.suffix.lower() != ".glb":
            raise IRBFError(f"{target}: export a .glb, or a numbered sequence such as NAME_%04d.obj")
        exists = (frame_path(target, 0) if sequence else Path(target)).exists()
        fps, V, F = self.doc.fps, self.V, self.F

        def write():
            times, frames = self._bake(anim, fps)
            replaced = ""
            if sequence:
                stale = len(stale_frames(target, times.size))
                write_sequence(target, F, frames)
                if stale:
                    replaced = f" (and removed the {plural(stale, 'frame')} the earlier export had after them)"
            else:
                write_glb(target, F, V, frames, times, name=self.stem())
            self._say(f"exported {plural(times.size, 'frame')}{replaced}")

        if exists:
            self.pending_save = saving.PendingSave("animation", Path(target), write)
            self._say(f"{target} exists: overwrite it? (confirm or cancel)")
            return "needs confirmation"
        return self._save("animation", target, write)

    def _bake(self, anim, fps):
        """Frames of ``anim`` from the deformer in use; the pose on screen is solved again after."""
        d = self.deformer
        d.set_handles([Handle(h.vertices, T) for h, T in zip(self.doc.handles, anim.transforms[0])])
        d.reset_pose()
        times, frames, _ = bake(d, anim, fps)
        d.reset_pose()
        self._handles_changed = True
        self._settle = SETTLE_FRAMES
        return times, frames

    def session_dict(self):
        self._require_mesh()
        return session.document_to_dict(self.doc, self.mesh_path, self.V, self.F)

    def open_path(self, path):
        """Open what ``path`` holds: a session (.json with a version), else a mesh."""
        path = str(path).strip()
        if not path:
            raise IRBFError("type the path of a mesh or session to open")
        if path.lower().endswith(".json"):
            return self.load_session(path)
        return self.open_mesh(path)

    def load_session(self, path):
        """Open a session: its mesh, cloud or tetrahedra (checked against the stored hash),
        its document and its attached objects. A bad file leaves the current scene as it was."""
        mesh, obj, doc, pending = session.read_session_object(path)
        self.autosave(force=True)
        self.doc = doc
        self._pending_scales = pending
        self.attached = []
        self._set_mesh(obj.points, obj.faces, mesh, obj)
        missing = self._load_attached()
        self.history.clear()
        self._changed()
        self._autosaved_version = self.version
        self._say(f"opened session {path}")
        if missing:
            self.report_error(f"attached objects not found: {'; '.join(missing)}")
