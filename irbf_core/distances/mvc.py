"""Interior distance from barycentric coordinates (Rustamov, Lipman & Funkhouser 2009).

1. A reduced boundary: the surface of the (slit-aware) voxel interior by marching cubes,
   decimated to about ``boundary_faces`` triangles. It is closed and manifold whatever the
   input was (open, several parts), which mean value coordinates need.
2. A boundary distance between its vertices: shortest paths in the visibility graph (two
   vertices are joined when the segment between them stays inside), i.e. interior geodesics
   restricted to the boundary.
3. An embedding ``f_i`` of the boundary vertices by classical MDS of those distances.
4. Its extension inside with 3D mean value coordinates (Ju, Schaefer & Warren 2005):
   ``F(p) = sum_i lambda_i(p) f_i``, and ``d_I(p, q) = ||F(p) - F(q)||``.

MVC reproduce linear functions, so in a convex solid (where the boundary distance is Euclidean
and MDS returns the positions) the result is exactly the Euclidean distance.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..errors import IRBFError
from ..topology import connected_parts
from .euclidean import pairwise_distances
from .grid import UNREACHABLE, VoxelDomain, grid_with_at_most, make_domain

_EPS = 1e-9


def mean_value_coordinates(P, V, F, chunk=128):
    """3D mean value coordinates of points with respect to a closed triangle mesh.

    Parameters
    ----------
    P : (n, 3) float64 array
    V : (nv, 3) float64 array
    F : (nf, 3) int array
        A closed surface.
    chunk : int
        Points per vectorised block (memory ~ chunk * nf * 100 bytes).

    Returns
    -------
    (n, nv) float64 array
        Rows sum to one and reproduce linear functions: ``lambda @ V == P``.
    """
    P = np.asarray(P, dtype=np.float64)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    nv, nf = V.shape[0], F.shape[0]
    T = V[F]  # (nf, 3, 3)
    scatter = sp.csr_matrix((np.ones(3 * nf), (np.arange(3 * nf), F.reshape(-1))), shape=(3 * nf, nv))
    out = np.empty((P.shape[0], nv))
    nxt, prv = [1, 2, 0], [2, 0, 1]
    for s in range(0, P.shape[0], chunk):
        x = P[s:s + chunk]
        U = T[None] - x[:, None, None, :]               # (c, nf, 3, 3)
        d = np.linalg.norm(U, axis=3)                   # (c, nf, 3)
        at_vertex = d < _EPS
        d = np.maximum(d, _EPS)
        u = U / d[..., None]
        l = np.linalg.norm(u[:, :, nxt] - u[:, :, prv], axis=3)
        theta = 2.0 * np.arcsin(np.clip(l / 2.0, 0.0, 1.0))
        h = theta.sum(axis=2) / 2.0                     # (c, nf)
        sin_t = np.sin(theta)
        on_face = np.pi - h < 1e-7
        with np.errstate(divide="ignore", invalid="ignore"):
            c = (2.0 * np.sin(h)[..., None] * np.sin(h[..., None] - theta)
                 / (sin_t[:, :, nxt] * sin_t[:, :, prv])) - 1.0
            # det(u) as the triple product u0 . (u1 x u2): LAPACK per 3x3 took 2.5 s here.
            sign = np.sign(np.einsum("cfk,cfk->cf", u[:, :, 0], np.cross(u[:, :, 1], u[:, :, 2])))[..., None]
            s_ = sign * np.sqrt(np.maximum(1.0 - c * c, 0.0))
            w = ((theta - c[:, :, nxt] * theta[:, :, prv] - c[:, :, prv] * theta[:, :, nxt])
                 / (d * sin_t[:, :, nxt] * s_[:, :, prv]))
        coplanar = np.any(np.abs(s_) <= _EPS, axis=2)   # x in the plane, outside the triangle
        w = np.where((coplanar & ~on_face)[..., None], 0.0, w)
        # x on a triangle: barycentric weights of that triangle only.
        bary = sin_t * d[:, :, prv] * d[:, :, nxt]
        w = np.where(on_face[..., None], bary, w)
        w = np.where(np.isfinite(w), w, 0.0)
        W = (scatter.T @ w.reshape(w.shape[0], -1).T).T  # (c, nv)
        special = on_face.any(axis=1) | at_vertex.any(axis=(1, 2))
        if special.any():
            for r in np.flatnonzero(special):
                row = np.zeros(nv)
                if at_vertex[r].any():
                    f, k = np.argwhere(at_vertex[r])[0]
                    row[F[f, k]] = 1.0
                else:
                    f = np.flatnonzero(on_face[r])[0]
                    row[F[f]] = bary[r, f]
                W[r] = row
        out[s:s + chunk] = W / W.sum(axis=1, keepdims=True)
    return out


def reduced_boundary(domain, boundary_faces):
    """Closed surface (V, F) of the usable voxels, decimated to about ``boundary_faces``."""
    import igl
    from skimage.measure import marching_cubes

    g = domain.grid
    volume = np.pad(domain.usable.astype(np.float64), 1)
    mv, mf, _, _ = marching_cubes(volume, 0.5)
    mv = (mv - 1.0) * g.spacing + g.origin
    mf = mf[:, ::-1].astype(np.int64)  # outward orientation
    if mf.shape[0] > boundary_faces:
        try:
            U, G, _, _ = igl.decimate(mv, mf, int(boundary_faces))
            if G.shape[0] >= 4:
                return np.asarray(U), np.asarray(G, dtype=np.int64)
        except Exception:  # decimation refuses some non-manifold corner cases: keep the full one
            pass
    return mv, mf


def visibility_distances(BV, BF, samples=6, inside_threshold=0.4):
    """All-pairs shortest paths (nb, nb) through the segments between boundary vertices that
    stay inside the surface (BV, BF); ``inf`` between parts that do not connect."""
    import igl

    n = BV.shape[0]
    I, J = np.triu_indices(n, 1)
    ts = (np.arange(samples) + 1.0) / (samples + 1.0)
    visible = np.ones(I.size, dtype=bool)
    step = 200000
    for s in range(0, I.size, step):
        a, b = BV[I[s:s + step]], BV[J[s:s + step]]
        Q = (a[:, None] + ts[None, :, None] * (b - a)[:, None]).reshape(-1, 3)
        w = igl.fast_winding_number(BV, BF, Q).reshape(-1, samples)
        # Segments along the surface see w = 0.5: the lenient threshold keeps them; a gap
        # between parts gives w near 0.
        visible[s:s + step] = np.all(np.abs(w) > inside_threshold, axis=1)
    length = np.linalg.norm(BV[I] - BV[J], axis=1)
    G = sp.csr_matrix((length[visible], (I[visible], J[visible])), shape=(n, n))
    return csgraph.shortest_path(G, method="D", directed=False)


def mds_embedding(D, max_dims=32, rel_tol=1e-6):
    """Classical MDS of a distance matrix (n, n) with finite entries: (n, k) coordinates."""
    n = D.shape[0]
    J = np.eye(n) - 1.0 / n
    B = -0.5 * J @ (D * D) @ J
    values, vectors = np.linalg.eigh(B)
    order = np.argsort(values)[::-1][:max_dims]
    values, vectors = values[order], vectors[:, order]
    keep = values > rel_tol * values[0]
    return vectors[:, keep] * np.sqrt(values[keep])


class MVCDistance:
    """Interior distance by barycentric embedding (see the module docstring).

    Parameters
    ----------
    V, F : the surface in the unit frame.
    centers : (m, 3) float64 array
    grid : InteriorGrid
    progress : callable or None
    boundary_faces : int
        Size of the reduced boundary.
    max_voxels : int
        The embedding is evaluated on the voxels of a grid with at most this many inside
        voxels (coarser than the main grid when needed) and interpolated from there.
    """

    name = "mvc"

    def __init__(self, V, F, centers, grid=None, progress=None, boundary_faces=1500,
                 max_voxels=6000):
        if grid is None:
            raise IRBFError("mvc needs the interior grid")
        # MVC cost grows with voxels x boundary faces: a coarser grid of its own.
        grid = grid_with_at_most(grid, V, F, max_voxels)
        self.domain = d = make_domain(grid, V, F)
        BV, BF = reduced_boundary(d, boundary_faces)
        if progress is not None:
            progress(0.05)
        # Parts of the reduced boundary: each part is embedded on its own, and parts are set
        # UNREACHABLE apart along extra axes.
        part_of_vertex = connected_parts(BV.shape[0], BF)
        n_parts = int(part_of_vertex.max()) + 1
        D = visibility_distances(BV, BF)
        if progress is not None:
            progress(0.25)
        blocks, dims = [], 0
        for k in range(n_parts):
            idx = np.flatnonzero(part_of_vertex == k)
            Dk = D[np.ix_(idx, idx)]
            Dk = np.where(np.isfinite(Dk), Dk, Dk[np.isfinite(Dk)].max(initial=0.0) * 2.0)
            Ek = mds_embedding(Dk)
            blocks.append((idx, Ek))
            dims = max(dims, Ek.shape[1])
        f = np.zeros((BV.shape[0], dims + (n_parts if n_parts > 1 else 0)))
        for k, (idx, Ek) in enumerate(blocks):
            f[np.ix_(idx, np.arange(Ek.shape[1]))] = Ek
            if n_parts > 1:
                f[idx, dims + k] = UNREACHABLE / np.sqrt(2.0)
        # Evaluated on the usable voxels only (inside the reduced boundary, where MVC
        # interpolate); VoxelDomain.fill_from_usable gives the other active voxels.
        P = d.grid.voxel_centers(d.active_ijk[d.usable_mask_compact()])

        if n_parts > 1:
            # The part of the nearest boundary vertex: unambiguous, where a winding number is
            # not for voxels that decimation left just outside the reduced boundary.
            from scipy.spatial import cKDTree

            part_of_point = part_of_vertex[cKDTree(BV).query(P)[1]]
        else:
            part_of_point = np.zeros(P.shape[0], dtype=np.int64)
        embedding = np.empty((P.shape[0], f.shape[1]))
        for k in range(n_parts):
            rows = np.flatnonzero(part_of_point == k)
            faces = BF[part_of_vertex[BF[:, 0]] == k]
            used = np.unique(faces)
            local = np.full(BV.shape[0], -1, dtype=np.int64)
            local[used] = np.arange(used.size)
            for s in range(0, rows.size, 2048):
                r = rows[s:s + 2048]
                lam = mean_value_coordinates(P[r], BV[used], local[faces])
                embedding[r] = lam @ f[used]
                if progress is not None:
                    progress(0.25 + 0.7 * min(1.0, (s + r.size) / max(P.shape[0], 1)))
        self.fields = d.fill_from_usable(embedding.T)  # (k, na)
        self.centers = np.asarray(centers, dtype=np.float64)
        self.center_embedding = d.sample(self.fields, self.centers, grow=False)
        self.boundary = (BV, BF)
        if progress is not None:
            progress(1.0)

    def __call__(self, points):
        """Distances (n, m) from every centre to ``points`` (n, 3)."""
        return pairwise_distances(self.domain.sample(self.fields, points, grow=False),
                                  self.center_embedding)

    def to_arrays(self):
        """The distance as a dict of arrays (for the cache; the reduced boundary is not kept)."""
        return {"centers": self.centers, "fields": self.fields,
                "center_embedding": self.center_embedding, **self.domain.to_arrays()}

    @classmethod
    def from_arrays(cls, arrays, surface=None):
        """Inverse of :meth:`to_arrays`; ``surface`` as for the grid methods."""
        obj = cls.__new__(cls)
        obj.centers = np.asarray(arrays["centers"], dtype=np.float64)
        obj.domain = VoxelDomain.from_arrays(arrays, surface)
        obj.fields = np.asarray(arrays["fields"])
        obj.center_embedding = np.asarray(arrays["center_embedding"], dtype=np.float64)
        obj.boundary = None
        return obj
