"""Test data for the format tests: a standing person with some motion, a moving box, random cameras.

(No tests here; shared by test_formats*.py.)
"""

from __future__ import annotations

from pathlib import Path

import joblib
import numpy as np

from repho_ros.body.skeleton import CANONICAL_TO_ZUP
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle, rot_z
from repho_ros.data.sequence import HOISequence
from repho_ros.formats.transform import invert_rigid, rigid
from test.fixtures import standing_box_sequence


def moving_sequence(num_frames: int = 45) -> HOISequence:
    """Feet on the floor (one lifted for a while), turning and drifting body, swinging arms, a box lifted
    and turned. World convention; the floor is z = 0 under the planted feet."""
    seq = standing_box_sequence(num_frames)
    t = np.arange(num_frames) / num_frames
    yaw = 0.4 * np.sin(2 * np.pi * t)
    pose = seq.human.pose_aa
    pose[:, 0] = matrix_to_axis_angle(rot_z(yaw) @ CANONICAL_TO_ZUP)
    seq.human.trans_m[:, 0] += 0.3 * t
    seq.human.trans_m[:, 1] += 0.1 * np.sin(2 * np.pi * t)
    pose[:, 3, 0] = 0.25 * np.sin(2 * np.pi * t)  # spine1 bends forward/back
    pose[:, 16, 2] = -1.1 + 0.3 * np.sin(4 * np.pi * t)  # shoulders lower the arms
    pose[:, 17, 2] = 1.1 - 0.3 * np.sin(4 * np.pi * t)
    pose[:, 18, 1] = -0.6  # elbows bent
    pose[:, 19, 1] = 0.6
    lift = slice(num_frames // 4, num_frames // 4 + 8)
    pose[lift, 2, 0] = -0.5  # right hip flexed, knee bent: right foot off the floor
    pose[lift, 5, 0] = 0.8
    seq.obj.trans_m[:, 2] += 0.5 * np.sin(np.pi * t)
    seq.obj.rot = axis_angle_to_matrix(np.stack([0.3 * t, 0 * t, 1.2 * t], axis=1))
    seq.human.betas = np.linspace(-0.5, 0.5, 10)
    seq.human.gender = "female"
    seq.name = "Date03_Sub03_boxmedium"
    return seq


def random_pose_sequence(rng: np.random.Generator, num_frames: int = 12) -> HOISequence:
    """Arbitrary poses (angles < pi for the global orientation), translations, object poses, scale 1.3,
    two invalid frames: for exact round trips."""
    seq = standing_box_sequence(num_frames)
    seq.human.pose_aa = rng.normal(scale=0.4, size=(num_frames, 52, 3))
    g = rng.normal(size=(num_frames, 3))
    seq.human.pose_aa[:, 0] = g / np.linalg.norm(g, axis=1, keepdims=True) * rng.uniform(0.1, 3.0, (num_frames, 1))
    seq.human.trans_m = rng.normal(scale=0.5, size=(num_frames, 3))
    seq.human.betas = rng.normal(size=10)
    seq.obj.rot = axis_angle_to_matrix(rng.normal(size=(num_frames, 3)))
    seq.obj.trans_m = rng.normal(size=(num_frames, 3))
    seq.obj.scale = 1.3
    seq.valid[[i for i in (3, 7) if i < num_frames]] = False
    seq.human.gender = "male"
    seq.name = "Date01_Sub01_boxmedium_hand"
    return seq


def random_camera(rng: np.random.Generator, target=(0.0, 0.0, 0.9)) -> np.ndarray:
    """camera_from_world (4, 4) of an OpenCV camera (x right, y down, z forward) 2.5-3.5 m away at
    1.0-1.6 m height, looking at ``target`` with a random roll of up to 10 deg."""
    yaw = rng.uniform(-np.pi, np.pi)
    dist = rng.uniform(2.5, 3.5)
    centre = np.array([dist * np.cos(yaw), dist * np.sin(yaw), rng.uniform(1.0, 1.6)])
    fwd = np.asarray(target) - centre
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    roll = np.radians(rng.uniform(-10, 10))
    x = np.cos(roll) * right + np.sin(roll) * down
    y = -np.sin(roll) * right + np.cos(roll) * down
    world_from_camera = rigid(np.stack([x, y, fwd], axis=1), centre)
    return invert_rigid(world_from_camera)


def edit_pickle(path: Path, **changes) -> Path:
    """Rewrite a pickle with keys replaced (value None deletes the key)."""
    data = joblib.load(path)
    for key, val in changes.items():
        if val is None:
            data.pop(key)
        else:
            data[key] = val
    joblib.dump(data, path)
    return path


def edit_npz(path: Path, **changes) -> Path:
    """Rewrite an .npz with keys replaced (value None deletes the key)."""
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    for key, val in changes.items():
        if val is None:
            data.pop(key)
        else:
            data[key] = val
    np.savez(path, **data)
    return path
