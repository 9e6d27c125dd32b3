"""The object's collision geometry (convex parts) and its surface point sample.

A convex template is used as one MuJoCo mesh. A concave one is split with CoACD; the parts are
cached per (mesh, scale, settings) hash as ``.npz`` under the cache dir, written atomically.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write
from repho_ros.sim.config import SimConfig


@dataclass(frozen=True)
class ObjectGeometry:
    """Scaled object geometry in the template (object body) frame.

    Attributes:
        parts: list of ``(vertices (V, 3) [m], faces (F, 3))`` convex parts.
        points_m: (P, 3) surface points sampled on the scaled template.
        normals: (P, 3) outward face normals at those points.
        decomposed: True when the parts come from a convex decomposition.
    """

    parts: list
    points_m: np.ndarray
    normals: np.ndarray
    decomposed: bool


def cache_dir(cfg: SimConfig) -> Path:
    """Directory for cached decompositions."""
    if cfg.cache_dir:
        return Path(cfg.cache_dir)
    env = os.environ.get("REPHO_CACHE_DIR")
    return Path(env) / "coacd" if env else Path.home() / ".cache" / "repho_ros" / "coacd"


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n area-weighted points (n, 3) and their face normals (n, 3), deterministic in ``seed``."""
    rng = np.random.default_rng(seed)
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    face = rng.choice(len(area), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
    t = tri[face]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return pts, np.asarray(mesh.face_normals)[face]


def _mesh_hash(vertices: np.ndarray, faces: np.ndarray, cfg: SimConfig) -> str:
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, np.int64).tobytes())
    h.update(f"coacd|{cfg.decomposition_threshold}|{cfg.max_convex_hulls}".encode())
    return h.hexdigest()[:20]


def _decompose(vertices: np.ndarray, faces: np.ndarray, cfg: SimConfig) -> list:
    path = cache_dir(cfg) / f"{_mesh_hash(vertices, faces, cfg)}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                counts_v, counts_f = z["counts_v"], z["counts_f"]
                v_all, f_all = z["vertices"], z["faces"]
            parts, ov, of = [], 0, 0
            for nv, nf in zip(counts_v, counts_f):
                parts.append((v_all[ov : ov + nv], f_all[of : of + nf]))
                ov, of = ov + nv, of + nf
            return parts
        except (OSError, KeyError, ValueError):
            pass  # a corrupt cache entry is recomputed and overwritten
    import coacd

    coacd.set_log_level("error")
    raw = coacd.run_coacd(
        coacd.Mesh(vertices, faces), threshold=cfg.decomposition_threshold, max_convex_hull=cfg.max_convex_hulls, seed=0
    )
    parts = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in raw if len(f) >= 4]
    arrays = {
        "counts_v": np.array([len(p[0]) for p in parts]),
        "counts_f": np.array([len(p[1]) for p in parts]),
        "vertices": np.concatenate([p[0] for p in parts]),
        "faces": np.concatenate([p[1] for p in parts]),
    }
    atomic_write(path, lambda tmp: np.savez(tmp, **arrays))
    return parts


def object_geometry(mesh: trimesh.Trimesh, scale: float, cfg: SimConfig, source: str = "object mesh") -> ObjectGeometry:
    """Collision parts and surface points of ``mesh`` scaled by ``scale`` (template frame)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4 or f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise InputError(
            source, f"need a triangle mesh with >= 4 vertices/faces, got vertices {v.shape} faces {f.shape}", "mesh"
        )
    if not np.all(np.isfinite(v)):
        raise InputError(source, "mesh vertices are not finite", "mesh.vertices")
    if not (np.isfinite(scale) and scale > 0):
        raise InputError(source, f"object scale must be positive, got {scale}", "scale")
    scaled = trimesh.Trimesh(v * scale, f, process=False)
    if scaled.area <= 0:
        raise InputError(source, "mesh has zero surface area", "mesh")
    convex = bool(scaled.is_watertight and scaled.is_convex)
    parts = [(scaled.vertices.copy(), f.copy())] if convex else _decompose(scaled.vertices, f, cfg)
    if not parts:
        raise InputError(source, "convex decomposition returned no parts", "mesh")
    pts, nrm = sample_surface(scaled, cfg.num_object_points, cfg.object_points_seed)
    return ObjectGeometry(parts, pts, nrm, not convex)
