"""Interior distances against ground truth: convex solids, a U, two nearly touching parts."""
import numpy as np
import pytest
import trimesh

from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.distances import DISTANCE_METHODS, make_interior_distance
from irbf_core.distances.fmm import fmm_grid_distances
from irbf_core.distances.grid import (SURFACE_INSET, UNREACHABLE, _straight_distances,
                                      grid_with_at_most, make_domain, segments_clear,
                                      source_voxels, surface_inset, visible_voxels)
from irbf_core.distances.heat import heat_grid_distances
from irbf_core.frame import UnitFrame
from irbf_core.sampling import sample_centers
from irbf_core.shapes import touching_parts, tuning_fork, u_shape, u_tip_path_length
from irbf_core.volume import voxelize_interior, winding_number_inside

VOLUME_METHODS = ["fmm", "heat", "mvc"]


def unit(V, F, resolution=64):
    frame = UnitFrame.of(V)
    Vn = frame.to_unit(V)
    return frame, Vn, voxelize_interior(Vn, F, resolution=resolution)


@pytest.fixture(scope="module", params=["sphere", "box"])
def convex(request):
    m = (trimesh.creation.icosphere(subdivisions=4) if request.param == "sphere"
         else trimesh.creation.box(extents=[1.0, 0.7, 0.5]))
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    frame, Vn, grid = unit(V, F)
    C = sample_centers(Vn, F, 16)
    rng = np.random.default_rng(0)
    P = rng.uniform(Vn.min(0), Vn.max(0), (3000, 3))
    P = np.vstack([P[winding_number_inside(Vn, F, P)], Vn[::5]])
    return Vn, F, grid, C, P


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_convex_solids_match_euclidean(convex, method):
    Vn, F, grid, C, P = convex
    D = make_interior_distance(method, Vn, F, C, grid=grid)(P)
    E = np.linalg.norm(P[:, None] - C[None], axis=2)
    far = E > 0.05  # at a few voxels from a centre the grid cannot be exact
    assert D.shape == (P.shape[0], C.shape[0]) and np.all(np.isfinite(D)) and np.all(D >= 0)
    assert np.mean(np.abs(D - E)[far] / E[far]) <= 0.03


@pytest.mark.parametrize("method", ["fmm", "heat"])
def test_straight_paths_inside_are_exactly_euclidean(convex, method):
    # Where the segment to a centre stays inside, the grid's own excess (0.1-0.4 voxel for a
    # front started on a ball) is not kept: in a box every distance is the straight line, in
    # a ball all but the ones grazing the faceted surface (measured 0.04% mean).
    Vn, F, grid, C, P = convex
    D = make_interior_distance(method, Vn, F, C, grid=grid)(P)
    E = np.linalg.norm(P[:, None] - C[None], axis=2)
    assert np.mean(np.abs(D - E) < 1e-9) >= 0.9
    assert np.mean(np.abs(D - E)[E > 0.05] / E[E > 0.05]) <= 0.002


def test_the_straight_distances_of_the_detour_form_are_numpys_norm_to_the_bit():
    # The detour form subtracts them from the grid's distances; any other rounding would move
    # a vertex row off the ones the benchmarks measured.
    rng = np.random.default_rng(7)
    C, P = rng.normal(size=(5, 3)), rng.normal(size=(1000, 3)) * 10.0
    out = np.empty((5, 1000))
    _straight_distances(C, P, out)
    assert np.array_equal(out, np.linalg.norm(P[None, :, :] - C[:, None, :], axis=2))


GRID_SOLVERS = {"fmm": fmm_grid_distances, "heat": heat_grid_distances}


def grid_solve(method, Vn, F, grid, centers):
    """The grid solver's own distances (before the detour form) at the usable voxels."""
    if method == "heat":  # as HeatDistance runs it: on a coarser grid of its own
        grid = grid_with_at_most(grid, Vn, F, 20000)
    domain = make_domain(grid, Vn, F)
    values, _ = GRID_SOLVERS[method](domain, centers)
    return domain, values


