"""Print docs/robustness.md's table: what the CLI and the editor answer for each input of the
robustness corpus (tests/test_robustness.py makes the files).

    python docs/robustness_table.py
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_robustness import CASES, anchor_and_move, corpus  # noqa: E402

from irbf_core import IRBFError, load_object  # noqa: E402
from irbf_editor import EditorModel  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    files = corpus(tmp)
    print("| input | CLI (`irbf pose`) | editor |")
    print("|---|---|---|")
    for case in CASES:
        path, _ = files[case]
        pose = tmp / "pose.json"
        try:
            V = load_object(path).points
            pose.write_text(json.dumps(anchor_and_move(V)))
        except IRBFError:
            pose.write_text(json.dumps({"handles": [{"vertices": [0]}]}))
        out = tmp / "out.ply"
        p = subprocess.run([sys.executable, "-m", "irbf_core", "pose", str(path), "--handles",
                            str(pose), "--no-cache", "-o", str(out)], capture_output=True,
                           text=True, cwd=ROOT)
        last = p.stderr.strip().splitlines()[-1] if p.stderr.strip() else ""
        cli = f"exit {p.returncode}: {last.replace(str(tmp) + '/', '')}"
        m = EditorModel(cache=False, background=False)
        try:
            m.open_mesh(path)
            editor = f"opens: {m.status.replace(str(tmp) + '/', '')}"
        except IRBFError as exc:
            editor = "keeps the scene, says: " + str(exc).replace(str(tmp) + "/", "")
        print(f"| {case} | {cli} | {editor} |", flush=True)
