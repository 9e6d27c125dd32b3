"""Geometric contact facts of a sequence: hand contact, body-object penetration, object-floor gap.

Distances use the body surface points of ``repho_ros.body.geometry`` (the same points the metrics
use) against the object's signed distance: analytic for the procedural templates, trimesh's mesh
query for any other mesh. Signed distance is negative inside the object.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from repho_ros.body.geometry import BodySurface, sample_body_surface
from repho_ros.body.skeleton import LEFT_HAND, Skeleton
from repho_ros.data.sequence import HOISequence, ObjectMotion
from repho_ros.synth.objects import is_procedural_mesh, template_sdf

#: Hand surface closer than this to the object counts as contact [m] (paper: 1 cm).
CONTACT_THRESHOLD_M = 0.01


@lru_cache(maxsize=4)
def default_surface(num_points: int = 3000, seed: int = 0) -> BodySurface:
    """The built-in body's surface points (cached)."""
    return sample_body_surface(Skeleton.mean_shape(), num_points, seed)


def object_sdf(obj: ObjectMotion, points_m: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
    """Signed distance [m] of world points (F, P, 3) to the object at ``frames`` (F,) (all if None)."""
    idx = np.arange(obj.rot.shape[0]) if frames is None else np.asarray(frames)
    rot, trans = obj.rot[idx], obj.trans_m[idx]
    local = np.einsum("fji,fpj->fpi", rot, np.asarray(points_m) - trans[:, None, :]) / obj.scale
    if is_procedural_mesh(obj.name, obj.mesh):
        return obj.scale * template_sdf(obj.name, local)
    flat = local.reshape(-1, 3)
    sd = -trimesh.proximity.signed_distance(obj.mesh, flat)  # trimesh: positive inside
    return obj.scale * sd.reshape(local.shape[:-1])


def body_points(seq: HOISequence, frames: np.ndarray | None = None, surface: BodySurface | None = None) -> np.ndarray:
    """World body surface points (F, P, 3) of the chosen frames [m]."""
    surface = surface or default_surface()
    idx = np.arange(seq.num_frames) if frames is None else np.asarray(frames)
    pos, rot = Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa[idx], seq.human.trans_m[idx])
    return surface.world(pos, rot)[0]


def body_object_sdf(
    seq: HOISequence, frames: np.ndarray | None = None, surface: BodySurface | None = None
) -> np.ndarray:
    """Signed distance (F, P) [m] of every body surface point to the object."""
    idx = np.arange(seq.num_frames) if frames is None else np.asarray(frames)
    return object_sdf(seq.obj, body_points(seq, idx, surface), idx)


def penetration_depth(
    seq: HOISequence, frames: np.ndarray | None = None, surface: BodySurface | None = None
) -> np.ndarray:
    """Deepest body point inside the object per frame (F,) [m], 0 when none is inside."""
    return np.maximum(0.0, -body_object_sdf(seq, frames, surface).min(axis=1))


def hand_object_distance(
    seq: HOISequence, frames: np.ndarray | None = None, surface: BodySurface | None = None
) -> np.ndarray:
    """Smallest signed distance of each hand's surface points to the object, (F, 2) [m] [left, right]."""
    surface = surface or default_surface()
    hands = surface.is_hand
    sub = BodySurface(
        surface.joint[hands], surface.local_pos_m[hands], surface.local_normal[hands], surface.is_hand[hands]
    )
    sdf = body_object_sdf(seq, frames, sub)
    left = np.isin(sub.joint, LEFT_HAND)
    return np.stack([sdf[:, left].min(axis=1), sdf[:, ~left].min(axis=1)], -1)


def gt_hand_contact(
    seq: HOISequence, threshold_m: float = CONTACT_THRESHOLD_M, surface: BodySurface | None = None
) -> np.ndarray:
    """(T, 2) bool [left, right]: some hand surface point is within ``threshold_m`` of the object
    surface (or inside it)."""
    return hand_object_distance(seq, None, surface) < threshold_m


def object_lowest_z(seq: HOISequence) -> np.ndarray:
    """Height of the object's lowest vertex per frame (T,) [m] (negative = below the floor)."""
    return seq.obj.vertices()[..., 2].min(axis=1)