@pytest.mark.parametrize("method", ["fmm", "heat"])
def test_grid_solvers_in_a_convex_solid_give_straight_lines(convex, method):
    # The detour form makes the stored distance exactly Euclidean in a convex solid whatever
    # the grid solver computed: this checks the solver itself (measured mean error: FMM
    # 1.0% / 1.4%, heat 1.5% / 0.6% in the ball / box, beyond 5 voxels from the centre).
    Vn, F, grid, C, P = convex
    domain, values = grid_solve(method, Vn, F, grid, C)
    E = np.linalg.norm(domain.usable_centers()[None] - C[:, None], axis=2)
    far = E > 5 * domain.grid.spacing
    assert np.mean(np.abs(values - E)[far] / E[far]) <= 0.025


@pytest.mark.parametrize("method", ["fmm", "heat"])
def test_grid_solvers_go_round_the_u(u, method):
    Vn, F, grid, tips, truth = u
    domain, values = grid_solve(method, Vn, F, grid, tips[:1])
    U = domain.usable_centers()
    k = int(np.argmin(np.linalg.norm(U - tips[1], axis=1)))  # measured +1.7% (FMM), +1.4% (heat)
    assert abs(values[0, k] - truth) <= 0.03 * truth


@pytest.fixture(scope="module")
def u():
    V, F = u_shape()
    frame, Vn, grid = unit(V, F)
    tips = frame.to_unit(np.array([[-0.35, 0.15, 1.2], [0.35, 0.15, 1.2]]))
    return Vn, F, grid, tips, u_tip_path_length() / frame.scale


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_u_shape_tip_distance_goes_through_the_body(u, method):
    Vn, F, grid, tips, truth = u
    d = make_interior_distance(method, Vn, F, tips[:1], grid=grid)(tips[1:])[0, 0]
    assert abs(d - truth) <= 0.05 * truth


def test_euclidean_cuts_across_the_u(u):
    Vn, F, grid, tips, truth = u
    d = make_interior_distance("euclidean", Vn, F, tips[:1], grid=grid)(tips[1:])[0, 0]
    assert d < 0.5 * truth  # the contrast that motivates interior distances


@pytest.fixture(scope="module")
def fork():
    V, F = tuning_fork(gap=0.02)  # the gap is 1.2% of the diagonal
    frame, Vn, grid = unit(V, F)
    sides = frame.to_unit(np.array([[-0.01, 0.125, 1.5], [0.01, 0.125, 1.5]]))
    return V, F, Vn, grid, sides


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_gap_between_touching_parts_is_not_bridged(fork, method):
    V, F, Vn, grid, sides = fork
    d = make_interior_distance(method, Vn, F, sides[:1], grid=grid)(sides[1:])[0, 0]
    assert d >= 5.0 * np.linalg.norm(sides[0] - sides[1])


def test_a_centre_on_a_facing_side_starts_on_its_own_side(fork):
    # The source ball of a centre on one prong's facing side (radius 1.5 voxels or more) holds
    # voxels of the other prong too: seeded there, the front joined the prongs at that centre
    # (0.06 across the gap against 0.38 through the body).
    V, F, Vn, grid, sides = fork
    domain = make_domain(grid, Vn, F)
    y, z = np.meshgrid(np.linspace(0.02, 0.23, 5), np.linspace(0.35, 1.5, 12))
    face = np.column_stack([np.full(y.size, 0.01), y.ravel(), z.ravel()])
    gap_face = UnitFrame.of(V).to_unit(np.vstack([face, face * [-1, 1, 1]]))
    radius, sources = source_voxels(domain, gap_face)
    usable = grid.voxel_centers(np.argwhere(domain.usable))
    crossing = 0
    for c, r, src in zip(gap_face, radius, sources):
        ball = np.linalg.norm(usable - c, axis=1) < r
        crossing += np.any(ball & (np.sign(usable[:, 0]) != np.sign(c[0])))
        assert src.size and np.all(np.sign(usable[src, 0]) == np.sign(c[0]))
    assert crossing >= 10  # the case arises
    seen = visible_voxels(domain, gap_face, sources)
    prongs = UnitFrame.of(V).from_unit(usable)[:, 2] > 0.3  # the base below the gap is shared
    for c, row in zip(gap_face, seen):
        assert row.any() and np.all(np.sign(usable[row & prongs, 0]) == np.sign(c[0]))


