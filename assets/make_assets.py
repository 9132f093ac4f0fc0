"""Make the demo meshes of this folder with the project's own code:

    python assets/make_assets.py
"""
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from irbf_core import save_mesh  # noqa: E402
from irbf_core.shapes import creature, tuning_fork  # noqa: E402

here = Path(__file__).resolve().parent
save_mesh(here / "creature.obj", *creature())
save_mesh(here / "tuning_fork.obj", *tuning_fork(subdivisions=4))
print("wrote", here / "creature.obj", "and", here / "tuning_fork.obj")
