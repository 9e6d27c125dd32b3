"""Whole-body poses from world-space targets: upright pelvis, bent trunk, IK legs and arms.

The generator describes each frame by a :class:`BodyTargets` (pelvis position and heading, trunk
flexion, ankle and wrist targets, knee and elbow bend directions); :func:`solve_pose` turns that into
SMPL-H parameters with the analytic two-bone IK of ``ik.py``. The pelvis is upright (global
orientation = heading about +Z times ``CANONICAL_TO_ZUP``) while the trunk is straight; when the
trunk flexes, the pelvis pitches forward by ``PELVIS_SHARE`` of the flexion (a hip hinge) and the
spine takes the rest. Fingers stay at the flat rest pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.body.skeleton import CANONICAL_TO_ZUP, NUM_JOINTS, Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle, rot_z
from repho_ros.synth.ik import local_from_global, solve_limb, twist_about

#: (root, middle, end) joints and rest hinge axis of each limb.
LEGS = ((1, 4, 7, (1.0, 0.0, 0.0)), (2, 5, 8, (1.0, 0.0, 0.0)))
ARMS = ((16, 18, 20, (0.0, -1.0, 0.0)), (17, 19, 21, (0.0, 1.0, 0.0)))
#: Share of the trunk flexion taken by the pelvis pitch, then spine1, spine2, spine3; the neck
#: takes back a part so the head looks ahead.
PELVIS_SHARE = 0.3
SPINE_SHARE = ((3, 0.3), (6, 0.25), (9, 0.15))
NECK_SHARE = -0.3


@dataclass
class BodyTargets:
    """Per-frame targets in the world (Z up) for T frames.

    Attributes:
        pelvis_m: (T, 3) pelvis joint position [m].
        heading_rad: (T,) yaw of the pelvis about +Z [rad] (0 = facing -Y).
        trunk_bend_rad: (T,) forward flexion of the trunk [rad], split over pelvis pitch and spine1..3.
        ankle_m: (T, 2, 3) left/right ankle joint targets [m].
        foot_yaw_rad: (T, 2) yaw of each (flat) foot [rad].
        wrist_m: (T, 2, 3) left/right wrist joint targets [m].
        wrist_rot: (T, 2, 3, 3) wanted world rotation of each wrist (hand) frame.
        knee_pole: (T, 2, 3) direction the knees bend towards.
        elbow_pole: (T, 2, 3) direction the elbows bend towards.
    """

    pelvis_m: np.ndarray
    heading_rad: np.ndarray
    trunk_bend_rad: np.ndarray
    ankle_m: np.ndarray
    foot_yaw_rad: np.ndarray
    wrist_m: np.ndarray
    wrist_rot: np.ndarray
    knee_pole: np.ndarray
    elbow_pole: np.ndarray


def _rx(angle: np.ndarray) -> np.ndarray:
    a = np.asarray(angle, float)
    return axis_angle_to_matrix(np.stack([a, np.zeros_like(a), np.zeros_like(a)], -1))


def upright(heading_rad: np.ndarray, pitch_rad: np.ndarray | float = 0.0) -> np.ndarray:
    """Global orientation (..., 3, 3) of a body with the given heading, pitched forward by ``pitch_rad``."""
    base = rot_z(heading_rad) @ CANONICAL_TO_ZUP
    return base @ _rx(np.broadcast_to(np.asarray(pitch_rad, float), np.shape(heading_rad)))


def trunk_locals(heading_rad: np.ndarray, trunk_bend_rad: np.ndarray) -> np.ndarray:
    """Local rotations (T, 52, 3, 3): upright pelvis, bent spine, neck partly compensating, rest elsewhere."""
    t = np.shape(heading_rad)[0]
    local = np.tile(np.eye(3), (t, NUM_JOINTS, 1, 1))
    local[:, 0] = upright(heading_rad, PELVIS_SHARE * np.asarray(trunk_bend_rad))
    for j, share in SPINE_SHARE:
        local[:, j] = _rx(share * np.asarray(trunk_bend_rad))
    local[:, 12] = _rx(NECK_SHARE * np.asarray(trunk_bend_rad))
    return local


def free_arm_locals(
    local: np.ndarray, down_rad: np.ndarray, forward_rad: np.ndarray, elbow_flex_rad: np.ndarray
) -> np.ndarray:
    """Set relaxed arm rotations in ``local`` (T, 52, 3, 3) in place and return it.

    Args:
        down_rad: (T,) how far the arms are lowered from the T-pose [rad] (~1.3 hangs them).
        forward_rad: (T,) forward swing of the lowered arm [rad].
        elbow_flex_rad: (T,) elbow flexion [rad].
    """
    for side, (sh, el, _, hinge) in enumerate(ARMS):
        sign = 1.0 if side == 0 else -1.0
        lower = axis_angle_to_matrix(np.stack([0 * down_rad, 0 * down_rad, -sign * down_rad], -1))
        local[:, sh] = _rx(-np.asarray(forward_rad)) @ lower
        local[:, el] = axis_angle_to_matrix(np.asarray(hinge)[None] * np.asarray(elbow_flex_rad)[:, None])
    return local


def solve_pose(skel: Skeleton, tg: BodyTargets) -> tuple[np.ndarray, np.ndarray, dict]:
    """SMPL-H parameters meeting the targets.

    Returns:
        pose_aa (T, 52, 3) [rad], trans_m (T, 3) [m], and ``{"ankle_err_m": (T, 2),
        "wrist_err_m": (T, 2)}`` reach errors (zero when every target is reachable).
    """
    off = skel.offsets_m
    local = trunk_locals(tg.heading_rad, tg.trunk_bend_rad)
    trans = tg.pelvis_m - skel.pelvis_rest_m
    pos, glob = skel.forward_kinematics_mat(local, trans)
    info = {"ankle_err_m": np.zeros(tg.ankle_m.shape[:2]), "wrist_err_m": np.zeros(tg.wrist_m.shape[:2])}
    for side, (hip, knee, ankle, hinge) in enumerate(LEGS):
        g_up, g_lo, err = solve_limb(
            pos[:, hip], tg.ankle_m[:, side], tg.knee_pole[:, side], off[knee], off[ankle], np.asarray(hinge)
        )
        local[:, hip] = local_from_global(glob[:, 0], g_up)
        local[:, knee] = local_from_global(g_up, g_lo)
        local[:, ankle] = local_from_global(g_lo, upright(tg.foot_yaw_rad[:, side]))
        info["ankle_err_m"][:, side] = err
    for side, (sh, el, wr, hinge) in enumerate(ARMS):
        parent = glob[:, skel.parents[sh]]
        g_up, g_lo, err = solve_limb(
            pos[:, sh], tg.wrist_m[:, side], tg.elbow_pole[:, side], off[el], off[wr], np.asarray(hinge)
        )
        rel = local_from_global(g_lo, tg.wrist_rot[:, side])
        axis = off[wr] / np.linalg.norm(off[wr])
        twist = twist_about(rel, axis)
        g_lo = g_lo @ twist
        local[:, sh] = local_from_global(parent, g_up)
        local[:, el] = local_from_global(g_up, g_lo)
        local[:, wr] = local_from_global(g_lo, tg.wrist_rot[:, side])
        info["wrist_err_m"][:, side] = err
    return matrix_to_axis_angle(local), trans, info


def free_wrists(
    skel: Skeleton,
    pelvis_m: np.ndarray,
    heading_rad: np.ndarray,
    trunk_bend_rad: np.ndarray,
    down_rad: np.ndarray,
    forward_rad: np.ndarray,
    elbow_flex_rad: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """World wrist positions (T, 2, 3) and rotations (T, 2, 3, 3) of relaxed arms on a given trunk."""
    local = free_arm_locals(trunk_locals(heading_rad, trunk_bend_rad), down_rad, forward_rad, elbow_flex_rad)
    pos, glob = skel.forward_kinematics_mat(local, pelvis_m - skel.pelvis_rest_m)
    wrists = [a[2] for a in ARMS]
    return pos[:, wrists], glob[:, wrists]
