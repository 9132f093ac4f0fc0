"""Vertex rows of a grid distance that break a distance's Lipschitz bound are smoothed; every
other row is kept to the bit (irbf_core.distances.repair)."""
import numpy as np
import pytest
import trimesh

from irbf_core.distances.repair import (LIPSCHITZ_SLACK, REPAIR_RINGS, cotangent_laplacian,
                                        grow_rings, lipschitz_breaks, repair_vertex_rows)
from irbf_core.topology import unique_edges


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=4)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def smooth_detours(V, m=5, seed=0):
    """Detours (n, m) of a kind a distance can have: smooth, positive, gradient below 1."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, 3)) * 0.2
    return (1.0 + V @ A.T).astype(np.float32)


def test_laplacian_is_symmetric_annihilates_constants_and_areas_sum_to_the_area(sphere):
    V, F = sphere
    L, area = cotangent_laplacian(V, F)
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(L @ np.ones(len(V))).max() < 1e-9
    off = L - np.diag(L.diagonal())
    assert off.max() <= 0.0  # clipped weights: an M-matrix, smoothing never overshoots
    assert area.sum() == pytest.approx(trimesh.Trimesh(V, F).area, rel=1e-9)


def test_degenerate_triangles_give_finite_weights():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]], dtype=np.float64)
    F = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3]])
    L, area = cotangent_laplacian(V, F)
    assert np.all(np.isfinite(L.data)) and np.all(area > 0)


def test_rows_that_keep_the_bound_are_kept_to_the_bit(sphere):
    V, F = sphere
    detours = smooth_detours(V)
    before = detours.copy()
    repair = repair_vertex_rows(V, F, detours, spacing=0.05)
    assert not repair.repaired.any()
    assert np.array_equal(detours, before)


def test_spikes_are_smoothed_away_and_rows_beyond_the_rings_untouched(sphere):
    V, F = sphere
    clean = smooth_detours(V)
    noisy = clean.copy()
    rng = np.random.default_rng(1)
    spikes = rng.choice(len(V), 12, replace=False)
    noisy[spikes, 2] += 0.3  # a voxel's worth and more, at single vertices
    detours = noisy.copy()
    repair = repair_vertex_rows(V, F, detours, spacing=0.05)
    assert repair.breaking[spikes].all()
    edges = unique_edges(F)
    assert np.array_equal(repair.repaired, grow_rings(repair.breaking, edges, REPAIR_RINGS))
    # The spikes are gone: the repaired rows are close to the smooth field they sat on.
    error_before = np.abs(noisy[spikes, 2] - clean[spikes, 2]).max()
    error_after = np.abs(detours[spikes, 2] - clean[spikes, 2]).max()
    assert error_after < 0.4 * error_before
    assert not lipschitz_breaks(V, edges, detours, LIPSCHITZ_SLACK).any()
    # Every other row is the input's, to the bit.
    assert np.array_equal(detours[~repair.repaired], noisy[~repair.repaired])
    assert np.all(detours >= 0.0)


def test_an_open_surface_has_every_row_smoothed(sphere):
    """Noise on every vertex of an open sheet (no single row breaks the bound by much) is
    smoothed everywhere, toward the smooth field under it."""
    V, F = sphere
    F = F[V[F].mean(axis=1)[:, 2] > 0.0]
    clean = smooth_detours(V)
    rng = np.random.default_rng(2)
    noisy = clean + rng.uniform(-0.02, 0.02, size=clean.shape).astype(np.float32)
    detours = noisy.copy()
    repair = repair_vertex_rows(V, F, detours, spacing=0.05, everywhere=True)
    assert repair.repaired.all()
    used = np.unique(F)
    before = np.abs(noisy[used] - clean[used]).mean()
    after = np.abs(detours[used] - clean[used]).mean()
    assert after < 0.5 * before


def test_grid_methods_repair_their_vertex_rows_and_euclidean_does_not(monkeypatch):
    """The precomputation hands a grid method's vertex detours to the repair and stores its
    result: the rows it repaired changed, every other row is the sampled one to the bit."""
    import irbf_core.precompute as precompute_module
    from irbf_core import IRBFParams
    from irbf_core.distances.euclidean import pairwise_distances
    from irbf_core.shapes import touching_parts

    seen = {}
    real = precompute_module.repair_vertex_rows

    def spy(V, F, detours, spacing, **options):
        seen["raw"], seen["options"] = detours.copy(), options
        seen["repair"] = real(V, F, detours, spacing, **options)
        return seen["repair"]

    monkeypatch.setattr(precompute_module, "repair_vertex_rows", spy)
    V, F, _ = touching_parts(9, subdivisions=3)  # a slot's end breaks the bound at some vertices
    pre = precompute_module.precompute(V, F, IRBFParams(distance="fmm", grid_resolution=40))
    repaired = seen["repair"].repaired
    assert seen["options"]["everywhere"] is False  # closed: only the rows that break the bound
    assert 0 < repaired.sum() < 0.5 * len(V)
    stored = pre.D_vertices - pairwise_distances(pre.Vn, pre.centers).astype(np.float32)
    assert np.abs(stored[~repaired] - seen["raw"][~repaired]).max() < 1e-5
    assert np.abs(stored[repaired] - seen["raw"][repaired]).max() > 1e-3
    seen.clear()
    precompute_module.precompute(V, F, IRBFParams(distance="euclidean"))
    assert not seen


def test_rows_near_a_slit_are_the_ones_kept(capsule_mesh):
    """near_slits flags the vertices by a slot of a touching-parts member, within a voxel of
    its barrier voxels, and nothing on a shape without a slit."""
    from irbf_core.distances.grid import make_domain
    from irbf_core.distances.repair import near_slits
    from irbf_core.shapes import touching_parts
    from irbf_core.volume import voxelize_interior

    V, F, info = touching_parts(4, kind="jaws", slot_voxels=0.5, subdivisions=3)
    domain = make_domain(voxelize_interior(V, F, resolution=64), V, F)
    flagged = near_slits(domain, V)
    assert 0 < flagged.sum() < 0.3 * len(V)
    barrier = np.argwhere(domain.grid.inside & ~domain.usable)
    to_barrier = np.min(np.linalg.norm(V[flagged][:, None] - domain.grid.voxel_centers(barrier)[None],
                                       axis=2), axis=1)
    assert to_barrier.max() <= (1.0 + np.sqrt(3.0)) * domain.grid.spacing
    assert not flagged[info["anchor"]].all()
    Vc, Fc = capsule_mesh
    assert not near_slits(make_domain(voxelize_interior(Vc, Fc, resolution=48), Vc, Fc), Vc).any()


def test_unreachable_entries_stay_and_do_not_pull_their_neighbours(sphere):
    """A centre that cannot reach half the sheet (detour 4, another part) keeps those entries,
    and the reached entries beside them are not pulled toward 4 by the smoothing."""
    V, F = sphere
    clean = smooth_detours(V)
    detours = clean.copy()
    cut = V[:, 0] > 0.0
    detours[cut, 1] = 4.0
    repair_vertex_rows(V, F, detours, spacing=0.05, everywhere=True, unreachable=2.0)
    assert np.all(detours[cut, 1] == 4.0)
    assert np.abs(detours[~cut, 1] - clean[~cut, 1]).max() < 0.05
    # Without the mark the smoothing blends the two sides.
    blended = clean.copy()
    blended[cut, 1] = 4.0
    repair_vertex_rows(V, F, blended, spacing=0.05, everywhere=True)
    assert np.abs(blended[~cut, 1] - clean[~cut, 1]).max() > 0.5
