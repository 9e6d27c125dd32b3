"""Hand-made scenes for the metric tests (no tests here; imported by test_metrics*.py).

Geometry of the built-in body standing upright (``test.fixtures.standing_pose``), arms out, palms down:
* the left palm is the wrist box of joint 20: its flat bottom face lies 2.1 cm below the wrist joint
  and spans 10 cm along +x from the wrist and +-4.2 cm in y; the thumb hangs off the -y side, the
  forearm ends 2 cm before the wrist (x), the fingers start 9.5 cm out and sit 1.5 cm above the palm;
* the head is a 10 cm sphere; the face looks along -y.
"""

from __future__ import annotations

import numpy as np
import trimesh

from repho_ros.body.geometry import build_shapes
from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.metrics import MetricsConfig
from test.fixtures import standing_pose

#: Small point counts keep each metric call well under a second.
FAST = MetricsConfig(body_points=4000, object_points=2000)


def _joint_pose(joint: int) -> tuple[np.ndarray, np.ndarray]:
    skel = Skeleton.mean_shape()
    pose, trans = standing_pose(1)
    pos, rot = skel.forward_kinematics(pose, trans)
    return pos[0, joint], rot[0, joint]


def _shape(joint: int, kind: str):
    return next(s for s in build_shapes(Skeleton.mean_shape()) if s.body == joint and s.kind == kind)


def palm_geometry() -> dict:
    """World frame facts of the left palm: wrist position, palm bottom height, its x/y extent."""
    wrist, rot = _joint_pose(20)
    palm = _shape(20, "box")
    bottom_local = np.asarray(palm.p0) - np.array([0.0, palm.size[1], 0.0])
    bottom_z = float((wrist + rot @ bottom_local)[2])
    return {"wrist": wrist, "bottom_z": bottom_z}


def sequence_with_object(mesh: trimesh.Trimesh, obj_trans_m: np.ndarray, name: str = "scene") -> HOISequence:
    """The standing body with ``mesh`` at positions obj_trans_m (T, 3), identity rotation, 30 fps."""
    t = len(obj_trans_m)
    pose, trans = standing_pose(t)
    return HOISequence(
        name=name,
        fps=30.0,
        frame_times_s=np.arange(t) / 30.0,
        valid=np.ones(t, bool),
        human=HumanMotion(pose, np.zeros(10), trans, "neutral"),
        obj=ObjectMotion("box", mesh, np.tile(np.eye(3), (t, 1, 1)), np.asarray(obj_trans_m, float), 1.0),
    )


def palm_box(num_frames: int, drop_m: float | np.ndarray = 0.0) -> HOISequence:
    """A 6 x 4.5 x 10 cm box under the left palm, top face ``drop_m`` below the palm's bottom face.

    The footprint (x 3..9 cm from the wrist, y -1..+3.5 cm) stays clear of thumb, forearm and
    fingers, so with drop 0 exactly the palm-face points above it touch (signed distance 0).
    ``drop_m`` may be per frame (T,); negative values push the box up into the palm.
    """
    g = palm_geometry()
    wx, wy, _ = g["wrist"]
    size = np.array([0.06, 0.045, 0.10])
    centre = np.array([wx + 0.06, wy + 0.0125, g["bottom_z"] - size[2] / 2])
    drop = np.broadcast_to(np.asarray(drop_m, float), (num_frames,))
    obj_t = np.tile(centre, (num_frames, 1))
    obj_t[:, 2] -= drop
    return sequence_with_object(trimesh.creation.box(extents=size), obj_t, "palm_box")


def head_box(num_frames: int, depth_m: float | np.ndarray) -> HOISequence:
    """A 10 cm cube in front of the face whose back face is ``depth_m`` inside the head sphere."""
    head, rot = _joint_pose(15)
    sphere = _shape(15, "sphere")
    centre = head + rot @ np.asarray(sphere.p0)
    front_y = centre[1] - sphere.size[0]
    depth = np.broadcast_to(np.asarray(depth_m, float), (num_frames,))
    obj_t = np.tile([centre[0], 0.0, centre[2]], (num_frames, 1))
    obj_t[:, 1] = front_y + depth - 0.05
    return sequence_with_object(trimesh.creation.box(extents=(0.1, 0.1, 0.1)), obj_t, "head_box")


def rigidly_moved(seq: HOISequence, rot: np.ndarray, trans_m: np.ndarray) -> HOISequence:
    """The whole scene (human and object) moved by x -> rot @ x + trans_m."""
    out = seq.copy()
    pelvis_rest = Skeleton.mean_shape().pelvis_rest_m
    root = axis_angle_to_matrix(seq.human.pose_aa[:, 0])
    out.human.pose_aa[:, 0] = matrix_to_axis_angle(rot @ root)
    pelvis = seq.human.trans_m + pelvis_rest
    out.human.trans_m[:] = pelvis @ rot.T + trans_m - pelvis_rest
    out.obj.rot[:] = rot @ seq.obj.rot
    out.obj.trans_m[:] = seq.obj.trans_m @ rot.T + trans_m
    return out
