"""Signed distance to a watertight object template: built once per mesh, queried vectorised.

Convention: ``sdf(p) < 0`` inside the object, ``> 0`` outside, ``|sdf(p)|`` is the Euclidean distance
from ``p`` to the surface. Everything here is in template units (metres at scale 1); the world
wrapper :func:`world_signed_distance` handles the object pose and uniform scale.

How a value is obtained:

* **Exact path** (:meth:`ObjectSDF.exact`): the triangles of the ``k`` nearest dense surface samples
  are the candidates; the closest point on each (``trimesh.triangles.closest_point``) gives the
  distance; the sign is the side of the angle-weighted pseudonormal of the closest feature (face,
  edge or vertex; Baerentzen & Aanaes 2005), which is correct for closed, consistently oriented
  meshes. The distance is exact whenever the closest triangle is among the candidates (always for a
  point over a face that carries samples; otherwise off by at most the sample spacing).
* **Filter** (:meth:`ObjectSDF.signed_distance`): a coarse grid of exact values, trilinearly
  interpolated. The SDF is 1-Lipschitz, so the interpolated value is within ``sqrt(3)/2 * voxel`` of the
  truth; only points that may lie below the caller's ``limit`` go through the exact path. Points
  outside the grid are at least ``margin`` from the surface.
"""

from __future__ import annotations

import hashlib

import numpy as np
import trimesh
from scipy.ndimage import map_coordinates
from scipy.spatial import cKDTree

from repho_ros.errors import InputError
from repho_ros.metrics.config import MetricsConfig

_EXACT_CHUNK = 20000  # points per exact-path batch (bounds temporaries to ~12 MB)
_BARY_EPS = 1e-7


def _edge_neighbours(faces: np.ndarray, num_vertices: int, source: str) -> np.ndarray:
    """(F, 3) index of the face across local edge i (the edge opposite corner i)."""
    a = faces[:, [1, 2, 0]].astype(np.int64)
    b = faces[:, [2, 0, 1]].astype(np.int64)
    key = (np.minimum(a, b) * num_vertices + np.maximum(a, b)).ravel()
    order = np.argsort(key, kind="stable")
    sk = key[order]
    if len(sk) % 2 or not np.array_equal(sk[0::2], sk[1::2]):
        raise InputError(
            source, "object mesh has edges not shared by exactly two faces (not a closed manifold)", "mesh"
        )
    first, second = order[0::2], order[1::2]
    nbr = np.empty(len(key), np.int64)
    nbr[first] = second // 3
    nbr[second] = first // 3
    return nbr.reshape(-1, 3)


