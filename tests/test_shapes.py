import numpy as np

from irbf_core.shapes import closed_head, open_head
from irbf_core.topology import boundary_edge_count


def test_closed_head_is_the_open_head_closed():
    """The closed head has no boundary, and above the neck it is the open head of the same
    seed (the same draws): its horn, ears and nose are where the open head has them."""
    import igl

    Vo, Fo = open_head(0, faces=4000)
    Vc, Fc = closed_head(0, faces=4000)
    assert boundary_edge_count(Fo) > 0
    assert boundary_edge_count(Fc) == 0 and igl.is_edge_manifold(Fc)[0]
    diag = float(np.linalg.norm(np.ptp(Vo, axis=0)))
    upper = Vc[:, 2] > 0.0
    gap = np.sqrt(igl.point_mesh_squared_distance(Vc[upper], Vo, Fo)[0])
    assert gap.max() < 0.005 * diag
    assert abs(Vc[:, 2].max() - Vo[:, 2].max()) < 0.005 * diag  # the horn's tip
    assert Vc[:, 2].min() < Vo[:, 2].min() - 0.05  # the neck ends below the open head's cut
