"""Undo and redo of whole documents.

Every command that changes the document records a deep copy of the document before it
(:meth:`History.record`); a drag (gizmo, transform field, timeline scrub) records once when it
starts. Undo swaps the current document with the last recorded one, so an undo gives back
exactly the document before the command.
"""
from __future__ import annotations

#: Undo steps kept.
HISTORY_LIMIT = 200


class History:
    """Undo and redo stacks of :class:`irbf_editor.document.Document` snapshots."""

    def __init__(self, limit=HISTORY_LIMIT):
        self.limit = int(limit)
        self.undo_stack = []
        self.redo_stack = []

    def record(self, document):
        """Remember ``document`` (copied) as the state before a command; clears redo."""
        self.undo_stack.append(document.copy())
        self.redo_stack.clear()
        if len(self.undo_stack) > self.limit:
            self.undo_stack.pop(0)

    def undo(self, current):
        """The document before the last command (None when there is none); ``current`` goes
        to the redo stack."""
        if not self.undo_stack:
            return None
        self.redo_stack.append(current.copy())
        return self.undo_stack.pop()

    def redo(self, current):
        """The document the last undo left (None when there is none)."""
        if not self.redo_stack:
            return None
        self.undo_stack.append(current.copy())
        return self.redo_stack.pop()

    def clear(self):
        self.undo_stack.clear()
        self.redo_stack.clear()
