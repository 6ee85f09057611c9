"""The glass mesh (trimesh) in the work frame W: loading with units, projecting 2D points onto the surface
along a direction, and smooth surface normals oriented to the bead side.

Ray casting finds the triangle (trimesh's ray engine: Embree through embreex when installed, else its
rtree-based one); the hit point and barycentric coordinates are then recomputed in float64 from the
triangle, so the point lies on the mesh to round-off even though Embree works in single precision.
Normals interpolate per-corner normals that average only the faces meeting at a vertex within a crease
angle, so the glass rim's side faces do not bend the normals of the top surface near the edge.
"""

from __future__ import annotations

import os

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from .._arrays import Array
from ..errors import InputError
from ..meshes import read_mesh
from .dxf import UNIT_NAMES

__all__ = ["GlassMesh", "ProjectionMiss"]


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


class ProjectionMiss(InputError):
    """The projection of some path points along the direction does not meet the glass mesh.

    ``where`` holds the 2D points (m) that missed.
    """

    def __init__(self, message: str, where: Array, **kw) -> None:
        self.where = where
        super().__init__(message, **kw)


class GlassMesh:
    """A triangle mesh of the glass in W (metres) with projection and smooth normals.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        In the work frame, metres.
    crease_angle_deg : float
        Faces meeting at a vertex at a larger angle than this do not share a smooth normal.
    name : str
        For messages (the file name).
    """

    def __init__(self, mesh: trimesh.Trimesh, *, crease_angle_deg: float = 30.0, name: str = "mesh") -> None:
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError("the glass mesh has no triangles", path=name)
        self.mesh = mesh
        self.name = name
        self.cos_crease = float(np.cos(np.deg2rad(crease_angle_deg)))
        self._diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        *,
        units: str | float = "m",
        T_work_mesh: ArrayLike | None = None,
        crease_angle_deg: float = 30.0,
    ) -> GlassMesh:
        """Load STL, OBJ, PLY, glTF/GLB, OFF (anything trimesh reads); scenes are merged into one mesh.

        Parameters
        ----------
        units : str or float
            Unit of the file's coordinates ('m', 'mm', ...) or metres per unit; mesh files carry no unit.
        T_work_mesh : array_like, shape (4, 4), optional
            Pose of the mesh's frame in W (applied after scaling to metres).
        """
        path = os.fspath(path)
        if isinstance(units, str):
            if units.lower() not in UNIT_NAMES:
                raise InputError(
                    f"unknown unit {units!r}; use one of {', '.join(UNIT_NAMES)}", field="mesh_units"
                )
            scale = UNIT_NAMES[units.lower()]
        else:
            scale = float(units)
        # Read and checked by hp6glue.meshes (file checks, trimesh's errors as InputError, validation);
        # vertices merged here for the corner normals.
        v, t = read_mesh(path, scale)
        mesh = trimesh.Trimesh(vertices=v, faces=t, process=True)
        if T_work_mesh is not None:
            mesh.apply_transform(np.asarray(T_work_mesh, dtype=np.float64))
        return cls(mesh, crease_angle_deg=crease_angle_deg, name=path)

    # ---- normals ------------------------------------------------------------------------------------

    def corner_normals(self, faces: ArrayLike) -> Array:
        """Smooth normals at the three corners of ``faces`` (K,), shape (K, 3, 3), on each face's side.

        Each corner averages (weighted by the corner angle) the normals of the faces around that vertex
        that are within the crease angle of the face itself; faces wound the other way are flipped first.
        """
        m = self.mesh
        f = np.asarray(faces, dtype=np.int64)
        fn = m.face_normals
        vf = m.vertex_faces  # (V, D) padded with -1
        verts = m.faces[f]  # (K, 3)
        nb = vf[verts]  # (K, 3, D)
        valid = nb >= 0
        nbc = np.where(valid, nb, 0)
        nbn = fn[nbc]  # (K, 3, D, 3)
        own = fn[f][:, None, None, :]
        dot = np.sum(nbn * own, axis=-1)
        sign = np.where(dot < 0.0, -1.0, 1.0)
        keep = valid & (np.abs(dot) >= self.cos_crease)
        pos = np.argmax(m.faces[nbc] == verts[:, :, None, None], axis=-1)  # corner of v in the neighbour
        w = m.face_angles[nbc, pos] * keep * sign
        cn = np.sum(w[..., None] * nbn, axis=2)
        return _unit(cn)

    def normals_at(self, faces: ArrayLike, bary: ArrayLike, toward: ArrayLike) -> Array:
        """Interpolated smooth normals (K, 3) at barycentric ``bary`` (K, 3) in ``faces``, flipped to have a
        positive component along ``toward`` (3,) or (K, 3)."""
        # Many samples share a face: compute each face's corner normals once.
        uniq, inverse = np.unique(np.asarray(faces, dtype=np.int64), return_inverse=True)
        cn = self.corner_normals(uniq)[inverse.ravel()]
        n = _unit(np.einsum("kc,kcj->kj", np.asarray(bary), cn))
        flip = np.sum(n * np.asarray(toward), axis=-1) < 0.0
        n[flip] *= -1.0
        return n

    # ---- projection ---------------------------------------------------------------------------------

    def project(
        self, xy: ArrayLike, direction: ArrayLike = (0.0, 0.0, -1.0)
    ) -> tuple[Array, Array, NDArray[np.int64]]:
        """Project points of the DXF plane onto the glass along ``direction``.

        The line through ``(x, y, 0)`` along the direction meets the surface first coming from the bead side
        (against the direction), so for a glass of some thickness the bead-side face is hit.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Points in the x-y plane of W (m).
        direction : array_like, shape (3,)
            Projection direction, from the bead side into the glass (default -z).

        Returns
        -------
        points : ndarray, shape (N, 3)
            On the mesh (NaN where missed).
        normals : ndarray, shape (N, 3)
            Unit normals pointing against ``direction`` (NaN where missed).
        faces : ndarray of int, shape (N,)
            Triangle index, -1 where the line misses the mesh.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        d = _unit(np.asarray(direction, dtype=np.float64).reshape(3))
        base = np.column_stack((xy, np.zeros(xy.shape[0])))
        centre = self.mesh.bounds.mean(axis=0)
        back = self._diag + np.abs((base - centre) @ d) + 1.0
        origins = base - back[:, None] * d
        dirs = np.broadcast_to(d, origins.shape).copy()
        faces = np.asarray(self.mesh.ray.intersects_first(origins, dirs), dtype=np.int64)
        pts = np.full_like(origins, np.nan)
        nrm = np.full_like(origins, np.nan)
        hit = faces >= 0
        if hit.any():
            f = faces[hit]
            tri = self.mesh.triangles[f]
            fn = self.mesh.face_normals[f]
            o = origins[hit]
            den = fn @ d
            t = np.einsum("ij,ij->i", tri[:, 0] - o, fn) / np.where(np.abs(den) > 1e-15, den, 1e-15)
            p = o + t[:, None] * d
            bary = trimesh.triangles.points_to_barycentric(tri, p)
            # Round-off can put the point a hair outside its triangle; clamp and renormalise.
            bary = np.clip(bary, 0.0, None)
            bary /= bary.sum(axis=1, keepdims=True)
            pts[hit] = p
            nrm[hit] = self.normals_at(f, bary, -d)
        return pts, nrm, faces

    def closest(self, points: ArrayLike, toward: ArrayLike) -> tuple[Array, Array, NDArray[np.int64]]:
        """Nearest points on the mesh (K, 3), their smooth normals oriented along ``toward``, and faces."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q, _, f = trimesh.proximity.closest_point(self.mesh, p)
        f = np.asarray(f, dtype=np.int64)
        bary = trimesh.triangles.points_to_barycentric(self.mesh.triangles[f], q)
        bary = np.clip(bary, 0.0, None)
        bary /= bary.sum(axis=1, keepdims=True)
        return q, self.normals_at(f, bary, toward), f