class ObjectSDF:
    """Signed distance field of one closed template mesh.

    Args:
        mesh: the object template (template units, any vertex order; duplicate vertices are merged).
        cfg: SDF resolution settings (``sdf_*`` fields of :class:`MetricsConfig`).
        source: named in errors (file or object name).
    Raises:
        InputError: the mesh is empty, non-finite, not watertight or not consistently wound.
    """

    def __init__(self, mesh: trimesh.Trimesh, cfg: MetricsConfig | None = None, source: str = "<mesh>"):
        cfg = cfg or MetricsConfig()
        verts = np.asarray(mesh.vertices, np.float64)
        faces = np.asarray(mesh.faces, np.int64)
        if len(faces) == 0 or not np.all(np.isfinite(verts)):
            raise InputError(source, "object mesh is empty or has non-finite vertices", "mesh")
        m = trimesh.Trimesh(verts, faces, process=True)
        if not m.is_watertight:
            raise InputError(
                source,
                "object mesh is not watertight: Pen/contact metrics need a closed surface "
                "for its signed distance field (repair it, e.g. trimesh.repair.fill_holes)",
                "mesh",
            )
        if not m.is_winding_consistent:
            raise InputError(source, "object mesh faces are not consistently oriented", "mesh")
        if m.volume < 0:
            m.invert()
        self.source = source
        self.faces = np.asarray(m.faces, np.int64)
        self.triangles = np.asarray(m.triangles, np.float64)
        self.face_normals = np.asarray(m.face_normals, np.float64)
        nbr = _edge_neighbours(self.faces, len(m.vertices), source)
        self.edge_normals = self.face_normals[:, None, :] + self.face_normals[nbr]
        self.vertex_normals = trimesh.geometry.weighted_vertex_normals(
            len(m.vertices), self.faces, self.face_normals, m.face_angles
        )
        # Candidate proposals: dense area-weighted samples, every vertex and every face centroid.
        pts, fid = trimesh.sample.sample_surface(m, int(cfg.sdf_samples), seed=0)
        vert_face = m.vertex_faces[:, 0]
        sample_pts = np.concatenate([pts, m.vertices, m.triangles_center])
        self._sample_face = np.concatenate([fid, vert_face, np.arange(len(self.faces))]).astype(np.int64)
        self._tree = cKDTree(sample_pts)
        self._k = int(min(max(1, cfg.sdf_candidates), len(sample_pts)))
        self._build_grid(m.bounds, cfg)

    def _build_grid(self, bounds: np.ndarray, cfg: MetricsConfig) -> None:
        self.margin = float(cfg.sdf_margin_m)
        lo = bounds[0] - self.margin
        span = (bounds[1] + self.margin) - lo
        h = max(float(cfg.sdf_voxel_m), float(span.max()) / max(int(cfg.sdf_max_nodes) - 1, 1))
        shape = np.ceil(span / h).astype(int) + 1
        axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        self.grid = self.exact(nodes).reshape(tuple(shape))
        self.grid_lo, self.voxel, self.grid_shape = lo, h, shape
        # trilinear weights times corner distances peak at the cell centre: sqrt(3)/2 * h
        self.grid_error_bound = float(0.5 * np.sqrt(3.0) * h)

    def exact(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) of points (N, 3), exact path (see the module docstring)."""
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.empty(len(pts))
        for s in range(0, len(pts), _EXACT_CHUNK):
            out[s : s + _EXACT_CHUNK] = self._exact_chunk(pts[s : s + _EXACT_CHUNK])
        return out

    def _exact_chunk(self, p: np.ndarray) -> np.ndarray:
        n, k = len(p), self._k
        if n == 0:
            return np.empty(0)
        _, idx = self._tree.query(p, k=k)
        cand = self._sample_face[np.asarray(idx).reshape(n, k)]
        cp = trimesh.triangles.closest_point(self.triangles[cand.ravel()], np.repeat(p, k, axis=0)).reshape(n, k, 3)
        d2 = np.einsum("nki,nki->nk", cp - p[:, None], cp - p[:, None])
        best = np.argmin(d2, axis=1)
        rows = np.arange(n)
        c, f = cp[rows, best], cand[rows, best]
        dist = np.sqrt(d2[rows, best])
        bary = trimesh.triangles.points_to_barycentric(self.triangles[f], c)
        zero = bary < _BARY_EPS
        nzero = zero.sum(axis=1)
        normal = self.face_normals[f].copy()
        on_edge = nzero == 1
        if on_edge.any():
            normal[on_edge] = self.edge_normals[f[on_edge], np.argmax(zero[on_edge], axis=1)]
        on_vert = nzero >= 2
        if on_vert.any():
            corner = np.argmax(bary[on_vert], axis=1)
            normal[on_vert] = self.vertex_normals[self.faces[f[on_vert], corner]]
        side = np.einsum("ni,ni->n", p - c, normal)
        return np.where(side < 0, -dist, dist)

    def interpolate(self, points: np.ndarray) -> np.ndarray:
        """Trilinear grid value (N,) of points (N, 3); +inf outside the grid. Off by <= ``grid_error_bound``."""
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.full(len(pts), np.inf)
        rel = (pts - self.grid_lo) / self.voxel
        in_grid = np.all((rel >= 0) & (rel <= self.grid_shape - 1), axis=1)
        if in_grid.any():
            out[in_grid] = map_coordinates(self.grid, rel[in_grid].T, order=1, mode="nearest")
        return out

    def signed_distance(self, points: np.ndarray, limit: float = np.inf) -> np.ndarray:
        """Signed distance (N,) of points (N, 3) [template units].

        Exact wherever the true value is below ``limit``; elsewhere the returned value is only
        guaranteed to be >= ``limit`` (an interpolated value, or +inf outside the grid).
        """
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        out = self.interpolate(pts)
        need = out - self.grid_error_bound < limit
        if limit > self.margin:
            need |= ~np.isfinite(out)
        if need.any():
            out[need] = self.exact(pts[need])
        return out

    def below(self, points: np.ndarray, thr: float, approx: np.ndarray | None = None) -> np.ndarray:
        """Exact test ``sdf(p) < thr`` (N,) bool; only points within the grid error of ``thr`` go exact.

        ``approx``: :meth:`interpolate` of the same points, if already computed.
        """
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        v = self.interpolate(pts) if approx is None else np.asarray(approx).reshape(-1)
        out = v < thr - self.grid_error_bound
        amb = ~out & (v < thr + self.grid_error_bound)
        if thr > self.margin:
            amb |= ~np.isfinite(v)
        if amb.any():
            out[amb] = self.exact(pts[amb]) < thr
        return out

    def frame_min(self, points: np.ndarray, approx: np.ndarray | None = None) -> np.ndarray:
        """Exact per-frame minimum of the SDF over points (T, P, 3) when it is negative, else 0.

        Returns (T,) ``min(0, min_p sdf(p))``: only the points whose grid value is within twice the
        grid error of the frame's lowest grid value can hold the minimum, and only they go exact.
        """
        pts = np.asarray(points, np.float64)
        t, p = pts.shape[:2]
        v = (self.interpolate(pts.reshape(-1, 3)) if approx is None else np.asarray(approx)).reshape(t, p)
        vmin = v.min(axis=1)
        out = np.zeros(t)
        frames = np.flatnonzero(vmin - self.grid_error_bound < 0)
        if len(frames):
            cand = v[frames] < (vmin[frames] + 2 * self.grid_error_bound)[:, None]
            rows, cols = np.nonzero(cand)
            exact = self.exact(pts[frames[rows], cols])
            low = np.full(len(frames), np.inf)
            np.minimum.at(low, rows, exact)
            out[frames] = np.minimum(low, 0.0)
        return out


def to_template(points_m: np.ndarray, rot: np.ndarray, trans_m: np.ndarray, scale: float) -> np.ndarray:
    """World points (T, P, 3) into the template frame of an object posed by rot (T, 3, 3), trans (T, 3)."""
    return np.matmul(points_m - trans_m[:, None, :], rot) / scale  # row-vector form of R^T (p - t)


def world_signed_distance(
    sdf: ObjectSDF, points_m: np.ndarray, rot: np.ndarray, trans_m: np.ndarray, scale: float, limit_m: float = np.inf
) -> np.ndarray:
    """Signed distance [m] of world points to the posed object.

    Args:
        sdf: the template's field.
        points_m: (T, P, 3) world points of T frames.
        rot: (T, 3, 3) world-from-object rotations; trans_m: (T, 3) object positions.
        scale: uniform template scale.
        limit_m: exact below this value [m] (see :meth:`ObjectSDF.signed_distance`).
    Returns:
        (T, P) signed distances [m].
    """
    local = to_template(points_m, rot, trans_m, scale)
    d = sdf.signed_distance(local.reshape(-1, 3), limit_m / scale)
    return scale * d.reshape(points_m.shape[:2])


def mesh_key(mesh: trimesh.Trimesh) -> str:
    """Content hash of a mesh's vertices and faces (identifies a template across sequences)."""
    h = hashlib.sha1(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    return h.hexdigest()
