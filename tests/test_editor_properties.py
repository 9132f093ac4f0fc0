"""Random sequences of editor commands (hypothesis state machine): nothing escapes but a
refused command's IRBFError, undo gives back exactly the previous document, redo the undone
one, and a saved session loads back equal."""
import tempfile
from pathlib import Path

import numpy as np
from editor_helpers import fork_file
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from irbf_core import IRBFError, IRBFParams
from irbf_editor import EditorModel
from irbf_editor.document import documents_equal

WORK = Path(tempfile.mkdtemp(prefix="irbf-editor-properties-"))
MESH = fork_file(WORK, subdivisions=2)
CACHE = WORK / "cache"


class EditorMachine(RuleBasedStateMachine):
    def __init__(self):
        super().__init__()
        self.m = EditorModel(params=IRBFParams(n_centers=30), cache=CACHE, background=False)
        self.m.open_mesh(MESH)
        self.m.set_save_folder(WORK)
        self.undo_docs = []   # the document before each recorded command
        self.redo_docs = []
        self.saved = None     # (path, document) of the last save

    def run(self, command, *args, **kwargs):
        """Run a command; a refusal is fine. Keep the expected history in step."""
        before = self.m.doc.copy()
        depth = len(self.m.undo_stack)
        try:
            command(*args, **kwargs)
        except IRBFError:
            pass
        recorded = len(self.m.undo_stack) > depth
        # a command that changed the document must have recorded an undo step
        assert recorded or documents_equal(self.m.doc, before), command.__name__
        if recorded:
            self.undo_docs.append(before)
            self.redo_docs.clear()

    # ------------------------------------------------------------------ commands
    @rule(v=st.integers(0, 10 ** 6), r=st.sampled_from([0.0, 0.05, 0.2]), anchor=st.booleans())
    def add(self, v, r, anchor):
        V = self.m.V
        self.run(self.m.add_handle_at, V[v % V.shape[0]], radius=r, anchor=anchor)

    @rule(k=st.integers(-1, 5))
    def delete(self, k):
        self.run(self.m.delete_handle, k)  # out of range at times: refused

    @precondition(lambda self: self.m.handles)
    @rule(k=st.integers(0, 5))
    def anchor(self, k):
        k %= len(self.m.handles)
        self.run(self.m.set_anchor, k, not self.m.handles[k].anchor)

    @precondition(lambda self: self.m.handles)
    @rule(k=st.integers(0, 5), t=st.tuples(*[st.floats(-0.3, 0.3)] * 3), angle=st.floats(-60, 60))
    def drag(self, k, t, angle):
        k %= len(self.m.handles)
        self.run(self.m.begin_drag)
        for s in (0.5, 1.0):  # a drag of two frames: one undo step
            try:
                self.m.set_handle_fields(k, np.asarray(t) * s, [0.0, angle * s, 0.0], [1, 1, 1],
                                         record=False)
            except IRBFError:
                pass
            self.m.step()

    @rule()
    def undo(self):
        expected = self.undo_docs.pop() if self.undo_docs else None
        current = self.m.doc.copy()
        done = self.m.undo()
        assert done == (expected is not None)
        if expected is not None:
            assert documents_equal(self.m.doc, expected)
            self.redo_docs.append(current)

    @rule()
    def redo(self):
        expected = self.redo_docs.pop() if self.redo_docs else None
        current = self.m.doc.copy()
        done = self.m.redo()
        assert done == (expected is not None)
        if expected is not None:
            assert documents_equal(self.m.doc, expected)
            self.undo_docs.append(current)

    @rule(name=st.sampled_from(["lam", "rim_weight", "n_centers"]), pick=st.integers(0, 1))
    def parameter(self, name, pick):
        value = {"lam": (1e-8, 1e-6), "rim_weight": (0.25, 0.5), "n_centers": (30, 36)}[name][pick]
        self.run(self.m.set_param, name, value)

    @rule(name=st.sampled_from(["euclidean", "fmm"]))
    def distance(self, name):
        self.run(self.m.set_distance, name)

    @rule(t=st.floats(0.0, 3.0))
    def keyframe(self, t):
        self.run(self.m.add_key, t)

    @rule(t=st.floats(0.0, 3.0))
    def scrub(self, t):
        self.run(self.m.set_time, t)

    @rule()
    def frame(self):
        self.m.step()

    @rule()
    def save(self):
        path = WORK / "session.json"
        if self.m.save_session(path) == "needs confirmation":
            self.m.confirm_save()
        self.saved = (path, self.m.doc.copy())
        back = EditorModel(cache=CACHE, background=False)
        back.load_session(path)
        assert documents_equal(back.doc, self.m.doc)

    @precondition(lambda self: self.saved is not None)
    @rule()
    def load(self):
        path, doc = self.saved
        self.m.load_session(path)
        assert documents_equal(self.m.doc, doc)
        self.undo_docs.clear()
        self.redo_docs.clear()

    # ------------------------------------------------------------------ invariants
    @invariant()
    def consistent(self):
        m = self.m
        assert -1 <= m.selected_handle < len(m.handles)
        assert len(m.undo_stack) == len(self.undo_docs) and len(m.redo_stack) == len(self.redo_docs)
        assert m.deformer is not None and m.deformer.params.distance == m.params.distance
        if m.posed is not None:
            assert np.all(np.isfinite(m.posed))


EditorMachine.TestCase.settings = settings(max_examples=25, stateful_step_count=20, deadline=None,
                                           suppress_health_check=[HealthCheck.too_slow])
test_editor_state_machine = EditorMachine.TestCase