def test_visibility_is_the_walk_that_tests_every_sample(fork):
    # The compiled walk skips the samples the clearance proves usable, eight segments at a
    # time: its answer must be the plain walk's (every sample rounded to its voxel), here on
    # the fork, whose slit barriers and concave joint block many segments part of the way.
    V, F, Vn, grid, sides = fork
    domain = make_domain(grid, Vn, F)
    usable = domain.usable
    P = grid.voxel_centers(np.argwhere(usable))
    C = sample_centers(Vn, F, 12)
    _, sources = source_voxels(domain, C)
    seen = visible_voxels(domain, C, sources)
    step, h, origin = 0.5, grid.spacing, np.asarray(grid.origin)
    for j, (c, src) in enumerate(zip(C, sources)):
        entry = P[src[np.argmin(np.linalg.norm(P[src] - c, axis=1))]]
        d = entry - P
        length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
        n = np.where(length > 0, (length / (step * h)).astype(np.int64), 0)
        ok = np.ones(P.shape[0], dtype=bool)
        for k in range(1, int(n.max()) + 1):
            walking = (n >= k) & ok
            t = k * step * h / length[walking]
            ijk = np.floor((P[walking] + t[:, None] * d[walking] - origin) / h + 0.5).astype(np.int64)
            inside = np.all((ijk >= 0) & (ijk < usable.shape), axis=1)
            hit = np.zeros(ijk.shape[0], dtype=bool)
            hit[inside] = usable[tuple(ijk[inside].T)]
            ok[np.flatnonzero(walking)[~hit]] = False
        assert np.array_equal(seen[j], ok), j
    assert 0.05 < seen.mean() < 0.95  # both answers arise


@pytest.mark.parametrize("method", ["fmm", "heat"])
@pytest.mark.parametrize("resolution", [64, 80])
def test_no_vertex_of_one_prong_is_bridged_to_the_other(method, resolution):
    # Vertices on the facing side, its edges and the top took up to 60% of their distances
    # from the other prong's voxels (a voxel in the gap, or on the face at resolution 80).
    V, F = tuning_fork(gap=0.02)
    frame, Vn, grid = unit(V, F, resolution)
    top_of_left = frame.to_unit(np.array([[-0.135, 0.125, 1.6]]))
    right = V[:, 0] > 0.005
    d = make_interior_distance(method, Vn, F, top_of_left, grid=grid)(Vn[right])[:, 0] * frame.scale
    through_the_body = (1.6 - 0.25) + 0.27 + (V[right, 2] - 0.25)
    assert np.min(d / through_the_body) >= 0.8


def slot_ratio(method, seed):
    """The least ratio, over the moved part's vertices (every 7th) and the other part's above
    the joint, of the interior distance to the way down to the joint and up again."""
    V, F, info = touching_parts(seed)
    frame, Vn, grid = unit(V, F)
    P = info["profile"]
    top = P[info["anchor"], 2].max()  # the joint's upper edge
    lo, hi = P[info["other"], 0].min(), P[info["other"], 0].max()
    centres = info["moved"][::7]
    other = np.flatnonzero((P[:, 0] >= lo) & (P[:, 0] <= hi) & (P[:, 2] > top + 0.05))
    d = make_interior_distance(method, Vn, F, Vn[centres], grid=grid)(Vn[other]) * frame.scale
    # Any path between the parts runs down to the joint and up again; a bend shortens the
    # inner side's length by at most a fifth.
    through_the_joint = (P[centres, 2][None, :] - top) + (P[other, 2][:, None] - top)
    return np.min(d / through_the_joint)


