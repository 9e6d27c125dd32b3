"""VisTracker-like noise model: determinism, zero noise, and what each effect changes."""

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND, Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, rotation_angle_between
from repho_ros.errors import InputError
from repho_ros.synth import NoiseConfig, apply_noise, generate
from repho_ros.synth.camera import camera_centre, viewing_axis
from repho_ros.synth.contacts import hand_object_distance
from repho_ros.synth.noise import outward_normal


@cache
def gt():
    return generate("lift_box", 1)


def only(**kwargs) -> NoiseConfig:
    """Every effect off except the given ones."""
    return replace(NoiseConfig.zero(), **kwargs)


def test_same_seed_same_noise_and_seeds_differ():
    a, b, c = apply_noise(gt(), None, 3), apply_noise(gt(), None, 3), apply_noise(gt(), None, 4)
    assert np.array_equal(a.human.pose_aa, b.human.pose_aa) and np.array_equal(a.obj.trans_m, b.obj.trans_m)
    assert np.array_equal(a.valid, b.valid)
    assert not np.allclose(a.human.trans_m, c.human.trans_m)


def test_zero_magnitudes_give_the_ground_truth_back_and_the_input_is_untouched():
    before = gt().human.pose_aa.copy()
    noisy = apply_noise(gt(), NoiseConfig(), 0)
    assert np.array_equal(gt().human.pose_aa, before) and gt().valid.all()
    assert not np.allclose(noisy.human.pose_aa, before)
    z = apply_noise(gt(), NoiseConfig.zero(), 0)
    assert np.array_equal(z.human.pose_aa, gt().human.pose_aa) and np.array_equal(z.human.trans_m, gt().human.trans_m)
    assert np.array_equal(z.obj.rot, gt().obj.rot) and np.array_equal(z.obj.trans_m, gt().obj.trans_m)
    assert z.valid.all()


def test_default_noise_is_a_valid_sequence_with_provenance():
    noisy = apply_noise(gt(), None, 1)
    noisy.validate("noisy")
    assert noisy.meta["camera_from_world"] == gt().meta["camera_from_world"]
    assert noisy.meta["noise_config"]["depth_drift_m"] == NoiseConfig().depth_drift_m
    assert noisy.meta["source"] == gt().name and noisy.name.endswith("_noisy")
    assert 0.5 < noisy.valid.mean() < 1.0  # some frames dropped by default


def test_dropped_frames_are_invalid_and_hold_the_last_valid_values():
    noisy = apply_noise(gt(), only(dropout_rate=0.1, dropout_mean_frames=3.0), 7)
    bad = np.nonzero(~noisy.valid)[0]
    assert len(bad) > 5
    assert np.array_equal(noisy.human.pose_aa[noisy.valid], gt().human.pose_aa[noisy.valid])
    for f in bad[bad > 0]:
        prev = max(i for i in range(f) if noisy.valid[i])
        assert np.array_equal(noisy.human.trans_m[f], gt().human.trans_m[prev])
        assert np.array_equal(noisy.obj.rot[f], gt().obj.rot[prev])


def test_depth_drift_moves_along_the_camera_rays():
    noisy = apply_noise(gt(), only(depth_drift_m=0.1), 2)
    cam = np.asarray(gt().meta["camera_from_world"])
    d = noisy.human.trans_m - gt().human.trans_m
    ray = gt().human.trans_m - camera_centre(cam)
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    big = np.linalg.norm(d, axis=1) > 1e-3
    assert big.mean() > 0.8
    # along the ray to the person, hence mostly along the optical axis
    assert np.allclose(np.cross(d, ray)[big], 0.0, atol=1e-12)
    along_axis = np.abs(d[big] @ viewing_axis(cam)) / np.linalg.norm(d[big], axis=1)
    assert along_axis.min() > 0.9
    # the object drifts with the scene (no extra drift configured): same signed amount along its own ray
    od = noisy.obj.trans_m - gt().obj.trans_m
    oray = gt().obj.trans_m - camera_centre(cam)
    oray /= np.linalg.norm(oray, axis=1, keepdims=True)
    assert np.allclose(np.sum(od * oray, 1), np.sum(d * ray, 1))
    assert np.array_equal(noisy.human.pose_aa, gt().human.pose_aa)
    # low frequency (0.3 Hz cutoff at 30 fps): neighbouring frames almost the same
    amount = np.sum(d * ray, 1) - np.sum(d * ray, 1).mean()
    assert np.sum(amount[1:] * amount[:-1]) / np.sum(amount * amount) > 0.99


