"""Vertex distance rows made 1-Lipschitz along the mesh's edges, and what that does to a bend.

    python benchmarks/lipschitz_rows.py --meshes elephant.obj,armadillo.obj [--methods fmm,heat]
                                        [--generated quadruped:0,...] [--lower] [--slope 1.5]

A distance from a centre changes along a surface edge by at most the edge's length (the edge
lies in the closed solid). The grid methods' values at the vertices break this, by several edge
lengths where a thin part meets the body. Per mesh and method this prints the largest jump
over an edge (in edge lengths), then the max and 99.9th-percentile edge stretch of the
``bend60`` pose of benchmarks/corpus.py, 200 iterations: with the rows as precomputed, and with
every column replaced by the midpoint of its largest 1-Lipschitz minorant and smallest
majorant on the edge graph (McShane-Whitney; ``--lower``: the minorant; ``--slope k``: the
k-Lipschitz ones, which leave jumps of up to k edge lengths as they are). Only the vertex rows
(display and constraints) change; the structure points keep their distances.
"""

from __future__ import annotations

import argparse
import heapq
import sys

import numba
import numpy as np
import scipy.sparse

#: Columns relaxed per block (bounds the float64 copy of a block to ``BLOCK x n``).
BLOCK = 32


def edge_graph(V, F):
    """The mesh's edge graph in CSR form: (indptr (n + 1,), indices (2e,), lengths (2e,))."""
    from irbf_core.topology import unique_edges

    V = np.asarray(V, dtype=np.float64)
    E = unique_edges(F)
    E = E[E[:, 0] != E[:, 1]]
    length = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    n = V.shape[0]
    A = scipy.sparse.csr_matrix((np.concatenate([length, length]),
                                 (np.concatenate([E[:, 0], E[:, 1]]), np.concatenate([E[:, 1], E[:, 0]]))),
                                shape=(n, n))
    A.sort_indices()
    return A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data.astype(np.float64)


@numba.njit(cache=True)
def _minorant(values, indptr, indices, lengths, slope):
    """``min_u values[u] + path(u, v)`` at every v: Dijkstra seeded with every vertex."""
    n = values.shape[0]
    best = values.copy()
    # Only a vertex that lowers a neighbour starts a path that lowers anything (a path whose
    # first edge lowers nothing is beaten by the same path from that edge's other end).
    heap = [(0.0, 0)]
    heap.pop()
    for v in range(n):
        for k in range(indptr[v], indptr[v + 1]):
            if values[v] + slope * lengths[k] < values[indices[k]]:
                heap.append((values[v], v))
                break
    heapq.heapify(heap)
    while heap:
        d, v = heapq.heappop(heap)
        if d > best[v]:
            continue
        for k in range(indptr[v], indptr[v + 1]):
            u = indices[k]
            du = d + slope * lengths[k]
            if du < best[u]:
                best[u] = du
                heapq.heappush(heap, (du, u))
    return best


@numba.njit(parallel=True, cache=True)
def _midpoint_columns(C, indptr, indices, lengths, lower_only, slope):
    out = np.empty_like(C)
    for j in numba.prange(C.shape[0]):
        low = _minorant(C[j], indptr, indices, lengths, slope)
        if lower_only:
            out[j] = low
        else:
            out[j] = 0.5 * (low - _minorant(-C[j], indptr, indices, lengths, slope))
    return out


def lipschitz_midpoint(D, V, F, lower_only=False, slope=1.0):
    """Each column of ``D`` made 1-Lipschitz along the edges of (V, F) (see the module doc).

    Parameters
    ----------
    D : (n, m) float array
        Distances from m centres to the n vertices.
    V : (n, 3) float array
        The vertices, in the frame of ``D``.
    F : (f, 3) int array
    lower_only : bool
        Return the largest 1-Lipschitz minorant instead of the midpoint.
    slope : float
        Make the columns ``slope``-Lipschitz instead (jumps up to ``slope`` edge lengths stay).

    Returns
    -------
    (n, m) array of D's dtype
    """
    D = np.asarray(D)
    n, m = D.shape
    if n == 0 or m == 0 or np.asarray(F).size == 0:
        return D.copy()
    indptr, indices, lengths = edge_graph(V, F)
    out = np.empty_like(D)
    for s in range(0, m, BLOCK):
        C = np.ascontiguousarray(D[:, s:s + BLOCK].T, dtype=np.float64)
        out[:, s:s + BLOCK] = _midpoint_columns(C, indptr, indices, lengths, lower_only, float(slope)).T
    return out


def lipschitz_violation(D, V, F):
    """Largest ``|D[u, j] - D[v, j]| / |u - v|`` over the edges (u, v) of (V, F) and columns j."""
    from irbf_core.topology import unique_edges

    E = unique_edges(F)
    length = np.linalg.norm(np.asarray(V, dtype=np.float64)[E[:, 0]] - V[E[:, 1]], axis=1)
    E, length = E[length > 0], length[length > 0]
    D = np.asarray(D, dtype=np.float64)
    worst = 0.0
    for s in range(0, E.shape[0], 1 << 17):  # bounds the (edges, m) temporary
        e = E[s:s + (1 << 17)]
        worst = max(worst, float((np.abs(D[e[:, 0]] - D[e[:, 1]]).max(axis=1) / length[s:s + (1 << 17)]).max()))
    return worst


def main():
    from _corpus import load_corpus_mesh, pose, stretch

    from irbf_core import Deformer, IRBFParams

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="elephant.obj,armadillo.obj")
    ap.add_argument("--generated", default="")
    ap.add_argument("--methods", default="fmm,heat")
    ap.add_argument("--lower", action="store_true", help="the minorant instead of the midpoint")
    ap.add_argument("--slope", type=float, default=1.0, help="make the rows this-Lipschitz")
    args = ap.parse_args()
    names = [m for m in args.meshes.split(",") if m] + [g for g in args.generated.split(",") if g]
    print(f"{'mesh':22s} {'method':7s} {'jump':>6s} {'max':>7s} {'p99.9':>6s} {'max fixed':>9s} {'p99.9 fixed':>11s}")
    for name in names:
        V, F, _ = load_corpus_mesh(name)
        handles = pose(V, "bend60")
        for method in args.methods.split(","):
            cells = []
            d = Deformer(V, F, IRBFParams(distance=method))
            jump = lipschitz_violation(d.pre.D_vertices, d.pre.Vn, F)
            for fixed in (False, True):
                if fixed:
                    d.pre.D_vertices = lipschitz_midpoint(d.pre.D_vertices, d.pre.Vn, F, args.lower, args.slope)
                    d._build("basis")
                d.reset_pose()
                d.set_handles(handles)
                d.solve(200)
                cells += list(stretch(V, d.vertices(), F))
            print(f"{name:22s} {method:7s} {jump:6.2f} {cells[0]:7.2f} {cells[1]:6.2f} {cells[2]:9.2f} {cells[3]:11.2f}",
                  flush=True)


if __name__ == "__main__":
    sys.exit(main())
