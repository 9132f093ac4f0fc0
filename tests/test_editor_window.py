"""End to end in a real window: Xvfb, the editor process, xdotool's mouse. Skips unless the
Debian packages xvfb, xdotool and imagemagick are installed (.ci/run installs them)."""
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT

TOOLS = ("Xvfb", "xdotool", "import")
pytestmark = pytest.mark.skipif(any(shutil.which(t) is None for t in TOOLS),
                                reason="needs Xvfb, xdotool and imagemagick")


def grab(display, path):
    subprocess.run(["import", "-display", display, "-window", "root", str(path)], check=True,
                   timeout=30)
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def xdo(display, *args):
    subprocess.run(["xdotool", *map(str, args)], check=True, timeout=30,
                   env={**os.environ, "DISPLAY": display})


@pytest.fixture()
def editor(tmp_path):
    display = ":97"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x800x24"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    log = open(tmp_path / "editor.log", "w")
    env = {**os.environ, "DISPLAY": display, "IRBF_CACHE_DIR": str(tmp_path / "cache"),
           "IRBF_CONFIG_DIR": str(tmp_path / "config")}
    app = subprocess.Popen([sys.executable, "-m", "irbf_editor", "--demo", "fork"], cwd=ROOT,
                           env=env, stdout=log, stderr=subprocess.STDOUT)
    deadline = time.time() + 60
    while time.time() < deadline and "ready:" not in (tmp_path / "editor.log").read_text():
        if app.poll() is not None:
            break
        time.sleep(0.5)
    time.sleep(2.0)
    yield display, app, tmp_path
    app.terminate()
    app.wait(timeout=20)
    xvfb.terminate()
    log.close()


def test_click_adds_a_handle_and_the_gizmo_drags_the_mesh(editor):
    display, app, tmp = editor
    text = (tmp / "editor.log").read_text()
    assert app.poll() is None and "ready:" in text, text
    # The window follows the screen (1280x800) and the fork stands upright in the space the
    # panel leaves: shift+click on a prong's upper part.
    from irbf_editor.window import initial_window_size, layout

    W, H = initial_window_size((1280, 800))
    lay = layout(W, H)
    before = grab(display, tmp / "0.png")
    x_lo = lay.viewport[0] + 5
    ys, xs = np.nonzero(np.abs(before - before[5, W - 5]).sum(axis=2) > 60)
    middle = (xs > x_lo) & (xs < W - 5) & (ys < lay.viewport[3])
    assert middle.sum() > 500, "the shape is not in the free part of the window"
    x0, y0 = int(np.median(xs[middle])), int(np.percentile(ys[middle], 20))
    xdo(display, "mousemove", x0, y0)
    xdo(display, "keydown", "shift", "click", 1, "keyup", "shift")
    time.sleep(1.5)
    clicked = grab(display, tmp / "1.png")
    assert "added handle 1" in (tmp / "editor.log").read_text()
    # Drag the gizmo's red (x) arrow to the right.
    xdo(display, "mousemove", x0 + 45, y0, "mousedown", 1)
    for dx in range(50, 200, 10):
        xdo(display, "mousemove", x0 + dx, y0)
        time.sleep(0.05)
    xdo(display, "mouseup", 1)
    time.sleep(2.0)
    dragged = grab(display, tmp / "2.png")
    text = (tmp / "editor.log").read_text()
    assert "drag started" in text and "drag ended" in text, text
    assert np.mean(np.abs(dragged - clicked).sum(axis=2) > 60) > 0.002
    assert app.poll() is None  # still running
