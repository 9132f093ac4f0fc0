"""Undo and redo of whole documents.

Every command that changes the document records a deep copy of the document before it
(:meth:`History.record`); a drag (gizmo, transform field, timeline scrub) records once when it
starts. Undo swaps the current document with the last recorded one, so an undo gives back
exactly the document before the command. Each step keeps what the command said (its
label), so that an undo can say what it took back.
"""
from __future__ import annotations

#: Undo steps kept.
HISTORY_LIMIT = 200


class History:
    """Undo and redo stacks of :class:`irbf_editor.document.Document` snapshots, and beside
    each the label of the command it undoes (None until :meth:`label_last`)."""

    def __init__(self, limit=HISTORY_LIMIT):
        self.limit = int(limit)
        self.undo_stack = []
        self.redo_stack = []
        self.undo_labels = []
        self.redo_labels = []

    def record(self, document):
        """Remember ``document`` (copied) as the state before a command; clears redo."""
        self.undo_stack.append(document.copy())
        self.undo_labels.append(None)
        self.redo_stack.clear()
        self.redo_labels.clear()
        if len(self.undo_stack) > self.limit:
            self.undo_stack.pop(0)
            self.undo_labels.pop(0)

    def label_last(self, text):
        """Name the command of the newest undo step, unless it has a name."""
        if self.undo_labels and self.undo_labels[-1] is None:
            self.undo_labels[-1] = str(text)

    def undo(self, current):
        """The document before the last command and that command's label ((None, None) when
        there is none); ``current`` goes to the redo stack."""
        if not self.undo_stack:
            return None, None
        label = self.undo_labels.pop()
        self.redo_stack.append(current.copy())
        self.redo_labels.append(label)
        return self.undo_stack.pop(), label

    def redo(self, current):
        """The document the last undo left and the label of the command it redoes ((None,
        None) when there is none)."""
        if not self.redo_stack:
            return None, None
        label = self.redo_labels.pop()
        self.undo_stack.append(current.copy())
        self.undo_labels.append(label)
        return self.redo_stack.pop(), label

    def clear(self):
        self.undo_stack.clear()
        self.redo_stack.clear()
        self.undo_labels.clear()
        self.redo_labels.clear()
