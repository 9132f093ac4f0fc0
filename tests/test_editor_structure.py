"""The editor's structure: the view only calls model commands, and the editor only uses names
irbf_core exports."""
import ast
from pathlib import Path

import irbf_core

EDITOR = Path(__file__).resolve().parents[1] / "irbf_editor"
VIEW_MODULES = ("app.py", "panels.py")


def _writes_model(target):
    """Whether an assignment target writes into the model: ``m.x =``, ``model.a.b = ``,
    ``m.x[i] = `` (the container is the model's), but not ``a[m.x] = ``."""
    while isinstance(target, ast.Subscript):
        target = target.value
    if isinstance(target, (ast.Tuple, ast.List)):
        return any(_writes_model(t) for t in target.elts)
    if not isinstance(target, ast.Attribute):
        return False
    chain = []
    base = target
    while isinstance(base, ast.Attribute):
        chain.append(base.attr)
        base = base.value
    root = base.id if isinstance(base, ast.Name) else ""
    return root in ("m", "model") or "model" in chain[1:]


def test_the_view_never_assigns_model_fields():
    offenders = []
    for name in VIEW_MODULES:
        tree = ast.parse((EDITOR / name).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
                targets = [node.target]
            else:
                continue
            offenders += [f"{name}:{node.lineno}" for t in targets if _writes_model(t)]
    assert offenders == []
    # the check itself sees a write
    assert _writes_model(ast.parse("view.model.selected_sphere = 1").body[0].targets[0])
    assert _writes_model(ast.parse("m.sphere_scales[2] = 1").body[0].targets[0])
    assert not _writes_model(ast.parse("sel[m.selected_sphere] = 1").body[0].targets[0])


def test_the_editor_imports_only_exported_core_names():
    exported = set(irbf_core.__all__)
    problems = []
    for path in EDITOR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("irbf_core"):
                if node.module != "irbf_core":
                    problems.append(f"{path.name}: from {node.module}")
                problems += [f"{path.name}: {a.name}" for a in node.names if a.name not in exported]
            elif isinstance(node, ast.Import):
                problems += [f"{path.name}: import {a.name}" for a in node.names
                             if a.name.startswith("irbf_core.")]
    assert problems == []


def test_every_key_is_listed_in_the_readme_and_in_help():
    from irbf_editor.keys import KEY_BINDINGS, MOUSE_BINDINGS, help_lines

    readme = (EDITOR.parent / "README.md").read_text()
    section = readme[readme.index("### Mouse and keys"):readme.index("### Posing")]
    missing = [b.label for b in KEY_BINDINGS if f"`{b.label}`" not in section and b.label not in section]
    assert missing == []
    shown = " ".join(k for k, _ in help_lines())
    assert all(b.label in shown for b in KEY_BINDINGS) and all(k in shown for k, _ in MOUSE_BINDINGS)
