"""Where a flat hand goes to touch an object, and where the shoulders sit for a trunk bend.

A grasp is the wrist pose in the object frame that puts the palm on a surface point: the palm
faces into the object, the fingers point along a chosen direction, and the hand is pushed along the
surface normal until its deepest surface point is ``pen_m`` inside the object (so the hand touches,
within millimetres, without sinking in). Because the pose is fixed in the object frame, a held
object carries the hands with it.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from repho_ros.body.geometry import sample_body_surface
from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND, Skeleton
from repho_ros.synth.pose import ARMS, trunk_locals
from repho_ros.synth.scene import bisect

#: Palm centre on the palm face, in the wrist frame, for the left hand (x mirrored for the right) [m].
PALM_POINT_M = np.array([0.05, -0.021, 0.0])
#: Default depth of the hand's deepest point inside the object at a grasp [m].
GRASP_PEN_M = 0.003

Sdf = Callable[[np.ndarray], np.ndarray]


@lru_cache(maxsize=4)
def hand_points(num_points: int = 6000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Surface points of the flat left and right hands in their wrist frames: two (P, 3) arrays [m]."""
    skel = Skeleton.mean_shape()
    surf = sample_body_surface(skel, num_points, seed)
    rest = skel.rest_joints()
    out = []
    for hand in (LEFT_HAND, RIGHT_HAND):
        sel = np.isin(surf.joint, hand)
        j = surf.joint[sel]
        out.append(rest[j] - rest[hand[0]] + surf.local_pos_m[sel])
    return out[0], out[1]


def hand_rotation(side: int, inward: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    """Wrist rotation (3, 3) with the palm facing ``inward`` and the fingers along ``fingers``.

    The hand frame's -Y is the palm normal and its +X (left) / -X (right) points to the fingers.
    """
    n = np.asarray(inward, float) / np.linalg.norm(inward)
    f = np.asarray(fingers, float)
    f = f - np.dot(f, n) * n
    f /= np.linalg.norm(f)
    x = f if side == 0 else -f
    y = -n
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def solve_grasp(
    sdf: Sdf,
    side: int,
    contact_m: np.ndarray,
    inward: np.ndarray,
    fingers: np.ndarray,
    pen_m: float = GRASP_PEN_M,
    tilt_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Wrist position (3,) and rotation (3, 3), in the object frame, touching at ``contact_m``.

    Args:
        sdf: signed distance of object-frame points (..., 3) -> (...) [m], negative inside.
        side: 0 = left hand, 1 = right hand.
        contact_m: (3,) surface point the palm centre goes to [m].
        inward: (3,) direction into the object at that point (minus the outward normal).
        fingers: (3,) wanted finger direction (made tangent to the surface).
        pen_m: depth of the hand's deepest point inside the object [m].
        tilt_rad: tip the fingers this much into the surface, lifting the wrist (and the forearm) off.
    """
    n_in = np.asarray(inward, float) / np.linalg.norm(inward)
    f = np.asarray(fingers, float) - np.dot(fingers, n_in) * n_in
    f /= np.linalg.norm(f)
    rot = hand_rotation(
        side, np.cos(tilt_rad) * n_in - np.sin(tilt_rad) * f, np.cos(tilt_rad) * f + np.sin(tilt_rad) * n_in
    )
    n = rot[:, 1] * -1.0
    palm = PALM_POINT_M * np.array([1.0 if side == 0 else -1.0, 1.0, 1.0])
    pts = hand_points()[side] @ rot.T
    base = np.asarray(contact_m, float) - rot @ palm

    def depth(s: float) -> float:
        return float(-np.min(sdf(base + s * n + pts)))

    lo, _ = bisect(lambda s: not depth(s) > pen_m, -0.15, 0.15, 40)
    return base + lo * n, rot


@lru_cache(maxsize=4)
def shoulder_table(num: int = 181) -> tuple[np.ndarray, np.ndarray]:
    """Trunk bends (N,) [rad] and the shoulder midpoint relative to the pelvis, (N, 2) as (forward, up) [m]."""
    skel = Skeleton.mean_shape()
    bend = np.linspace(-0.3, 1.6, num)
    local = trunk_locals(np.zeros(num), bend)
    pos, _ = skel.forward_kinematics_mat(local, np.zeros((num, 3)) - skel.pelvis_rest_m)
    mid = 0.5 * (pos[:, ARMS[0][0]] + pos[:, ARMS[1][0]])
    return bend, np.stack([-mid[:, 1], mid[:, 2]], -1)  # heading 0 faces -Y


def shoulder_offset(bend_rad: float) -> np.ndarray:
    """Shoulder midpoint relative to the pelvis, (forward, up) [m], for a trunk bend [rad]."""
    bend, table = shoulder_table()
    return np.array([np.interp(bend_rad, bend, table[:, 0]), np.interp(bend_rad, bend, table[:, 1])])