def test_joint_jitter_is_temporally_correlated_and_of_the_set_size():
    noisy = apply_noise(gt(), only(joint_rot_std_rad=0.05, rot_cutoff_hz=2.0), 5)
    err = rotation_angle_between(
        axis_angle_to_matrix(gt().human.pose_aa[:, 1:22]), axis_angle_to_matrix(noisy.human.pose_aa[:, 1:22])
    )
    assert 0.02 < np.sqrt(np.mean(err**2)) < 0.1
    e = err - err.mean(axis=0)
    lag1 = np.sum(e[1:] * e[:-1]) / np.sum(e * e)
    assert lag1 > 0.8  # 2 Hz cutoff at 30 fps: neighbouring frames nearly agree
    assert np.array_equal(noisy.human.pose_aa[:, 22:], gt().human.pose_aa[:, 22:])  # fingers untouched
    assert np.array_equal(noisy.human.trans_m, gt().human.trans_m)
    assert np.array_equal(noisy.obj.trans_m, gt().obj.trans_m)


def test_root_and_object_jitter_change_only_their_targets():
    noisy = apply_noise(gt(), only(root_jitter_m=0.02), 1)
    rms = np.sqrt(np.mean(np.sum((noisy.human.trans_m - gt().human.trans_m) ** 2, 1)))
    assert 0.01 < rms < 0.04 and np.array_equal(noisy.obj.trans_m, gt().obj.trans_m)
    noisy = apply_noise(gt(), only(obj_rot_jitter_rad=0.05), 1)
    ang = rotation_angle_between(noisy.obj.rot, gt().obj.rot)
    assert 0.02 < np.sqrt(np.mean(ang**2)) < 0.1 and np.array_equal(noisy.obj.trans_m, gt().obj.trans_m)


def test_occlusion_freeze_holds_the_object_then_recovers():
    cfg = only(
        occlusion_rate_hz=0.5, occlusion_freeze_prob=1.0, occlusion_duration_s=(0.5, 0.5), occlusion_recover_s=0.2
    )
    noisy = apply_noise(gt(), cfg, 11)
    segs = noisy.meta["occlusions"]
    assert segs and all(s["mode"] == "freeze" for s in segs)
    s = segs[0]
    a, b = s["start"], s["stop"]
    assert np.allclose(noisy.obj.trans_m[a:b], gt().obj.trans_m[a])
    assert np.allclose(noisy.obj.rot[a:b], gt().obj.rot[a])
    untouched = np.ones(noisy.num_frames, bool)  # 0.2 s (6 frames) after an occlusion: tracking again
    for seg in segs:
        untouched[seg["start"] : seg["stop"] + 6] = False
    assert untouched.sum() > 30
    assert np.allclose(noisy.obj.trans_m[untouched], gt().obj.trans_m[untouched])


def test_occlusion_drift_moves_the_object_away():
    cfg = only(
        occlusion_rate_hz=0.5, occlusion_freeze_prob=0.0, occlusion_duration_s=(0.6, 0.6), occlusion_drift_mps=0.3
    )
    noisy = apply_noise(gt(), cfg, 0)
    segs = sorted(noisy.meta["occlusions"], key=lambda s: s["start"])
    a, b = segs[0]["start"], segs[0]["stop"]
    assert b - a == 18 and all(s["start"] > b + 6 for s in segs[1:])  # this seed: the first one stands alone
    gap = np.linalg.norm(noisy.obj.trans_m[a:b] - gt().obj.trans_m[a:b], axis=1)
    assert np.allclose(gap, 0.3 * np.arange(1, 19) / 30)  # drifting at 0.3 m/s for 0.6 s
    assert np.allclose(noisy.obj.trans_m[:a], gt().obj.trans_m[:a])


def test_floor_offset_only_moves_a_resting_object_vertically():
    noisy = apply_noise(gt(), only(floor_offset_m=0.02), 3)
    d = noisy.obj.trans_m - gt().obj.trans_m
    assert np.allclose(d[:, :2], 0.0)
    lowest = gt().obj.vertices()[..., 2].min(axis=1)
    assert np.abs(d[:15, 2]).max() > 1e-4  # resting at the start: sinks or floats
    lifted = lowest > 0.3
    assert lifted.any() and np.allclose(d[lifted, 2], 0.0, atol=1e-9)  # no floor effect in the air