@pytest.mark.parametrize("method", ["fmm", "heat"])
@pytest.mark.parametrize("seed", [3])
def test_no_vertex_at_a_slot_is_bridged(method, seed):
    # Family member 3: two bent bars joined by a bridge, slots of 0.7 voxel, turned off the
    # grid axes. At the slot's open end a corner vertex's cell can have no corner it reaches
    # inside the shape (every corner holds its nearest usable voxel's values, from either bar):
    # such vertices took 8% of the path through the bridge. (Members 0 and 25 still have a
    # vertex at 0.69 and 0.25 of it.)
    assert slot_ratio(method, seed) >= 0.75


def test_mvc_keeps_a_forks_slot():
    # Family member 14, a fork with a 0.9-voxel slot. Decimated to 2,000 faces its surface
    # closes the slot, and mean value interpolation on it took 0.2-0.3 of the way round
    # (a leak of 69%); the reduced boundary is refined until it keeps the gap.
    from irbf_core.distances.mvc import CLOSED_GAP_FRACTION, closed_gap_fraction, reduced_boundary
    from irbf_core.shapes import decimate

    V, F, _ = touching_parts(14)
    frame, Vn, grid = unit(V, F)
    U, G = decimate(Vn, F, 2000, closed=True)
    assert closed_gap_fraction(Vn, F, U, G, grid.spacing) > CLOSED_GAP_FRACTION
    BV, BF = reduced_boundary(Vn, F, grid, 2000)
    assert BF.shape[0] > 2000 and closed_gap_fraction(Vn, F, BV, BF, grid.spacing) <= CLOSED_GAP_FRACTION
    assert slot_ratio("mvc", 14) >= 0.75


def lifted_other_tip(V, F, distance, **params):
    base = np.flatnonzero(V[:, 2] < 0.3)
    left = np.flatnonzero((V[:, 2] > 1.45) & (V[:, 0] < 0))
    right = np.flatnonzero((V[:, 2] > 1.45) & (V[:, 0] > 0))
    lift = 0.3
    T = np.eye(4)
    T[1, 3] = lift
    d = Deformer(V, F, IRBFParams(distance=distance, **params))
    d.set_handles([Handle(base), Handle(left, T)])
    d.solve(200)
    U = d.vertices()
    assert np.abs(U[left] - V[left] - [0, lift, 0]).max() < 0.005
    return np.linalg.norm(U[right] - V[right], axis=1).max() / lift


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_interior_distance_keeps_the_other_prong_still(fork, method):
    # The bound: the free prong's tip follows by <= 3% of the lift. Measured at the
    # defaults 2.0% (FMM), 1.2% (Heat), 2.0% (MVC), against 100% with Euclidean distances
    # (benchmarks/isolation.py; docs/distances.md for what it took).
    V, F, *_ = fork
    assert lifted_other_tip(V, F, method) <= 0.03


def test_euclidean_drags_the_other_prong_along(fork):
    V, F, *_ = fork
    assert lifted_other_tip(V, F, "euclidean") > 0.5


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_separate_parts_are_out_of_reach(method):
    a = trimesh.creation.icosphere(subdivisions=3)
    b = trimesh.creation.icosphere(subdivisions=3)
    b.apply_translation([2.5, 0, 0])
    V = np.vstack([a.vertices, b.vertices])
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    frame, Vn, grid = unit(V, F, resolution=48)
    C = Vn[[0]]  # on the first ball
    d = make_interior_distance(method, Vn, F, C, grid=grid)
    other = d(Vn[len(a.vertices):][::20])
    euclid = np.linalg.norm(Vn[len(a.vertices):][::20] - C, axis=1)
    assert np.all(other[:, 0] >= euclid + 0.5 * UNREACHABLE)


