"""Touching parts stay apart on members of the generated family (irbf_core.shapes.touching_parts),
each turned off the grid's axes: the joint anchored, one part's tip lifted out of the profile's
plane, the other part's tip follows by at most 3% of the lift (benchmarks/isolation.py --family)."""
import numpy as np
import pytest

from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.shapes import touching_parts

#: Bent jaws (slot 0.79 voxel) and three bent fingers (two slots of 1.03 voxels), which the
#: grid methods keep apart. Measured leaks FMM / Heat (2026-12-18, commits fdce42d and
#: 8fb2973 alike): 1.2% / 0.7% and 2.6% / 0.75%; members 11 and 14 (forks, 2.0% / 0.8% and 1.3% / 1.0%) pass too but take 1-3 min each
#: on the 2-core VM. The bridged bars and slots of a third of a voxel still leak more (README).
MEMBERS = [9, 16]


def leak(seed, method, **params):
    V, F, info = touching_parts(seed)
    lift = np.eye(4)
    lift[:3, 3] = info["lift"]
    d = Deformer(V, F, IRBFParams(distance=method, **params))
    d.set_handles([Handle(info["anchor"]), Handle(info["moved"], lift)])
    d.solve(200)
    U = d.vertices()
    moved = U[info["moved"]] - V[info["moved"]]
    assert np.abs(moved - info["lift"]).max() < 0.01 * np.linalg.norm(info["lift"])
    return np.linalg.norm(U[info["other"]] - V[info["other"]], axis=1).max() / np.linalg.norm(info["lift"])


@pytest.mark.parametrize("method", ["fmm", "heat"])
@pytest.mark.parametrize("seed", MEMBERS)
def test_the_other_part_stays(seed, method):
    assert leak(seed, method) <= 0.03


@pytest.mark.parametrize("seed", MEMBERS)
def test_euclidean_distances_drag_the_other_part_along(seed):
    # The contrast that shows each member is a case: across the slot the parts are close.
    assert leak(seed, "euclidean") > 0.3


#: Eight members with the fine kernel (``fine_width = 0.5`` beside gaps): every kind, straight
#: and bent, slots of 0.57-1.92 voxels. Measured FMM / Heat leaks (2026-12-25): bridges 0 and
#: 26 1.3 / 0.9% and 2.1 / 1.9%, jaws 1 and 9 1.1 / 1.0% and 1.2 / 1.4%, fingers 4 and 17
#: 1.5 / 2.0% and 1.9 / 2.1%, forks 14 and 23 0.7 / 0.9% and 1.8 / 1.9%. Of all 30 members, 16
#: meet 3% under both; the others (most bridges, and fingers 12 and 25) are in
#: docs/parameters.md.
FINE_MEMBERS = [0, 26, 1, 9, 4, 17, 14, 23]


@pytest.mark.parametrize("method", ["fmm", "heat"])
@pytest.mark.parametrize("seed", FINE_MEMBERS)
def test_a_fine_kernel_beside_the_gaps_keeps_the_parts_apart(seed, method):
    # Member 0, two bars joined by an anchored bridge, is the lever case: one kernel width
    # swings the free bar round the bridge (FMM 19.2%, Heat 9.5%); the fine kernel lets the
    # rotation change within the bridge.
    assert leak(seed, method, fine_width=0.5) <= 0.03
