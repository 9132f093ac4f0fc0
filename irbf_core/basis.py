"""The IRBF basis: an affine part plus a normalised kernel of interior distance.

Row of a point p (length K = m + 4)::

    beta(p) = [p_x, p_y, p_z, 1, phi_1(p), ..., phi_m(p)]
    phi_j(p) = Phi(d_I(p, c_j)) / sum_l Phi(d_I(p, c_l))

with the paper's inverse multiquadric ``Phi(r) = 1 / sqrt(r^2 + h^2)`` or a Gaussian
``Phi(r) = exp(-(r/h)^2)`` (see :func:`gaussian` for why).

With ``fine_width = f > 0`` every centre carries a second, narrower function: the row is
``[p, 1, phi_1..m(p; h), phi_1..m(p; f h)]`` (:func:`basis_rbf`). The wide block keeps the map
smooth; the narrow one lets the rotation change within a part as thin as a handle region, so
that a part beyond an anchor is not swung round it as a lever (docs/distances.md).

The normalisation makes the phi sum to one (constants reproduced); the affine part makes every
affine map exact: with ``X = [A^T; t^T; 0]``, ``beta(p) @ X = A p + t``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .display import QuantizedRows, quantize_rows
from .distances.euclidean import pairwise_distances
from .errors import IRBFError
from .surface_queries import shared_trees

AFFINE_ROWS = 4


KERNELS = ("gaussian", "imq")


def inverse_multiquadric(r, h):
    """``Phi(r) = 1 / sqrt(r^2 + h^2)`` elementwise (the paper's kernel); regular for ``h > 0``."""
    r = np.asarray(r)
    return 1.0 / np.sqrt(r * r + h * h)


def gaussian(r, h):
    """``Phi(r) = exp(-(r / h)^2)`` elementwise.

    Offered beside the paper's inverse multiquadric because its tails vanish: a part far away
    through the interior gets no weight at all, where the 1/r tail of the inverse multiquadric,
    summed over many centres, keeps giving it a share (measured in docs/distances.md).
    """
    r = np.asarray(r)
    return np.exp(-(r / h) ** 2)


def rbf_kernel(r, h, kernel="gaussian"):
    """The kernel ``Phi`` named ``kernel`` (one of :data:`KERNELS`) at distances ``r``."""
    if kernel == "imq":
        return inverse_multiquadric(r, h)
    if kernel == "gaussian":
        return gaussian(r, h)
    raise IRBFError(f"unknown kernel '{kernel}' (use one of: {', '.join(KERNELS)})")


def normalized_rbf(D, h, dtype=np.float64, kernel="gaussian"):
    """Normalised kernel values ``phi`` (n, m) from distances ``D`` (n, m).

    Rows sum to one. A point whose every centre is out of reach of a Gaussian (all values
    underflow) falls back to its nearest centres, so the normalisation is always defined.
    ``dtype=float32`` halves the memory of a large evaluation matrix.
    """
    if kernel == "gaussian":
        D = np.asarray(D)
        if D.dtype not in (np.float32, np.float64):
            D = D.astype(np.float64)
        Phi = np.empty(D.shape, dtype=np.float64)
        if D.size:
            _normalized_gaussian(D.reshape(-1, D.shape[-1]), float(h) * float(h),
                                 Phi.reshape(-1, D.shape[-1]))
        return Phi.astype(dtype, copy=False)
    Phi = rbf_kernel(np.asarray(D, dtype=np.float64), h, kernel)
    Phi /= Phi.sum(axis=1, keepdims=True)
    return Phi.astype(dtype, copy=False)


@numba.njit(cache=True, error_model="numpy", nogil=True)
def _normalized_gaussian(D, hh, out):
    """Rows of ``exp(-(d^2 - d_min^2) / hh)`` divided by their sum, one pass per row (numpy
    takes seven over the whole array). The shift by the nearest centre gives the same
    normalised rows and never underflows for the nearest centre."""
    n, m = D.shape
    for i in range(n):
        low = np.inf
        for j in range(m):
            d = np.float64(D[i, j])
            if d * d < low:
                low = d * d
        total = 0.0
        for j in range(m):
            d = np.float64(D[i, j])
            e = np.exp(-(d * d - low) / hh)
            out[i, j] = e
            total += e
        for j in range(m):
            out[i, j] /= total


def basis_rbf(D, h, kernel="gaussian", fine_width=0.0, dtype=np.float64, fine_centres=None):
    """The RBF block of a basis row from centre distances ``D`` (n, m): :func:`normalized_rbf`
    at width ``h``, then, when ``fine_width > 0``, the same at ``fine_width * h`` for the
    centres ``fine_centres`` (s,) (all when None); (n, m) or (n, m + s). The wide block sums
    to one; the fine one is normalised over every centre before the others are dropped, so
    each fine function stays as narrow as it is among all of them."""
    wide = normalized_rbf(D, h, dtype=dtype, kernel=kernel)
    if not fine_width:
        return wide
    fine = normalized_rbf(D, h * fine_width, dtype=dtype, kernel=kernel)
    if fine_centres is not None:
        fine = fine[:, fine_centres]
    return np.hstack([wide, fine])


def gap_centres(points, D_points, centers, h, gap, chunk=16384):
    """Centres (s,) int64 beside a gap: for some point within ``h`` of the centre (Euclidean),
    the way through the interior is longer than the straight one by more than ``gap * h``,
    so the two sit on facing sides of a slot, across a thin part's fold, or either side of a
    joint thinner than the kernel. The margin passes over the grid's error beside the centre
    (a few voxels). ``points`` (n, 3), their centre distances ``D_points`` (n, m),
    ``centers`` (m, 3), all in the unit frame; ``chunk`` points at a time."""
    near = np.zeros(len(centers), dtype=bool)
    for s in range(0, len(points), chunk):
        E = pairwise_distances(points[s:s + chunk], centers)
        D = np.asarray(D_points[s:s + chunk], dtype=np.float64)
        near |= np.any((E < h) & (D - E > gap * h), axis=0)
    return np.flatnonzero(near)


def fine_coefficient_rows(basis):
    """Rows (m, K) giving the fine block's coefficients ``a_fine = W[m:] z`` from a basis'
    coefficients; (0, K) for a single-scale basis. A penalty ``fine_lambda |a_fine|^2`` on them
    (a rotation-free term, zero at the identity) keeps the narrow functions for where the wide
    ones cannot follow the pose."""
    K = AFFINE_ROWS + basis.rank
    if not basis.fine_width:
        return np.zeros((0, K))
    m = basis.directions.shape[0] - basis.fine_count
    rows = np.zeros((basis.fine_count, K))
    rows[:, AFFINE_ROWS:] = basis.directions[m:]
    return rows


def irbf_basis(points, D, h, kernel="gaussian"):
    """Full basis rows ``beta`` (n, m + 4) of ``points`` (n, 3) with centre distances ``D`` (n, m)."""
    points = np.asarray(points, dtype=np.float64)
    n = points.shape[0]
    return np.hstack([points, np.ones((n, 1)), normalized_rbf(D, h, kernel=kernel)])


def reduced_rbf_directions(phi_blocks, rank_tol=1e-4):
    """Orthonormal directions of the RBF coefficients that the map can actually express.

    With a smooth kernel (h of the order of the shape) the normalised inverse multiquadrics are
    numerically almost dependent: many coefficient combinations change the map by less than
    rounding, and only ``lambda`` pins them, which leaves the global matrix with a condition
    number near 1e12. We keep the coefficient directions ``a = W z`` whose effect on the given
    points has a singular value above ``rank_tol`` times the largest, and orthogonal to the
    constant vector: constants are the translation ``t`` already, and the minimiser of
    ``lambda ||a||^2`` has zero-mean ``a`` anyway, so that direction costs nothing to drop.

    Parameters
    ----------
    phi_blocks : list of (n_k, m) float arrays
        Normalised RBF rows at the points that matter (vertices, sphere structure points);
        each block is weighted by ``1 / n_k`` so that both count.
    rank_tol : float
        Relative singular value below which a direction is dropped.

    Returns
    -------
    W : (m, r) float64 array
        Orthonormal columns, each orthogonal to ``ones(m)``.
    """
    gram = sum(centered_gram(block) / block.shape[0] for block in phi_blocks)
    return directions_from_gram(gram, rank_tol)


def centered_gram(phi):
    """``(phi P)^T (phi P)`` (m, m) with ``P = I - 11^T/m``: a block's share of the Gram matrix
    of :func:`reduced_rbf_directions`; sums over row chunks, so large blocks can stream."""
    phi = np.asarray(phi, dtype=np.float64)
    centered = phi - phi.mean(axis=1, keepdims=True)
    return centered.T @ centered


def directions_from_gram(gram, rank_tol=1e-4):
    """The directions of :func:`reduced_rbf_directions` from an accumulated Gram matrix."""
    values, vectors = np.linalg.eigh(gram)
    keep = values > (rank_tol ** 2) * values[-1]
    return vectors[:, keep][:, ::-1].copy()


def identity_coefficients(m):
    """Coefficients ``X`` (m + 4, 3) of the identity map."""
    X = np.zeros((m + AFFINE_ROWS, 3))
    X[:3, :3] = np.eye(3)
    return X


def affine_coefficients(T, m):
    """Coefficients (m + 4, 3) of the affine map ``p -> T[:3, :3] p + T[:3, 3]`` (T is 4x4)."""
    T = np.asarray(T, dtype=np.float64)
    X = np.zeros((m + AFFINE_ROWS, 3))
    X[:3, :] = T[:3, :3].T
    X[3, :] = T[:3, 3]
    return X


def evaluate(points, phi, X, exact=True, chunk=65536):
    """Deformed positions ``beta(p) @ X`` (n, 3) from ``points`` (n, 3) and their ``phi`` (n, m).

    The affine part always runs in float64. With ``exact=False`` and a float32 ``phi`` the RBF
    part is one float32 product (half the memory traffic: the per-frame display path, relative
    error about 1e-7 of the displacement); ``exact=True`` upcasts ``phi`` in chunks so that the
    result is float64 throughout (the path for saved meshes and error measurements).
    """
    X = np.asarray(X, dtype=np.float64)
    out = np.asarray(points, dtype=np.float64) @ X[:3] + X[3]
    a = X[AFFINE_ROWS:]
    if not exact or phi.dtype == np.float64:
        out += phi @ a.astype(phi.dtype, copy=False)
        return out
    for s in range(0, phi.shape[0], chunk):
        out[s:s + chunk] += phi[s:s + chunk].astype(np.float64) @ a
    return out


@dataclass
class Basis:
    """The IRBF rows a solve needs, built from a :class:`~irbf_core.precompute.Precomputation`
    for one kernel and width (:func:`build_basis`). Coefficients live in the expressible
    directions ``a = W z`` (:func:`reduced_rbf_directions`); every row here is in z.

    Attributes
    ----------
    h : float
    kernel : str
    directions : (m, r) float64 array
        ``W``.
    G : (3 nb, 4 + r) float64 array
        Rows of the spheres' diameters (plus end minus minus end), three per sphere.
    bending_rows : (3 nb, 4 + r) float64 array
        Rows of the differences of the diameters' midpoints (the rims' bending term,
        :func:`irbf_core.rigidity.bending_rows`).
    rest_edges : (nb, 3, 3) float64 array
        The diameters at rest, ``2 r_b u_i``.
    display_T : (4 + r, n) float32 array or None
        Rows ``[x, y, z, 1, (phi W)^T]`` of every vertex, transposed. None on a proxy.
    display_codes : QuantizedRows or None
        The same rows in 16 bits (:mod:`irbf_core.display`), which every frame's display reads.
    proxy_T : (r, 4 n_p) float32 array or None
        Rows and Jacobian rows of the proxies (:func:`irbf_core.proxy.proxy_rows`), transposed.
    fine_width : float
        Width of the second kernel block over ``h`` (0: one block; :func:`basis_rbf`).
        ``directions`` then has m + s rows, the wide block's first.
    fine_centres : (s,) int64 array or None
        The centres with a fine function (None: all m of them, with ``fine_width``).
    """

    h: float
    kernel: str
    directions: np.ndarray
    G: np.ndarray
    bending_rows: np.ndarray
    rest_edges: np.ndarray
    display_T: np.ndarray = None
    display_codes: QuantizedRows = None
    proxy_T: np.ndarray = None
    fine_width: float = 0.0
    fine_centres: np.ndarray = None

    @property
    def fine_count(self):
        """Number of fine functions (0 without ``fine_width``)."""
        if not self.fine_width:
            return 0
        if self.fine_centres is None:
            return self.directions.shape[0] // 2
        return int(self.fine_centres.size)

    @property
    def rank(self):
        """Number of RBF coefficient directions solved for (``<= m - 1``, ``2 m - 1`` with
        ``fine_width``)."""
        return self.directions.shape[1]


def exact_rows(pre, basis, P, chunk=65536):
    """Reduced RBF rows (k, r) float64 of unit-frame points ``P`` (k, 3), from the distance."""
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    out = np.empty((P.shape[0], basis.rank))
    with shared_trees():  # one build of the surface's trees for every chunk
        for s in range(0, P.shape[0], chunk):
            out[s:s + chunk] = basis_rbf(pre.distance(P[s:s + chunk]), basis.h, basis.kernel,
                                         basis.fine_width,
                                         fine_centres=basis.fine_centres) @ basis.directions
    return out


def build_basis(pre, h, kernel="gaussian", rank_tol=1e-5, chunk=65536, fine_width=0.0,
                fine_gap=0.0):
    """The IRBF rows of a precomputation's structure points and vertices.

    Parameters
    ----------
    pre : Precomputation
    h : float
        Kernel width (unit frame).
    kernel : {"gaussian", "imq"}
    rank_tol : float
        See :func:`reduced_rbf_directions`.
    chunk : int
        Points per block of the vertex rows.
    fine_width : float
        A second kernel block at ``fine_width * h`` (0: none; :func:`basis_rbf`).
    fine_gap : float
        With ``fine_width``: only centres beside a gap this deep, in units of ``h``
        (:func:`gap_centres`), carry a fine function; 0: every centre.

    Returns
    -------
    Basis
    """
    with shared_trees():  # the proxies' distances and rows ask one surface's trees
        return _build_basis(pre, h, kernel, rank_tol, chunk, float(fine_width),
                            float(fine_gap))


def _build_basis(pre, h, kernel, rank_tol, chunk, fine_width, fine_gap):
    from .proxy import proxy_rows
    from .rigidity import bending_rows, rest_edges

    m = pre.m
    plus, minus = pre.structure_points()
    nb = plus.shape[0]
    if pre.proxy is None:
        points, D_points = pre.Vn, pre.D_vertices
    else:
        points = pre.Vn[pre.proxy.ids]
        D_points = pre.distance(points)
    fine_centres = None
    if fine_width and fine_gap:
        fine_centres = gap_centres(points, D_points, pre.centers, h, fine_gap)

    def rbf(D):
        return basis_rbf(D, h, kernel, fine_width, fine_centres=fine_centres)

    phi_plus = rbf(pre.D_plus.reshape(-1, m))
    phi_minus = rbf(pre.D_minus.reshape(-1, m))
    n = points.shape[0]
    chunks = [slice(s, min(s + chunk, n)) for s in range(0, n, chunk)]

    # One chunk (up to 65,536 points) is computed once and serves the Gram matrix and the rows.
    single = rbf(D_points) if len(chunks) == 1 else None

    def phi_points(c):
        return single if single is not None else rbf(D_points[c])

    # The vertex block (on a proxy, the proxies stand for the vertices) streams in chunks:
    # no (n, m) float64 array.
    gram = sum(centered_gram(phi_points(c)) for c in chunks) / n
    gram = gram + centered_gram(phi_plus) / phi_plus.shape[0] \
        + centered_gram(phi_minus) / phi_minus.shape[0]
    W = directions_from_gram(gram, rank_tol)
    # The three diameters carry the rotations; the octahedron's rims reduce to reweighted
    # diameters plus a rotation-free bending term on the diameters' midpoints
    # (irbf_core.rigidity), which the solver folds into its constant matrix.
    rows_plus = np.concatenate([plus, np.ones((nb, 3, 1)), (phi_plus @ W).reshape(nb, 3, -1)], axis=2)
    rows_minus = np.concatenate([minus, np.ones((nb, 3, 1)), (phi_minus @ W).reshape(nb, 3, -1)], axis=2)
    basis = Basis(h=float(h), kernel=kernel, directions=W,
                  G=(rows_plus - rows_minus).reshape(nb * 3, -1),
                  bending_rows=bending_rows(rows_plus, rows_minus).reshape(nb * 3, -1),
                  rest_edges=rest_edges(pre.spheres.radii), fine_width=fine_width,
                  fine_centres=fine_centres)
    if pre.proxy is not None:
        rows = rbf(D_points) @ W
        basis.proxy_T = np.ascontiguousarray(
            proxy_rows(lambda P: exact_rows(pre, basis, P), points, rows).T.astype(np.float32))
        return basis
    display_T = np.empty((AFFINE_ROWS + W.shape[1], n), dtype=np.float32)
    display_T[:3] = points.T
    display_T[3] = 1.0
    for c in chunks:
        display_T[AFFINE_ROWS:, c] = (phi_points(c) @ W).T
    basis.display_T = display_T
    basis.display_codes = quantize_rows(display_T, AFFINE_ROWS)
    return basis
