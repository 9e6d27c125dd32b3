"""Frame changes and the camera -> world estimate (up direction and floor from the feet)."""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.body.geometry import sample_body_surface
from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.errors import InputError
from repho_ros.formats import (
    WorldFrameConfig,
    estimate_world_frame,
    fit_floor,
    invert_rigid,
    load_any,
    rigid,
    transform_sequence,
    write_behave,
    write_vistracker,
)
from test.fixtures import STAND_PELVIS_Z
from test.test_formats_data import moving_sequence, random_camera

SKEL = Skeleton.mean_shape()


def _truth(cam: np.ndarray) -> tuple[np.ndarray, float]:
    """Up direction and floor height (up . x on the floor) in the camera frame."""
    up = cam[:3, :3] @ [0.0, 0.0, 1.0]
    return up, float(up @ cam[:3, 3])


def _floor_error_m(fit, cam_seq, cam) -> float:
    """Height [m] above the true floor of the estimated floor below the person's mean pelvis."""
    up, floor = _truth(cam)
    p = (cam_seq.human.trans_m + SKEL.pelvis_rest_m).mean(axis=0)
    q = p - (fit.up @ p - fit.floor_height_m) * fit.up
    return float(up @ q - floor)


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def test_frame_change_moves_the_body_and_object_rigidly(rng):
    seq = moving_sequence(10)
    mat = rigid(axis_angle_to_matrix(rng.normal(size=3)), rng.normal(size=3))
    moved = transform_sequence(seq, mat)
    pos0, rot0 = SKEL.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    pos1, rot1 = SKEL.forward_kinematics(moved.human.pose_aa, moved.human.trans_m)
    assert np.abs(pos1 - (pos0 @ mat[:3, :3].T + mat[:3, 3])).max() < 1e-9
    assert np.abs(rot1 - mat[:3, :3] @ rot0).max() < 1e-9
    assert np.abs(moved.obj.vertices() - (seq.obj.vertices() @ mat[:3, :3].T + mat[:3, 3])).max() < 1e-9
    back = transform_sequence(moved, invert_rigid(mat))
    assert np.abs(back.human.trans_m - seq.human.trans_m).max() < 1e-9
    assert np.allclose(back.world_from_source, np.eye(4), atol=1e-12)


def test_transform_rejects_a_non_rigid_matrix(box_sequence):
    with pytest.raises(InputError, match="rotation"):
        transform_sequence(box_sequence, np.diag([1.0, 1.0, 2.0, 1.0]))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_up_and_floor_from_a_random_camera(seed):
    rng = np.random.default_rng(seed)
    seq = moving_sequence(45)
    cam = random_camera(rng)
    cam_seq = transform_sequence(seq, cam)
    fit = fit_floor(cam_seq)
    up, floor = _truth(cam)
    assert _angle_deg(fit.up, up) < 2.0
    assert abs(_floor_error_m(fit, cam_seq, cam)) < 0.01
    # noiseless data: far better than the budget (the camera is 3 m away: 0.1 deg is 5 mm there)
    assert _angle_deg(fit.up, up) < 0.1 and abs(_floor_error_m(fit, cam_seq, cam)) < 0.001
    assert abs(fit.floor_height_m - floor) < 0.01


@pytest.mark.parametrize("kind", ["jitter", "depth_drift"])
def test_estimate_holds_with_noisy_reconstructions(kind, rng):
    cam = random_camera(rng)
    cam_seq = transform_sequence(moving_sequence(60), cam)
    pelvis = cam_seq.human.trans_m + SKEL.pelvis_rest_m
    if kind == "jitter":  # 1 cm root jitter, ~1 deg on every joint, each frame independent
        cam_seq.human.trans_m += rng.normal(scale=0.01, size=pelvis.shape)
        cam_seq.human.pose_aa += rng.normal(scale=0.02, size=cam_seq.human.pose_aa.shape)
    else:  # the whole body slides up to 10 cm along the camera ray, smoothly
        drift = 0.1 * np.sin(4 * np.pi * np.arange(60) / 60)  # zero mean: the feet stay on the floor on average
        cam_seq.human.trans_m += drift[:, None] * pelvis / np.linalg.norm(pelvis, axis=1, keepdims=True)
        cam_seq.human.pose_aa += rng.normal(scale=0.01, size=cam_seq.human.pose_aa.shape)
    fit = fit_floor(cam_seq)
    assert _angle_deg(fit.up, _truth(cam)[0]) < 2.0
    assert abs(_floor_error_m(fit, cam_seq, cam)) < 0.01


def test_person_standing_still_still_gives_the_floor(box_sequence, rng):
    cam = random_camera(rng)
    cam_seq = transform_sequence(box_sequence, cam)
    fit = fit_floor(cam_seq)
    assert _angle_deg(fit.up, _truth(cam)[0]) < 0.5 and abs(_floor_error_m(fit, cam_seq, cam)) < 0.002


def test_loaded_world_is_z_up_with_feet_on_the_floor(tmp_path, rng):
    seq = moving_sequence(45)
    cam = random_camera(rng)
    back = load_any(write_behave(seq, tmp_path, cam))
    assert back.world_convention == "z_up_gravity_-z_floor_z0"
    pos, rot = SKEL.forward_kinematics(back.human.pose_aa, back.human.trans_m)
    # origin on the floor below the first pelvis, at standing height
    assert np.allclose(pos[0, 0, :2], 0.0, atol=1e-9)
    assert abs(pos[0, 0, 2] - STAND_PELVIS_Z) < 0.01
    # the lowest body point over the sequence is on the floor
    pts, _ = sample_body_surface(SKEL, 500).world(pos, rot)
    assert abs(pts[..., 2].min()) < 0.01
    # the camera looks along +Y of the world (its x axis is laid flat along +X)
    world_from_cam = back.world_from_source
    view = world_from_cam[:3, :3] @ [0.0, 0.0, 1.0]
    assert view[1] > 0.9
    assert abs((world_from_cam[:3, :3] @ [1.0, 0.0, 0.0])[1]) < 1e-9
    info = back.meta["world_frame"]
    assert _angle_deg(np.array(info["up_in_source"]), _truth(cam)[0]) < 2.0


def test_world_origin_options(rng):
    seq = transform_sequence(moving_sequence(20), random_camera(rng))
    cam_origin = estimate_world_frame(seq, WorldFrameConfig(origin="camera"))
    # the camera sits above the world origin
    camera_in_world = (cam_origin.world_from_source @ invert_rigid(seq.world_from_source))[:3, 3]
    assert np.allclose(camera_in_world[:2], 0.0, atol=1e-9) and 1.0 < camera_in_world[2] < 1.6
    with pytest.raises(InputError, match="origin"):
        estimate_world_frame(seq, WorldFrameConfig(origin="elsewhere"))


def test_vistracker_load_estimates_the_same_world(tmp_path, rng):
    seq = moving_sequence(30)
    cam = random_camera(rng)
    a = load_any(write_vistracker(seq, tmp_path / "v", cam))
    b = load_any(write_behave(seq, tmp_path / "b", cam))
    assert np.abs(a.world_from_source - b.world_from_source).max() < 1e-4