def test_every_method_is_registered():
    assert set(DISTANCE_METHODS) == {"euclidean", "fmm", "heat", "mvc"}


@pytest.mark.parametrize("method", VOLUME_METHODS)
def test_a_surface_without_volume_gets_a_shell(method):
    # An open, gently curved sheet (like the survey's bumpy plane): the methods work in a thin
    # shell around it, and distances along a flat-ish sheet stay close to Euclidean.
    n = 40
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n), indexing="ij")
    z = 0.05 * np.sin(2 * x)
    V = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    frame, Vn, grid = unit(V, F)
    assert grid.is_shell
    C = Vn[[0, n * n - 1, n * (n // 2) + n // 2]]
    P = Vn[::7]
    D = make_interior_distance(method, Vn, F, C, grid=grid)(P)
    E = np.linalg.norm(P[:, None] - C[None], axis=2)
    assert np.all(np.isfinite(D))
    far = E > 0.2
    assert np.median(np.abs(D - E)[far] / E[far]) < 0.1


def test_heat_keeps_its_directions_where_the_heat_underflows():
    # A short time step on a fine grid: the heat falls below 1e-300 (and to 0) on the far
    # prong. Normalising the raw gradient there gives NaN or 1e134-long directions (its
    # squared norm underflows), and without a wider solve the far prong's distances are 47%
    # short.
    V, F = tuning_fork(gap=0.02)
    frame, Vn, grid = unit(V, F, 96)
    top_of_left = frame.to_unit(np.array([[-0.135, 0.125, 1.5]]))
    right = V[:, 0] > 0.005
    # On the whole 96-cell grid (43,650 voxels), not the method's coarser one.
    heat = make_interior_distance("heat", Vn, F, top_of_left, grid=grid, time_factor=0.04,
                                  domain=make_domain(grid, Vn, F))
    d = heat(Vn[right])[:, 0] * frame.scale
    through_the_body = (1.5 - 0.25) + 0.27 + (V[right, 2] - 0.25)
    assert np.all(np.isfinite(d))
    assert np.min(d / through_the_body) >= 0.8


def test_the_heat_methods_grid_operators_are_the_edge_differences_and_their_adjoint():
    # The compiled passes against the sparse operators they stand for: per voxel and axis the
    # mean of its edges' differences, normalised, and the divergence as D^T of the edge means.
    from irbf_core.distances.heat import (_axis_neighbours, _difference_operator,
                                          _divergence_kernel, _unit_directions)

    V, F = tuning_fork()
    frame, Vn, grid = unit(V, F, 40)
    D, I, J, A, P = _difference_operator(make_domain(grid, Vn, F))
    n, h = P.shape[0], grid.spacing
    u = np.asfortranarray(np.random.default_rng(1).random((n, 5)) * np.exp(-40 * P[:, :1]))
    neighbours = _axis_neighbours(n, I, J, A)
    X = _unit_directions(u, neighbours, h)
    du = D @ u
    grad = np.zeros((n, 3, u.shape[1]))
    np.add.at(grad, (I, A), du)
    np.add.at(grad, (J, A), du)
    grad /= np.maximum(np.bincount(np.r_[I, J] * 3 + np.r_[A, A], minlength=3 * n), 1).reshape(n, 3, 1)
    assert np.allclose(X, -grad / np.linalg.norm(grad, axis=1, keepdims=True), rtol=1e-12, atol=1e-14)
    assert np.allclose(np.linalg.norm(X, axis=1), 1.0)
    div = np.empty((n, u.shape[1]))
    _divergence_kernel(X, neighbours, -1.0 / h, 1.0 / h, div)
    assert np.array_equal(div, D.T @ (0.5 * (X[I, A] + X[J, A])))


def test_a_closed_surface_samples_its_detours_half_a_voxel_inside():
    ball = trimesh.creation.icosphere(4, radius=0.4)
    V, F = np.asarray(ball.vertices), np.asarray(ball.faces)
    spacing = 0.02
    Q = surface_inset(V, F, spacing)
    depth = 0.4 - np.linalg.norm(Q, axis=1)
    assert np.allclose(depth, SURFACE_INSET * spacing, rtol=0.02)
    # Inward whichever way the faces turn.
    assert np.allclose(surface_inset(V, F[:, ::-1], spacing), Q)
    ids = np.array([5, 17, 400])
    assert np.allclose(surface_inset(V, F, spacing, ids), Q[ids])


def test_the_inset_stays_inside_a_part_thinner_than_a_voxel():
    slab = trimesh.creation.box((1.0, 1.0, 0.008)).subdivide().subdivide().subdivide()
    V, F = np.asarray(slab.vertices), np.asarray(slab.faces)
    Q = surface_inset(V, F, spacing=0.02)
    faces = (np.abs(np.abs(V[:, 2]) - 0.004) < 1e-9) & np.all(np.abs(V[:, :2]) < 0.45, axis=1)
    assert np.all(np.abs(Q[:, 2]) <= 0.004 + 1e-9)
    # On the flat faces: halfway to the other face (the mid-plane), not the half voxel that
    # would cross it.
    assert faces.sum() > 50 and np.allclose(Q[faces, 2], 0.0, atol=1e-6)


def test_an_open_surface_samples_its_detours_at_the_vertices():
    ball = trimesh.creation.icosphere(3, radius=0.4)
    V, F = np.asarray(ball.vertices), np.asarray(ball.faces)[:-5]
    assert np.array_equal(surface_inset(V, F, 0.02), V)


def test_no_inset_point_at_a_sharp_rim_ends_outside():
    # At the rim of a cone's base the normal averaged over the base and the side lies in the
    # base's plane, and the step slides along the surface; 194 of these steps ended outside.
    cone = trimesh.creation.cone(0.3, 1.0, sections=64).subdivide().subdivide()
    V, F = np.asarray(cone.vertices), np.asarray(cone.faces)
    Q = surface_inset(V, F, 0.02)
    moved = np.linalg.norm(Q - V, axis=1) > 0
    assert moved.sum() > 0.5 * V.shape[0]
    assert np.all(winding_number_inside(V, F, Q[moved]))


def test_the_routes_take_every_contact_and_update_the_values_in_place():
    # The entry length into a sphere is the least over all its contacts (the last sphere with
    # contacts included, when spheres after it have none); the way back lowers the voxels of
    # each centre's row in place, through a transposed view too (MVC holds its rows so).
    from irbf_core.distances.grid import _entry_lengths, _route_back

    vb, vi = np.array([0, 0, 1, 1, 1]), np.array([0, 1, 2, 3, 4])
    values = np.array([[5, 4, 3, 2, 1], [1, 9, 9, 9, 9]], dtype=np.float32)
    entry = _entry_lengths(values, vb, vi, np.zeros(5), 3)
    assert entry.tolist() == [[4.0, 1.0, np.inf], [1.0, 9.0, np.inf]]
    base = np.full((5, 2), 10.0)
    D = np.array([[1.0, 2.0, np.inf], [np.inf, np.inf, np.inf]], dtype=np.float32)
    _route_back(base.T, D, vb, vi, np.full(5, 0.5))
    assert base[:, 0].tolist() == [1.5, 1.5, 2.5, 2.5, 2.5]
    assert np.all(base[:, 1] == 10.0)  # a centre that reaches no sphere changes nothing


def test_segments_reach_the_surface_and_never_step_through_it():
    """On a finely meshed capsule in the unit frame, the scale of a grid method's queries:
    segments from inside to the surface's vertices are clear (a hit at the end is the end,
    whichever way the rays are jittered), and short segments from just inside to just
    outside, half a triangle long, are not (what a voxel-long step across a slot's face is)."""
    from conftest import capsule

    V, F = capsule(count=(64, 64))
    V = UnitFrame.of(V).to_unit(V)
    N = trimesh.Trimesh(V, F, process=False).vertex_normals
    rng = np.random.default_rng(3)
    ids = rng.choice(len(V), 400, replace=False)
    edge = np.median(np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1))
    inside = V[ids] - rng.uniform(0.5, 4.0, size=(400, 1)) * edge * N[ids]
    assert segments_clear(V, F, inside, V[ids]).all()
    step = 0.25 * edge * N[ids]
    assert not segments_clear(V, F, V[ids] - step, V[ids] + step).any()
    assert segments_clear(V, F, V[ids] - 2 * step, V[ids] - step).all()


def test_the_visibility_graph_paths_are_scipys_floyd_warshall():
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    from irbf_core.distances.mvc import _floyd_warshall

    rng = np.random.default_rng(3)
    n = 120
    P = rng.normal(size=(n, 3))
    I, J = np.triu_indices(n, 1)
    keep = rng.random(I.size) < 0.08  # sparse enough that many shortest paths have hops
    keep[(I >= 100) | (J >= 100)] = False  # and two parts that do not connect
    length = np.linalg.norm(P[I] - P[J], axis=1) * rng.uniform(0.2, 1.0, I.size)  # not metric
    reference = csgraph.shortest_path(sp.csr_matrix((length[keep], (I[keep], J[keep])), shape=(n, n)),
                                      method="FW", directed=False)
    D = np.full((n, n), np.inf)
    D[I[keep], J[keep]] = D[J[keep], I[keep]] = length[keep]
    np.fill_diagonal(D, 0.0)
    _floyd_warshall(D)
    assert np.array_equal(D, reference)
    assert np.isinf(D[0, 110]) and np.all(D[:100, :100] < np.inf)
    assert np.any(D[I[keep], J[keep]] < length[keep])  # some direct edges were beaten


def test_mean_value_coordinates_of_a_surface_of_two_parts():
    # Each point weighs only its own part's vertices, the weights sum to one and reproduce the
    # point (linear precision), and a point at a vertex or on a face gets that vertex or that
    # face's barycentric weights: every branch of the per-vertex, per-edge kernel.
    from irbf_core.distances.mvc import mvc_weights

    a = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    b = trimesh.creation.box(extents=(1.0, 2.0, 1.5))
    b.apply_translation((4.0, 0.0, 0.0))
    V = np.vstack([a.vertices, b.vertices])
    F = np.vstack([a.faces, b.faces + len(a.vertices)])
    part_of_vertex = np.r_[np.zeros(len(a.vertices), int), np.ones(len(b.vertices), int)]
    rng = np.random.default_rng(7)
    inside_a = rng.normal(size=(40, 3)) * 0.2
    inside_b = (4.0, 0.0, 0.0) + rng.uniform(-0.4, 0.4, size=(40, 3))
    on_face = V[F[len(a.faces) + 3]].mean(axis=0)  # a face of the box
    P = np.vstack([inside_a, inside_b, V[5], on_face])
    part_of_point = np.r_[np.zeros(40, int), np.ones(40, int), 0, 1]
    W = mvc_weights(P, V, F, part_of_point, part_of_vertex[F[:, 0]])
    assert np.allclose(W.sum(axis=1), 1.0)
    assert np.allclose(W @ V, P, atol=1e-9)
    assert np.all(W[part_of_point == 0][:, part_of_vertex == 1] == 0)
    assert np.all(W[part_of_point == 1][:, part_of_vertex == 0] == 0)
    assert W[80, 5] == 1.0 and np.count_nonzero(W[80]) == 1
    assert np.count_nonzero(W[81]) == 3 and np.allclose(W[81][F[len(a.faces) + 3]], 1 / 3)
