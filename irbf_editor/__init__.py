"""irbf_editor: the Polyscope editor over irbf_core. ``EditorModel`` holds the document and
every command; ``app`` draws it and turns mouse and keys into those commands."""
from .model import EditorModel

__all__ = ["EditorModel"]
