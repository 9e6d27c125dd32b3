"""Human state <-> ``geometry_msgs/PoseArray`` (52 joint frames) and ``sensor_msgs/JointState``.

PoseArray: pose ``j`` is joint ``j`` of the SMPL-H tree (``repho_ros.body.skeleton.JOINT_NAMES``
order) in the world: position = the joint's world position [m], orientation = its world rotation
(world from joint, quaternion). With the skeleton this recovers the SMPL-H parameters exactly (up to
rounding): local rotation ``R_j = G_parent^T G_j``, global orient ``G_0``, translation
``p_0 - pelvis_rest``.

JointState: the simulated humanoid's joint angles: three hinges per joint for joints 1..51 (the
pelvis is a free joint and has none), named ``<joint>_<axis>`` in each joint's hinge order
(``repho_ros.sim.hinges``, e.g. ``left_hip_x``, ``left_hip_z``, ``left_hip_y``), position = hinge
angles [rad], 153 values; velocity/effort empty. With the global orientation from the PoseArray it
gives the SMPL-H pose as well (exact away from the hinges' gimbal lock).

Messages are plain nested dicts when built and attribute objects when decoded
(``msg_adapters.schemas``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from repho_ros.body.skeleton import JOINT_NAMES, NUM_JOINTS, Skeleton
from repho_ros.data.rotations import matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from repho_ros.errors import InputError
from repho_ros.sim.hinges import HingeMap, joint_order

WORLD_FRAME = "world"
HINGE_JOINTS = tuple(range(1, NUM_JOINTS))
JOINT_STATE_NAMES: tuple[str, ...] = tuple(f"{JOINT_NAMES[j]}_{axis}" for j in HINGE_JOINTS for axis in joint_order(j))
_HINGES = HingeMap(HINGE_JOINTS)


def header(stamp_ns: int, frame_id: str = WORLD_FRAME) -> dict:
    """``std_msgs/Header`` dict for a nanosecond stamp."""
    stamp_ns = int(stamp_ns)
    return {"stamp": {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000}, "frame_id": frame_id}


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` (attribute object or dict) -> integer nanoseconds."""
    sec = stamp["sec"] if isinstance(stamp, dict) else stamp.sec
    nsec = stamp["nanosec"] if isinstance(stamp, dict) else stamp.nanosec
    return int(sec) * 1_000_000_000 + int(nsec)


def pose_dict(pos: np.ndarray, quat_wxyz: np.ndarray) -> dict:
    """``geometry_msgs/Pose`` dict from a position (3,) and a (w, x, y, z) quaternion (4,)."""
    return {
        "position": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
        "orientation": {
            "x": float(quat_wxyz[1]),
            "y": float(quat_wxyz[2]),
            "z": float(quat_wxyz[3]),
            "w": float(quat_wxyz[0]),
        },
    }


def pose_arrays(pose: Any) -> tuple[np.ndarray, np.ndarray]:
    """A decoded ``geometry_msgs/Pose`` -> position (3,), quaternion (w, x, y, z) (4,)."""
    p, q = pose.position, pose.orientation
    return np.array([p.x, p.y, p.z], float), np.array([q.w, q.x, q.y, q.z], float)


def joints_msg(pose_aa: np.ndarray, trans_m: np.ndarray, stamp_ns: int, skeleton: Skeleton | None = None) -> dict:
    """One frame's ``geometry_msgs/PoseArray`` of the 52 joint frames in world.

    Args:
        pose_aa: (52, 3) SMPL-H axis-angle [rad].
        trans_m: (3,) SMPL translation [m].
        stamp_ns: frame stamp [ns].
    """
    skel = skeleton or Skeleton.mean_shape()
    pos, rot = skel.forward_kinematics(np.asarray(pose_aa, float), np.asarray(trans_m, float))
    quat = matrix_to_quat(rot)
    return {"header": header(stamp_ns), "poses": [pose_dict(pos[j], quat[j]) for j in range(NUM_JOINTS)]}


def joint_states_msg(pose_aa: np.ndarray, stamp_ns: int) -> dict:
    """One frame's ``sensor_msgs/JointState``: the 153 hinge angles [rad] of joints 1..51."""
    hinges = _HINGES.aa_to_hinges(np.asarray(pose_aa, float)[1:])
    return {
        "header": header(stamp_ns),
        "name": list(JOINT_STATE_NAMES),
        "position": [float(v) for v in hinges],
        "velocity": [],
        "effort": [],
    }


def joint_frames_from_msg(msg: Any, source: str = "human/joints") -> tuple[np.ndarray, np.ndarray]:
    """Decoded PoseArray -> joint positions (52, 3) [m] and rotations (52, 3, 3) (world from joint)."""
    poses = list(msg.poses)
    if len(poses) != NUM_JOINTS:
        raise InputError(source, f"expected {NUM_JOINTS} joint poses, got {len(poses)}", "poses")
    arr = [pose_arrays(p) for p in poses]
    pos = np.stack([a[0] for a in arr])
    quat = np.stack([a[1] for a in arr])
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
        raise InputError(source, "non-finite joint pose", "poses")
    norms = np.linalg.norm(quat, axis=-1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise InputError(
            source, f"joint orientation is not a unit quaternion (norm {norms.min():.4g}..{norms.max():.4g})", "poses"
        )
    return pos, quat_to_matrix(quat)


def smplh_from_joint_frames(
    pos_m: np.ndarray, rot: np.ndarray, skeleton: Skeleton | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Recover SMPL-H params from world joint frames.

    Args:
        pos_m: (..., 52, 3) joint world positions [m].
        rot: (..., 52, 3, 3) joint world rotations.
    Returns:
        pose_aa (..., 52, 3) [rad] and trans_m (..., 3) [m].
    """
    skel = skeleton or Skeleton.mean_shape()
    local = np.empty_like(rot)
    local[..., 0, :, :] = rot[..., 0, :, :]
    parents = skel.parents
    local[..., 1:, :, :] = np.swapaxes(rot[..., parents[1:], :, :], -1, -2) @ rot[..., 1:, :, :]
    return matrix_to_axis_angle(local), pos_m[..., 0, :] - skel.pelvis_rest_m


def hinges_from_joint_states(msg: Any, source: str = "human/joint_states") -> np.ndarray:
    """Decoded JointState -> the 153 hinge angles [rad] in :data:`JOINT_STATE_NAMES` order (matched by name)."""
    names = list(msg.name)
    values = np.asarray(list(msg.position), float)
    if len(names) != len(values):
        raise InputError(source, f"{len(names)} names but {len(values)} positions", "position")
    if tuple(names) == JOINT_STATE_NAMES:
        out = values
    else:
        index = {n: i for i, n in enumerate(names)}
        missing = [n for n in JOINT_STATE_NAMES if n not in index]
        if missing:
            raise InputError(source, f"missing joint names {missing[:3]}{'...' if len(missing) > 3 else ''}", "name")
        out = values[[index[n] for n in JOINT_STATE_NAMES]]
    if not np.all(np.isfinite(out)):
        raise InputError(source, "non-finite joint angle", "position")
    return out


def pose_aa_from_joint_states(msg: Any, global_orient_aa: np.ndarray, source: str = "human/joint_states") -> np.ndarray:
    """Decoded JointState + the global orientation (3,) -> pose_aa (52, 3) [rad]."""
    out = np.empty((NUM_JOINTS, 3))
    out[0] = global_orient_aa
    out[1:] = _HINGES.hinges_to_aa(hinges_from_joint_states(msg, source))
    return out
