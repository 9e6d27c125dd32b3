"""Point sets the metrics compare: the posed body surface and the object template's samples.

* Human: ``cfg.body_points`` points sampled (fixed seed) on the built-in humanoid's collision shapes
  (``repho_ros.body.geometry.sample_body_surface``), posed by forward kinematics of the mean-shape
  skeleton. They stand in for the SMPL-H vertices (licensed, not shipped). The same local points are
  used for GT and reconstruction, so they correspond one to one.
* Object: per template (cached by content), its signed distance field, ``cfg.object_points`` surface
  samples with a KD-tree in the template frame (CD-O and the alignment), the vertices used for the
  floor test (lowest vertex = lowest surface point) and for ObjJerk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from repho_ros.body.geometry import sample_body_surface
from repho_ros.body.skeleton import Skeleton
from repho_ros.data.sequence import HOISequence
from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.sdf import ObjectSDF, mesh_key

_CACHE_SIZE = 8
_object_cache: dict[tuple, ObjectModel] = {}
_body_cache: dict[tuple, BodyPoints] = {}


class BodyPoints:
    """Body surface points grouped by joint, posed in batches.

    Attributes:
        is_hand: (P,) True for wrist/finger points.
        num_points: P.
    """

    def __init__(self, num_points: int, seed: int):
        self.skel = Skeleton.mean_shape()
        surf = sample_body_surface(self.skel, int(num_points), int(seed))
        order = np.argsort(surf.joint, kind="stable")
        joint = surf.joint[order]
        self.local_m = surf.local_pos_m[order]
        self.is_hand = surf.is_hand[order]
        self.num_points = len(joint)
        starts = np.searchsorted(joint, np.arange(53))
        self._slices = [(j, slice(starts[j], starts[j + 1])) for j in range(52) if starts[j + 1] > starts[j]]

    def pose(self, seq: HOISequence, frames: slice) -> np.ndarray:
        """World points (T', P, 3) [m] of ``seq`` at ``frames``."""
        pos, rot = self.skel.forward_kinematics(seq.human.pose_aa[frames], seq.human.trans_m[frames])
        out = np.empty((pos.shape[0], self.num_points, 3))
        for j, sl in self._slices:
            out[:, sl] = np.matmul(self.local_m[sl][None], np.swapaxes(rot[:, j], 1, 2)) + pos[:, j, None, :]
        return out


@dataclass
class ObjectModel:
    """Per-template precomputation.

    Attributes:
        sdf: signed distance field of the template.
        points: (No, 3) surface samples in the template frame, ordered by face; tree: their KD-tree.
        low_vertices: (Vl, 3) template vertices whose lowest world z is the object's lowest point
            (convex-hull vertices for large meshes).
        jerk_vertices: (Vj, 3) template vertices used by ObjJerk.
        key: content hash of the template.
    """

    sdf: ObjectSDF
    points: np.ndarray
    tree: cKDTree
    low_vertices: np.ndarray
    jerk_vertices: np.ndarray
    key: str


def body_points(cfg: MetricsConfig) -> BodyPoints:
    """The (cached) body point set for ``cfg``."""
    key = (int(cfg.body_points), int(cfg.body_seed))
    if key not in _body_cache:
        _body_cache.clear()
        _body_cache[key] = BodyPoints(*key)
    return _body_cache[key]


def object_model(mesh: trimesh.Trimesh, cfg: MetricsConfig, source: str = "<mesh>") -> ObjectModel:
    """The (cached) :class:`ObjectModel` of a template; raises InputError for an open mesh."""
    mkey = mesh_key(mesh)
    key = (
        mkey,
        cfg.sdf_voxel_m,
        cfg.sdf_margin_m,
        cfg.sdf_max_nodes,
        cfg.sdf_samples,
        cfg.sdf_candidates,
        cfg.object_points,
        cfg.object_seed,
        cfg.jerk_max_vertices,
    )
    if key in _object_cache:
        return _object_cache[key]
    sdf = ObjectSDF(mesh, cfg, source)
    pts, fid = trimesh.sample.sample_surface(mesh, int(cfg.object_points), seed=int(cfg.object_seed))
    pts = np.asarray(pts)[np.argsort(fid, kind="stable")]  # face order: even subsets are stratified
    verts = np.asarray(mesh.vertices, np.float64)
    low = verts
    if len(verts) > 2000:
        try:
            low = np.asarray(mesh.convex_hull.vertices, np.float64)
        except Exception:  # degenerate hull: all vertices are still correct, just slower
            low = verts
    jerk = verts
    if len(verts) > cfg.jerk_max_vertices:
        rng = np.random.default_rng(cfg.object_seed)
        jerk = verts[np.sort(rng.choice(len(verts), int(cfg.jerk_max_vertices), replace=False))]
    model = ObjectModel(sdf, np.asarray(pts, np.float64), cKDTree(pts), low, jerk, mkey)
    if len(_object_cache) >= _CACHE_SIZE:
        _object_cache.pop(next(iter(_object_cache)))
    _object_cache[key] = model
    return model


def object_points_world(model: ObjectModel, seq: HOISequence, frames: slice) -> np.ndarray:
    """World object sample points (T', No, 3) [m]."""
    rot, t = seq.obj.rot[frames], seq.obj.trans_m[frames]
    return seq.obj.scale * np.matmul(model.points[None], np.swapaxes(rot, 1, 2)) + t[:, None, :]


def object_lowest_z(model: ObjectModel, seq: HOISequence) -> np.ndarray:
    """(T,) height [m] of the object's lowest point in each frame."""
    z_row = seq.obj.rot[:, 2, :]  # (T, 3): world z of a template direction
    return seq.obj.scale * (z_row @ model.low_vertices.T).min(axis=1) + seq.obj.trans_m[:, 2]
