"""Anything that can be posed: a triangle mesh, a point cloud or a tetrahedral mesh.

Each kind comes with the points that are posed and the support surface whose inside the
pipeline fills (:mod:`irbf_core.precompute`)::

    kind     posed points        support surface                     written back as
    mesh     its vertices        the mesh itself (decimated if huge) a mesh (OBJ PLY OFF STL GLB)
    cloud    its points          the surface the points enclose      a cloud, normals turned
    volume   every tet vertex    the tetrahedra's boundary           the same tetrahedra

>>> obj = load_object("scan.ply")                  # doctest: +SKIP
>>> d = deformer_for(obj)                          # doctest: +SKIP
>>> d.set_handles(...); d.solve(50)                # doctest: +SKIP
>>> save_object("posed.ply", obj, d)               # doctest: +SKIP
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .cloud_io import CLOUD_EXTENSIONS, CloudFile, has_faces, read_cloud, write_cloud
from .errors import IRBFError
from .mesh_io import MESH_EXTENSIONS, load_mesh, save_mesh
from .volume_io import (VOLUME_EXTENSIONS, VolumeFile, boundary_triangles, compact_surface,
                        read_volume_mesh, tet_volumes, write_volume_mesh)

KINDS = ("mesh", "cloud", "volume")
#: Every extension an object is read from.
OBJECT_EXTENSIONS = tuple(dict.fromkeys(MESH_EXTENSIONS + CLOUD_EXTENSIONS + VOLUME_EXTENSIONS))


@dataclass
class PoseObject:
    """Something to pose, as loaded.

    Attributes
    ----------
    kind : {"mesh", "cloud", "volume"}
    points : (n, 3) float64 array
        What is posed: mesh vertices, cloud points or tetrahedron vertices, in the file's order.
    faces : (f, 3) int64 array
        Triangles into ``points`` to draw: the mesh's, the tetrahedra's boundary, none (0, 3)
        for a cloud.
    support : (Vs (s, 3), Fs (t, 3)) or None
        The surface whose inside is filled; None: the mesh itself.
    normals : (n, 3) float64 array or None
        A cloud's outward unit normals (from the file, or estimated and oriented).
    normals_estimated : bool
        True when the file had no normals.
    tets : (t, 4) int64 array or None
    source : CloudFile, VolumeFile or None
        What the file held besides, to write back.
    path : str
    """

    kind: str
    points: np.ndarray
    faces: np.ndarray
    support: tuple = None
    normals: np.ndarray = None
    normals_estimated: bool = False
    tets: np.ndarray = None
    source: object = None
    path: str = ""

    @property
    def surface(self):
        """The support surface ``(V, F)`` (user's frame)."""
        return (self.points, self.faces) if self.support is None else self.support

    def describe(self):
        """A few words for a status line: ``"43243 points (normals estimated)"``."""
        n = self.points.shape[0]
        if self.kind == "cloud":
            return f"{n} points" + (" (normals estimated)" if self.normals_estimated else "")
        if self.kind == "volume":
            return f"{n} vertices, {self.tets.shape[0]} tetrahedra"
        return f"{n} vertices"


def object_kind(path):
    """``"mesh"``, ``"cloud"`` or ``"volume"``: what the file at ``path`` holds, by its
    extension and, for PLY, OBJ and OFF, by whether it has faces."""
    path = Path(path)
    ext = path.suffix.lower().lstrip(".")
    if ext in VOLUME_EXTENSIONS:
        return "volume"
    if ext == "xyz":
        return "cloud"
    if ext in CLOUD_EXTENSIONS and path.is_file() and path.stat().st_size > 0 and not has_faces(path):
        return "cloud"
    return "mesh"


def _check_content(path):
    """A text or tagged file whose content is another format than its extension: one line
    that says so (:func:`~irbf_core.mesh_io.check_format_matches_extension`)."""
    from .mesh_io import check_format_matches_extension

    ext = path.suffix.lower().lstrip(".")
    if ext in ("obj", "off", "ply") and path.is_file() and path.stat().st_size > 0:
        check_format_matches_extension(path, ext)


def load_object(path, support_resolution=None):
    """Read a mesh, a point cloud or a tetrahedral mesh, with its support surface.

    Parameters
    ----------
    path : str or os.PathLike
        OBJ, PLY, OFF, STL, GLB (a mesh; PLY, OBJ, OFF without faces and XYZ are clouds), or
        MESH, MSH, VTK, VTU (tetrahedra).
    support_resolution : int or None
        Grid cells along the longest side for a cloud's surface
        (:data:`irbf_core.pointcloud.SUPPORT_RESOLUTION` by default).

    Returns
    -------
    PoseObject

    Raises
    ------
    IRBFError
        One line naming the file and the problem.
    """
    path = Path(path)
    if not path.exists():
        raise IRBFError(f"{path}: no such file")
    if path.is_dir():
        raise IRBFError(f"{path}: is a folder, not a mesh file")
    ext = path.suffix.lower().lstrip(".")
    if ext not in OBJECT_EXTENSIONS:
        raise IRBFError(f"{path}: unsupported extension '.{ext}' (use one of: "
                        + ", ".join("." + e for e in OBJECT_EXTENSIONS) + ")")
    _check_content(path)  # before the cloud/mesh test reads it
    kind = object_kind(path)
    if kind == "volume":
        return volume_object(read_volume_mesh(path), str(path))
    if kind == "cloud":
        return cloud_object(read_cloud(path), str(path), support_resolution)
    V, F = load_mesh(path)
    return PoseObject("mesh", V, F, path=str(path))


def load_attachment(path):
    """Read an object that rides along (:mod:`irbf_core.attach`): a mesh, a cloud or
    tetrahedra, without a support surface (nothing is filled); a cloud keeps the normals its
    file has, unit length, or has none."""
    path = Path(path)
    if not path.exists():
        raise IRBFError(f"{path}: no such file")
    _check_content(path)  # before the cloud/mesh test reads it
    kind = object_kind(path)
    if kind == "volume":
        volume = read_volume_mesh(path)
        return PoseObject("volume", volume.points, boundary_triangles(volume.tets),
                          tets=volume.tets, source=volume, path=str(path))
    if kind == "cloud":
        from .pointcloud import check_points

        cloud = read_cloud(path)
        P = check_points(cloud.points, str(path))
        N = cloud.normals
        if N is not None:
            length = np.linalg.norm(N, axis=1, keepdims=True)
            N = N / np.where(length > 0, length, 1.0)
        return PoseObject("cloud", P, np.zeros((0, 3), dtype=np.int64), normals=N,
                          source=cloud, path=str(path))
    V, F = load_mesh(path)
    return PoseObject("mesh", V, F, path=str(path))


def cloud_object(cloud, name="point cloud", support_resolution=None):
    """A :class:`PoseObject` of a :class:`~irbf_core.cloud_io.CloudFile`: normals from the
    file (turned outwards where the winding number says they point in) or estimated and
    oriented, and the surface the points enclose. Coincident points share their normal."""
    from . import pointcloud as pc

    P = pc.check_cloud(cloud.points, name)
    U, inverse = pc.unique_points(P)
    A = pc.point_areas(U)
    N = None
    if cloud.normals is not None:
        N = np.asarray(cloud.normals, dtype=np.float64)
        length = np.linalg.norm(N, axis=1)
        if np.all(np.isfinite(length)) and length.min() > 0:
            first = np.full(U.shape[0], -1)
            first[inverse[::-1]] = np.arange(P.shape[0])[::-1]
            N = pc.orient_outwards(U, (N / length[:, None])[first], A)
        else:
            N = None  # zero or NaN normals: estimated instead
    estimated = N is None
    if estimated:
        N = pc.oriented_normals(U)
    resolution = pc.SUPPORT_RESOLUTION if support_resolution is None else int(support_resolution)
    support = pc.support_surface(U, N, A, resolution, name=name)
    return PoseObject("cloud", P, np.zeros((0, 3), dtype=np.int64), support=support,
                      normals=N[inverse], normals_estimated=estimated, source=cloud, path=name)


def points_object(P, normals=None, name="point cloud", support_resolution=None):
    """A cloud :class:`PoseObject` of points ``P`` (n, 3) (and normals (n, 3)) in memory."""
    P = np.asarray(P, dtype=np.float64)
    cloud = CloudFile(P, None if normals is None else np.asarray(normals, dtype=np.float64), "xyz",
                      {"columns": np.zeros((P.shape[0], 0))})
    return cloud_object(cloud, name, support_resolution)


def volume_object(volume: VolumeFile, name="volume mesh"):
    """A :class:`PoseObject` of tetrahedra: every vertex posed, the boundary as support."""
    from .mesh_io import validate_mesh

    B = boundary_triangles(volume.tets)
    if B.shape[0] == 0:
        raise IRBFError(f"{name}: the tetrahedra have no boundary")
    Vs, Fs, _ = compact_surface(volume.points, B)
    Vs, Fs = validate_mesh(Vs, Fs, name=name)
    return PoseObject("volume", volume.points, B, support=(Vs, Fs), tets=volume.tets,
                      source=volume, path=name)


def deformer_for(obj, params=None, progress=None, density=None, cache=False):
    """The :class:`~irbf_core.Deformer` of a :class:`PoseObject` (handles index its points)."""
    from .deformer import Deformer

    if obj.kind == "mesh":
        return Deformer(obj.points, obj.faces, params, progress, density, cache)
    return Deformer(obj.points, None, params, progress, density, cache, support=obj.support)


def posed_normals(deformer, points, normals):
    """Normals (k, 3) at ``points`` (k, 3) after the map: ``J^-T n``, normalised (a normal
    where the map is singular keeps its direction turned by ``J``)."""
    N = np.asarray(normals, dtype=np.float64)
    J = deformer.jacobians(points)
    turned = np.einsum("kji,kj->ki", np.linalg.inv(J + 0.0), N) if N.size else N
    bad = ~np.all(np.isfinite(turned), axis=1)
    if bad.any():
        turned[bad] = np.einsum("kij,kj->ki", J[bad], N[bad])
    length = np.linalg.norm(turned, axis=1, keepdims=True)
    return turned / np.where(length > 0, length, 1.0)


def save_object(path, obj, points, normals=None, overwrite=True):
    """Write ``obj`` with posed ``points`` (n, 3) (and a cloud's posed ``normals``) in the
    format of ``path``'s extension: a mesh as a mesh, a cloud as a cloud (its other
    attributes kept in its own format), a tetrahedral mesh with its cells."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise IRBFError(f"{path}: exists already; choose another name or allow overwriting")
    if obj.kind == "mesh":
        return save_mesh(path, points, obj.faces)
    if obj.kind == "cloud":
        return write_cloud(path, points, normals, obj.source)
    ext = path.suffix.lower().lstrip(".")
    if ext in VOLUME_EXTENSIONS:
        return write_volume_mesh(path, points, obj.source)
    return save_mesh(path, points, obj.faces)  # the boundary only, as a surface


def shape_ratios(obj, rest, posed, deformer=None):
    """How much a pose keeps the object's size: ``{"volume_ratio", "area_ratio"}``.

    The volume of a tetrahedral mesh is the sum of its tetrahedra; a closed mesh's is that of
    its surface; a cloud's is that of its support surface, posed by the map (``deformer``);
    a flat or open shape has no volume (None) and gives the ratio of its area. Never divides
    by zero: a ratio of a zero rest measure is None.
    """
    from .flat import is_flat
    from .metrics import signed_volume
    from .volume import surface_area

    def ratio(a, b):
        return float(b / a) if abs(a) > 0 and np.isfinite(a) and np.isfinite(b) else None

    if obj.kind == "volume":
        return {"volume_ratio": ratio(tet_volumes(rest, obj.tets).sum(), tet_volumes(posed, obj.tets).sum()),
                "area_ratio": None}
    if obj.kind == "cloud":
        if deformer is None:
            return {"volume_ratio": None, "area_ratio": None}
        Vs, Fs = obj.support
        rest, posed, F = Vs, deformer.evaluate(Vs), Fs
    else:
        F = obj.faces
    area = ratio(surface_area(rest, F), surface_area(posed, F))
    if is_flat(rest):
        return {"volume_ratio": None, "area_ratio": area}
    scale = float(np.linalg.norm(np.ptp(rest, axis=0))) ** 3
    v0 = signed_volume(rest, F)
    if abs(v0) <= 1e-9 * scale:
        return {"volume_ratio": None, "area_ratio": area}
    return {"volume_ratio": ratio(v0, signed_volume(posed, F)), "area_ratio": area}
