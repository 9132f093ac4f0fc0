import numpy as np

from irbf_core.metrics import VertexStretch, edge_stretch, unique_edges


def test_vertex_stretch_is_the_largest_stretch_of_each_vertex_edges():
    from conftest import capsule

    V, F = capsule(count=(10, 10))
    V = np.vstack([V, V[:1], [[9.0, 9.0, 9.0]]])  # a duplicate of vertex 0 and an isolated vertex
    F = np.vstack([F, [[0, 1, V.shape[0] - 2]]])  # an edge of zero rest length
    rng = np.random.default_rng(1)
    U = V * [1.0, 1.3, 0.8] + 0.02 * rng.normal(size=V.shape)
    edges = unique_edges(F)
    s = edge_stretch(V, U, edges)
    expected = np.ones(V.shape[0])
    for (a, b), value in zip(edges, s):  # the definition, edge by edge
        expected[a] = max(expected[a], value)
        expected[b] = max(expected[b], value)
    got = VertexStretch(V, F)(U)
    assert np.allclose(got, expected, rtol=1e-14, atol=0) and got[-1] == 1.0
    assert np.allclose(VertexStretch(V, F)(U.astype(np.float32)),
                       VertexStretch(V, F)(U.astype(np.float32).astype(np.float64)), rtol=0, atol=0)
    assert np.array_equal(VertexStretch(V, F)(V), np.ones(V.shape[0]))  # rest: no stretch
