"""Small hand-made sequences for tests (no generator needed)."""

from __future__ import annotations

import numpy as np
import trimesh

from repho_ros.body.skeleton import CANONICAL_TO_ZUP, Skeleton
from repho_ros.data.rotations import matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion

#: Height of the standing pelvis above the floor for the built-in skeleton [m].
STAND_PELVIS_Z = 0.9857


def standing_pose(num_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Zero pose rotated upright: pose_aa (T, 52, 3), trans_m (T, 3) with feet on z = 0."""
    skel = Skeleton.mean_shape()
    pose = np.zeros((num_frames, 52, 3))
    pose[:, 0] = matrix_to_axis_angle(CANONICAL_TO_ZUP)
    pelvis_world = np.array([0.0, 0.0, STAND_PELVIS_Z])
    trans = np.tile(pelvis_world - skel.pelvis_rest_m, (num_frames, 1))
    return pose, trans


def standing_box_sequence(num_frames: int = 20, box_size_m: float = 0.3) -> HOISequence:
    pose, trans = standing_pose(num_frames)
    mesh = trimesh.creation.box(extents=(box_size_m,) * 3)
    rot = np.tile(np.eye(3), (num_frames, 1, 1))
    obj_t = np.tile([0.0, -0.6, box_size_m / 2], (num_frames, 1))
    return HOISequence(
        name="fixture_box",
        fps=30.0,
        frame_times_s=np.arange(num_frames) / 30.0,
        valid=np.ones(num_frames, bool),
        human=HumanMotion(pose, np.zeros(10), trans, "neutral"),
        obj=ObjectMotion("boxmedium", mesh, rot, obj_t, 1.0),
    )


def small_refine_configs(ablation: str = "full", **refine):
    """(RefineConfig, EnvConfig) of the ``test`` preset with one ``ablation`` row and ``refine`` overrides,
    on the body preset with one physics thread: the refiner tests' tiny budgets."""
    from repho_ros.train.config import load_refine_config

    cfg, env_cfg = load_refine_config("test", ablation=ablation, overrides={"refine": refine})
    env_cfg.sim.preset = "body"
    env_cfg.num_threads = 1
    return cfg, env_cfg
