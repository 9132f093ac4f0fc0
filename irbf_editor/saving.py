"""Where saves go and when they ask first.

Saves go to a folder the user chose, by default the working folder, never into the installed
package (its code or its ``assets/``: the demo meshes live there). A save over an existing file
does not happen at once: the model keeps it as a :class:`PendingSave` until the user confirms.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from irbf_core import IRBFError

#: The package's own folders (a save never lands inside them).
PACKAGE_FOLDERS = tuple(p.resolve() for p in (Path(__file__).parent,
                                              Path(__file__).parent.parent / "irbf_core",
                                              Path(__file__).parent.parent / "assets"))


def inside_package(path):
    """Whether ``path`` lies in one of :data:`PACKAGE_FOLDERS` or in a site-packages folder."""
    p = Path(path).resolve()
    if any(part in ("site-packages", "dist-packages") for part in p.parts):
        return True
    return any(p == folder or folder in p.parents for folder in PACKAGE_FOLDERS)


def default_save_folder(cwd=None):
    """The working folder, or the home folder when the working folder is inside the package."""
    cwd = Path(cwd or Path.cwd()).resolve()
    return Path.home().resolve() if inside_package(cwd) else cwd


def check_save_folder(folder):
    folder = Path(folder).expanduser()
    if not folder.is_dir():
        raise IRBFError(f"{folder}: not a folder")
    if inside_package(folder):
        raise IRBFError(f"{folder}: inside the installed package; choose another folder")
    return folder.resolve()


def save_target(name, folder, default_name):
    """The file a save writes: ``name`` in ``folder`` (an absolute ``name`` as it is; an empty
    one: ``default_name``). Refused inside the package or in a missing folder."""
    name = str(name or "").strip() or default_name
    path = Path(name).expanduser()
    if not path.is_absolute():
        path = Path(folder) / path
    if inside_package(path):
        raise IRBFError(f"{path}: inside the installed package; save in another folder")
    if not path.parent.is_dir():
        raise IRBFError(f"{path}: folder {path.parent} does not exist")
    return path


@dataclass
class PendingSave:
    """A save waiting for the user to confirm overwriting ``path``."""

    kind: str
    path: Path
    write: Callable[[], None]


@dataclass
class SaveRecord:
    """One line of the save log."""

    when: str
    kind: str
    path: Path

    def __str__(self):
        return f"{self.when} {self.kind}: {self.path}"


def record(kind, path):
    return SaveRecord(time.strftime("%H:%M:%S"), kind, Path(path))