def test_hand_offsets_only_where_the_hands_touch():
    noisy = apply_noise(gt(), only(hand_offset_m=0.03), 3)
    d = np.linalg.norm(noisy.obj.trans_m - gt().obj.trans_m, axis=1)
    a, b = gt().meta["hold_segments"][0]
    assert np.allclose(d[:5], 0.0, atol=1e-9)  # standing apart at the start
    assert d[a + 10 : b - 10].max() > 0.005


def test_a_sequence_without_a_camera_gets_one(box_sequence):
    noisy = apply_noise(box_sequence, None, 0)
    cam = np.asarray(noisy.meta["camera_from_world"])
    assert cam.shape == (4, 4) and np.allclose(cam[:3, :3] @ cam[:3, :3].T, np.eye(3))
    assert 2.0 < np.linalg.norm(camera_centre(cam)[:2] - box_sequence.human.trans_m[0, :2]) < 4.0
    assert "camera_from_world" not in box_sequence.meta


def test_negative_magnitude_is_an_input_error():
    with pytest.raises(InputError, match="depth_drift_m"):
        apply_noise(gt(), only(depth_drift_m=-0.1), 0)


def _held_both_hands(margin: int = 15) -> np.ndarray:
    """(T,) bool: both hands touch in the GT for ``margin`` frames either side (the faded masks are 1)."""
    touch = (hand_object_distance(gt()) < 0.01).all(axis=1)
    kernel = np.ones(2 * margin + 1)
    return np.convolve(touch.astype(float), kernel, mode="same") == len(kernel)


def test_arm_miss_moves_each_touching_hand_out_along_the_surface_normal_by_the_set_distance():
    noisy = apply_noise(gt(), only(arm_miss_m=0.05), 0)
    held = _held_both_hands()
    assert held.sum() > 20
    skel = Skeleton.mean_shape()
    pos_gt, _ = skel.forward_kinematics(gt().human.pose_aa, gt().human.trans_m)
    pos, _ = skel.forward_kinematics(noisy.human.pose_aa, noisy.human.trans_m)
    for hand in (LEFT_HAND, RIGHT_HAND):
        c_gt, c = pos_gt[:, list(hand)].mean(axis=1), pos[:, list(hand)].mean(axis=1)
        step = (c - c_gt)[held]
        assert np.allclose(np.linalg.norm(step, axis=1), 0.05, atol=1e-6)  # 5 cm, no noisy part configured
        normal = outward_normal(gt().obj, c_gt[held], np.flatnonzero(held))
        assert np.allclose(np.sum(step * normal, axis=1), 0.05, atol=1e-6)
    assert (hand_object_distance(noisy)[held] > 0.02).all()  # both hands off the box
    # only the shoulders and elbows (16..19) turn; body, object and the frames apart stay as they were
    rest = np.setdiff1d(np.arange(52), [16, 17, 18, 19])
    assert np.array_equal(noisy.human.pose_aa[:, rest], gt().human.pose_aa[:, rest])
    assert np.array_equal(noisy.human.pose_aa[:5], gt().human.pose_aa[:5])  # standing apart at the start
    assert np.array_equal(noisy.obj.trans_m, gt().obj.trans_m) and np.array_equal(noisy.obj.rot, gt().obj.rot)


def test_held_object_depth_drift_is_scaled_by_the_touch_factor():
    full, half, none = (
        apply_noise(gt(), only(obj_depth_drift_m=0.1, obj_depth_touch_factor=f), 4) for f in (1.0, 0.5, 0.0)
    )
    off = [s.obj.trans_m - gt().obj.trans_m for s in (full, half, none)]
    held = _held_both_hands()
    assert np.abs(off[0][held]).max() > 0.01
    assert np.allclose(off[1][held], 0.5 * off[0][held], atol=1e-9) and np.allclose(off[2][held], 0.0, atol=1e-9)
    assert np.allclose(off[2][:5], off[0][:5])  # not touching at the start: the full drift
    with pytest.raises(InputError, match="obj_depth_touch_factor"):
        apply_noise(gt(), only(obj_depth_touch_factor=1.5), 0)


def test_object_orientation_drift_is_slow_and_leaves_the_position():
    noisy = apply_noise(gt(), only(obj_rot_drift_rad=0.3, obj_rot_drift_cutoff_hz=0.5), 6)
    ang = rotation_angle_between(noisy.obj.rot, gt().obj.rot)
    assert 0.1 < np.sqrt(np.mean(ang**2)) < 0.6 and np.array_equal(noisy.obj.trans_m, gt().obj.trans_m)
    a = ang - ang.mean()
    assert np.sum(a[1:] * a[:-1]) / np.sum(a * a) > 0.98  # 0.5 Hz at 30 fps: neighbouring frames agree
