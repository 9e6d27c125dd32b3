"""Small hand-built HOI sequences for checking the simulation (tests, benchmarks, demos).

``holding_box_sequence``: the mean-shape body stands with its upper arms down and forearms forward,
palms facing each other, a box squeezed between the palms (``squeeze_m`` into each palm); after
``hold_frames`` the elbows flex by ``lift_deg`` and the box follows the palms.
"""

from __future__ import annotations

import numpy as np
import trimesh

from repho_ros.body.skeleton import CANONICAL_TO_ZUP, Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion

#: Palm centre and palm normal (-y) of the wrist box, in the wrist frame (left hand; x mirrored on the right).
PALM_CENTRE = np.array([0.06, -0.005, 0.0])
PALM_HALF_THICKNESS_M = 0.016


def _r(axis: int, angle: float) -> np.ndarray:
    v = np.zeros(3)
    v[axis] = angle
    return axis_angle_to_matrix(v)


def standing_pose(num_frames: int, pelvis_z_m: float = 0.9857) -> tuple[np.ndarray, np.ndarray]:
    """Zero pose upright: pose_aa (T, 52, 3), trans_m (T, 3) (the feet touch z = 0 at the default height)."""
    skel = Skeleton.mean_shape()
    pose = np.zeros((num_frames, 52, 3))
    pose[:, 0] = matrix_to_axis_angle(CANONICAL_TO_ZUP)
    trans = np.tile(np.array([0.0, 0.0, pelvis_z_m]) - skel.pelvis_rest_m, (num_frames, 1))
    return pose, trans


def holding_box_sequence(
    num_frames: int = 45,
    squeeze_m: float = 0.01,
    lift_deg: float = 40.0,
    hold_frames: int = 5,
    depth_m: float = 0.06,
    height_m: float = 0.08,
    fps: float = 30.0,
) -> HOISequence:
    """A box held between the palms and lifted by flexing the elbows (see the module docstring).

    The box (template centred) is ``gap + 2 squeeze_m`` wide between the palms, ``depth_m`` along the
    forearms and ``height_m`` tall; its pose follows the palm midpoint and the forearm rotation.
    """
    skel = Skeleton.mean_shape()
    pose, trans = standing_pose(num_frames)
    beta = np.deg2rad(np.concatenate([np.zeros(hold_frames), np.linspace(0.0, lift_deg, num_frames - hold_frames)]))
    centres, surfaces = [], []
    for t in range(num_frames):
        for shoulder, elbow, side in ((16, 18, 1.0), (17, 19, -1.0)):
            r_sh = _r(2, -side * np.pi / 2)  # upper arm down
            r_el = _r(1, -side * np.pi / 2)  # forearm forward, palm facing inward
            pose[t, shoulder] = matrix_to_axis_angle(r_sh)
            pose[t, elbow] = matrix_to_axis_angle(r_sh.T @ _r(0, -beta[t]) @ r_sh @ r_el)
        pos, rot = skel.forward_kinematics(pose[t], trans[t])
        c = [pos[w] + rot[w] @ (PALM_CENTRE * [s, 1, 1]) for w, s in ((20, 1.0), (21, -1.0))]
        centres.append(0.5 * (c[0] + c[1]))
        surfaces.append(
            [c[0] + rot[20] @ [0, -PALM_HALF_THICKNESS_M, 0], c[1] + rot[21] @ [0, -PALM_HALF_THICKNESS_M, 0]]
        )
    gap = float(np.linalg.norm(surfaces[0][0] - surfaces[0][1]))
    mesh = trimesh.creation.box(extents=(gap + 2 * squeeze_m, depth_m, height_m))
    obj_rot = np.array([CANONICAL_TO_ZUP @ _r(0, -(b - beta[0])) @ CANONICAL_TO_ZUP.T for b in beta])
    return HOISequence(
        name="holding_box",
        fps=fps,
        frame_times_s=np.arange(num_frames) / fps,
        valid=np.ones(num_frames, bool),
        human=HumanMotion(pose, np.zeros(10), trans, "neutral"),
        obj=ObjectMotion("box", mesh, obj_rot, np.array(centres), 1.0),
        meta={"scene": "holding_box", "squeeze_m": squeeze_m, "lift_deg": lift_deg},
    )
