"""The object's cue to gravity: the bottom face of an object resting on the floor.

While the object is static and its lowest point is near the floor, its downward-facing flat faces lie
on the floor, so the object's own rotation carries the floor normal. Objects without a flat bottom
(a ball) give no cue.
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.sequence import ObjectMotion
from repho_ros.formats.world_cues import Cue, direction_cue, frame_rate, moving_median, robust_mean_direction


def resting_frames(
    obj: ObjectMotion, frames: np.ndarray, times_s: np.ndarray, up: np.ndarray, floor_height_m: float, cfg
) -> np.ndarray:
    """(F,) frames of ``frames`` where the object is static (smoothed centre slower than
    ``cfg.object_static_mps``) and its lowest point is within ``cfg.object_floor_band_m`` of the floor."""
    half = max(1, int(round(cfg.smooth_s * frame_rate(times_s) / 2)))
    centre = moving_median(np.asarray(obj.trans_m)[frames], half)
    n = len(frames)
    lo, hi = np.clip(np.arange(n) - half, 0, n - 1), np.clip(np.arange(n) + half, 0, n - 1)
    speed = np.linalg.norm(centre[hi] - centre[lo], axis=1) / np.maximum(times_s[hi] - times_s[lo], 1e-6)
    verts = np.asarray(obj.mesh.vertices) * obj.scale
    step = max(1, len(verts) // 400)
    v = verts[::step]
    low = (
        np.einsum("fij,vj->fvi", np.asarray(obj.rot)[frames], v) @ up + (np.asarray(obj.trans_m)[frames] @ up)[:, None]
    )
    lowest = moving_median(low.min(axis=1), half)
    return (speed < cfg.object_static_mps) & (np.abs(lowest - floor_height_m) < cfg.object_floor_band_m)


def bottom_normal_local(obj: ObjectMotion, rot: np.ndarray, up: np.ndarray, cfg) -> np.ndarray | None:
    """Outward normal (3,) in the object frame of the flat faces at the bottom when the object has
    rotation ``rot`` (3, 3), or None when less than ``cfg.object_min_face_m2`` of flat face is there."""
    mesh = obj.mesh
    normals = np.asarray(mesh.face_normals)
    area = np.asarray(mesh.area_faces) * obj.scale**2
    world_n = normals @ rot.T
    centres = np.asarray(mesh.triangles_center) * obj.scale @ rot.T
    h = centres @ up
    low = (np.asarray(mesh.vertices) * obj.scale @ rot.T @ up).min()
    sel = (world_n @ up < -np.cos(np.radians(cfg.object_face_deg))) & (h < low + cfg.object_face_band_m)
    if area[sel].sum() < cfg.object_min_face_m2:
        return None
    n = (area[sel, None] * normals[sel]).sum(axis=0)
    return n / np.linalg.norm(n)


def object_cue(
    obj: ObjectMotion, frames: np.ndarray, times_s: np.ndarray, up: np.ndarray, floor_height_m: float, cfg
) -> Cue | None:
    """Mean floor normal of the resting object's bottom face; sigma from the spread over the independent
    samples and ``cfg.object_bias_deg``."""
    if cfg.object_bias_deg <= 0:
        return None
    rest = resting_frames(obj, frames, times_s, up, floor_height_m, cfg)
    if rest.sum() < cfg.min_planted:
        return None
    rots = np.asarray(obj.rot)[frames][rest]
    n_loc = bottom_normal_local(obj, rots[len(rots) // 2], up, cfg)
    if n_loc is None:
        return None
    samples = -rots @ n_loc
    u, spread, n = robust_mean_direction(samples, up)
    n_eff = max(1.0, n / max(1.0, cfg.correlated_s * frame_rate(times_s)))
    sigma = float(np.sqrt(spread**2 / n_eff + cfg.object_bias_deg**2))
    return direction_cue("object", u, sigma, n)
