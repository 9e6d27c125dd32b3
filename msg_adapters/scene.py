"""Object, mesh, sequence info, per-frame status and end signal <-> standard messages.

- Object pose: ``geometry_msgs/PoseStamped``, position = object centre ``t`` [m], orientation =
  world-from-object rotation ``R`` (``V_world = scale * R @ V_template + t``).
- Object mesh: ``shape_msgs/Mesh`` of the mean-centred template [m] before ``scale``.
- Sequence info: ``std_msgs/String`` with JSON ``{"format": "repho-sequence-info-1", "name", "fps",
  "num_frames", "frame_times_s", "start_stamp_ns", "betas", "gender", "obj_name", "obj_scale",
  "world_from_source", "world_convention", "skeleton_pelvis_rest_m", "meta"}``, plus ``"revision"`` (int)
  when the namespace is republished as the result improves (``/repho/refined``: live results). Frame
  ``t`` has the stamp ``start_stamp_ns + round(frame_times_s[t] * 1e9)``.
- Frame status: ``diagnostic_msgs/DiagnosticArray`` with one status named ``repho/frame``; level OK
  (0) for a valid frame, WARN (1) for an invalid one; key/values ``frame_index``, ``valid`` (0/1),
  ``contact_left_hand``, ``contact_right_hand`` (0/1) and ``hand_object_dist_left_m``,
  ``hand_object_dist_right_m`` (closest hand joint to the object surface, geometric proxy; contact when
  below ``CONTACT_THRESHOLD_M``), plus ``revision`` when the info carries one.
- End of sequence: ``std_msgs/String`` JSON ``{"format": "repho-end-1", "name", "num_frames",
  "frames_published", "loop"}``, plus ``"revision"`` (int) and ``"final"`` (bool: no later revision
  follows) on a republished namespace. Readers of the ``-1`` formats ignore the extra keys.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import trimesh

from msg_adapters.human import header, pose_arrays, pose_dict
from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND, Skeleton
from repho_ros.data.rotations import matrix_to_quat, quat_to_matrix
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError

INFO_FORMAT = "repho-sequence-info-1"
END_FORMAT = "repho-end-1"
STATUS_NAME = "repho/frame"
#: A hand is in contact when one of its joints is closer than this to the object surface [m].
CONTACT_THRESHOLD_M = 0.025
STATUS_KEYS = (
    "frame_index",
    "valid",
    "contact_left_hand",
    "contact_right_hand",
    "hand_object_dist_left_m",
    "hand_object_dist_right_m",
)


def frame_stamps_ns(start_stamp_ns: int, frame_times_s: np.ndarray) -> np.ndarray:
    """(T,) int64 stamps: sequence start + frame time."""
    return int(start_stamp_ns) + np.round(np.asarray(frame_times_s, float) * 1e9).astype(np.int64)


def object_pose_msg(rot: np.ndarray, trans_m: np.ndarray, stamp_ns: int) -> dict:
    """``geometry_msgs/PoseStamped`` dict from R (3, 3) and t (3,) [m]."""
    return {
        "header": header(stamp_ns),
        "pose": pose_dict(np.asarray(trans_m, float), matrix_to_quat(np.asarray(rot, float))),
    }


def object_pose_from_msg(msg: Any, source: str = "object/pose") -> tuple[np.ndarray, np.ndarray]:
    """Decoded PoseStamped -> R (3, 3), t (3,) [m]."""
    pos, quat = pose_arrays(msg.pose)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
        raise InputError(source, "non-finite object pose", "pose")
    if abs(np.linalg.norm(quat) - 1.0) > 1e-3:
        raise InputError(
            source, f"object orientation is not a unit quaternion (norm {np.linalg.norm(quat):.4g})", "pose"
        )
    return quat_to_matrix(quat), pos


def mesh_msg(mesh: trimesh.Trimesh) -> dict:
    """``shape_msgs/Mesh`` dict of a template mesh."""
    return {
        "triangles": [{"vertex_indices": [int(a), int(b), int(c)]} for a, b, c in np.asarray(mesh.faces)],
        "vertices": [{"x": float(x), "y": float(y), "z": float(z)} for x, y, z in np.asarray(mesh.vertices, float)],
    }


def mesh_from_msg(msg: Any, source: str = "object_mesh") -> trimesh.Trimesh:
    """Decoded ``shape_msgs/Mesh`` -> trimesh (not processed, vertex order kept)."""
    verts = np.array([[v.x, v.y, v.z] for v in msg.vertices], float).reshape(-1, 3)
    faces = np.array([list(t.vertex_indices) for t in msg.triangles], np.int64).reshape(-1, 3)
    if len(verts) == 0 or len(faces) == 0:
        raise InputError(source, "empty object mesh", "vertices")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(source, f"triangle index {faces.max()} out of range for {len(verts)} vertices", "triangles")
    if not np.all(np.isfinite(verts)):
        raise InputError(source, "non-finite mesh vertex", "vertices")
    return trimesh.Trimesh(verts, faces, process=False)


def info_msg(seq: HOISequence, start_stamp_ns: int, revision: int | None = None) -> dict:
    """``std_msgs/String`` dict with the sequence info JSON (``revision``: live-result number, if any)."""
    skel = Skeleton.mean_shape()
    info = {
        "format": INFO_FORMAT,
        "name": seq.name,
        "fps": float(seq.fps),
        "num_frames": seq.num_frames,
        "frame_times_s": [float(t) for t in seq.frame_times_s],
        "start_stamp_ns": int(start_stamp_ns),
        "betas": [float(b) for b in seq.human.betas],
        "gender": seq.human.gender,
        "obj_name": seq.obj.name,
        "obj_scale": float(seq.obj.scale),
        "world_from_source": np.asarray(seq.world_from_source, float).tolist(),
        "world_convention": seq.world_convention,
        "skeleton_pelvis_rest_m": skel.pelvis_rest_m.tolist(),
        "meta": json.loads(json.dumps(seq.meta, default=str)),
    }
    if revision is not None:
        info["revision"] = int(revision)
    return {"data": json.dumps(info)}


def _tagged_json(msg: Any, source: str, what: str, fmt: str) -> dict:
    """The JSON object carried by a decoded ``std_msgs/String`` whose ``format`` is ``fmt``; InputError naming
    ``source`` when it is not JSON (``what`` names the content in the message) or of another format."""
    try:
        data = json.loads(msg.data)
    except ValueError as exc:
        raise InputError(source, f"{what} is not JSON: {exc}", "data") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise InputError(source, f"not a {fmt} message", "format")
    return data


def info_from_msg(msg: Any, source: str = "sequence_info") -> dict:
    """Decoded String -> the info dict (checked)."""
    info = _tagged_json(msg, source, "sequence info", INFO_FORMAT)
    for key in ("name", "fps", "num_frames", "frame_times_s", "start_stamp_ns", "betas", "obj_name", "obj_scale"):
        if key not in info:
            raise InputError(source, "missing key", key)
    if len(info["frame_times_s"]) != info["num_frames"]:
        raise InputError(
            source, f"{len(info['frame_times_s'])} frame times for {info['num_frames']} frames", "frame_times_s"
        )
    return info


def end_msg(
    name: str, num_frames: int, frames_published: int, loop: int = 0, revision: int | None = None, final: bool = True
) -> dict:
    """``std_msgs/String`` dict of the end-of-sequence signal (``revision`` / ``final`` for live results)."""
    end = {
        "format": END_FORMAT,
        "name": name,
        "num_frames": int(num_frames),
        "frames_published": int(frames_published),
        "loop": int(loop),
    }
    if revision is not None:
        end.update(revision=int(revision), final=bool(final))
    return {"data": json.dumps(end)}


def end_from_msg(msg: Any, source: str = "end_of_sequence") -> dict:
    """Decoded String -> the end-of-sequence dict (checked)."""
    return _tagged_json(msg, source, "end signal", END_FORMAT)


def hand_object_distances(seq: HOISequence, joints_m: np.ndarray | None = None) -> np.ndarray:
    """(T, 2) distance [m] from the closest left / right hand joint to the object surface.

    Args:
        joints_m: (T, 52, 3) joint positions if already computed (forward kinematics otherwise).
    """
    if joints_m is None:
        joints_m, _ = Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    hands = np.asarray(joints_m)[:, list(LEFT_HAND) + list(RIGHT_HAND)]  # (T, 32, 3)
    local = np.einsum("tji,tkj->tki", seq.obj.rot, hands - seq.obj.trans_m[:, None, :]) / seq.obj.scale
    _, dist, _ = trimesh.proximity.closest_point(seq.obj.mesh, local.reshape(-1, 3))
    dist = dist.reshape(len(hands), -1) * seq.obj.scale
    n_left = len(LEFT_HAND)
    return np.stack([dist[:, :n_left].min(axis=1), dist[:, n_left:].min(axis=1)], axis=1)


def status_msg(
    frame_index: int, valid: bool, hand_dist_m: np.ndarray, stamp_ns: int, name: str = "", revision: int | None = None
) -> dict:
    """``diagnostic_msgs/DiagnosticArray`` dict of one frame's status."""
    contact = np.asarray(hand_dist_m) < CONTACT_THRESHOLD_M
    values = [
        int(frame_index),
        int(bool(valid)),
        int(contact[0]),
        int(contact[1]),
        float(hand_dist_m[0]),
        float(hand_dist_m[1]),
    ]
    items = [{"key": k, "value": repr(v)} for k, v in zip(STATUS_KEYS, values)]
    if revision is not None:
        items.append({"key": "revision", "value": str(int(revision))})
    return {
        "header": header(stamp_ns),
        "status": [
            {
                "level": 0 if valid else 1,
                "name": STATUS_NAME,
                "message": "valid" if valid else "invalid",
                "hardware_id": name,
                "values": items,
            }
        ],
    }


def status_from_msg(msg: Any, source: str = "frame_status") -> dict:
    """Decoded DiagnosticArray -> {frame_index: int, valid: bool, contact_left_hand: bool, ...}."""
    for status in msg.status:
        if status.name == STATUS_NAME:
            kv = {item.key: item.value for item in status.values}
            missing = [k for k in STATUS_KEYS if k not in kv]
            if missing:
                raise InputError(source, f"missing status keys {missing}", "status.values")
            try:
                revision = {"revision": int(kv["revision"])} if "revision" in kv else {}
                return {
                    **revision,
                    "frame_index": int(kv["frame_index"]),
                    "valid": kv["valid"] == "1",
                    "contact_left_hand": kv["contact_left_hand"] == "1",
                    "contact_right_hand": kv["contact_right_hand"] == "1",
                    "hand_object_dist_left_m": float(kv["hand_object_dist_left_m"]),
                    "hand_object_dist_right_m": float(kv["hand_object_dist_right_m"]),
                }
            except ValueError as exc:
                raise InputError(source, f"bad status value: {exc}", "status.values") from None
    raise InputError(source, f"no status named {STATUS_NAME!r}", "status")
