"""Building blocks of the generator: min-jerk timing, walking steps, two-bone IK, whole-body IK, grasps."""

import numpy as np
import pytest

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import rot_z
from repho_ros.synth.grasp import GRASP_PEN_M, hand_points, solve_grasp
from repho_ros.synth.ik import two_bone_middle
from repho_ros.synth.objects import template_sdf
from repho_ros.synth.pose import BodyTargets, free_wrists, solve_pose, upright
from repho_ros.synth.timing import cruise_profile, min_jerk, slerp_matrices, track, walk


def test_min_jerk_by_hand():
    assert np.allclose(min_jerk(np.array([-1.0, 0.0, 0.5, 1.0, 2.0])), [0.0, 0.0, 0.5, 1.0, 1.0])
    # zero slope at both ends: tiny steps near 0 and 1 move very little
    assert min_jerk(np.array(0.01)) < 1e-5 and 1 - min_jerk(np.array(0.99)) < 1e-5


def test_track_holds_before_and_after_and_hits_keys():
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.0])
    v = track([(1.0, 2.0), (2.0, 4.0)], t)
    assert np.allclose(v, [2.0, 2.0, 3.0, 4.0, 4.0])


def test_cruise_profile_ends_and_peak_speed():
    s = np.linspace(0, 1, 2001)
    p = cruise_profile(s)
    assert p[0] == 0.0 and p[-1] == pytest.approx(1.0)
    speed = np.gradient(p, s)
    assert speed.max() == pytest.approx(1 / 0.75, rel=1e-3)  # ramp 0.25: 1 / (1 - ramp)
    assert np.all(np.diff(p) >= -1e-12)


def test_slerp_halfway_between_rotations():
    r = slerp_matrices(np.eye(3)[None], rot_z(np.array([1.0])), np.array([0.5]))
    assert np.allclose(r[0], rot_z(np.array(0.5)))


def test_walk_plants_one_foot_at_a_time_and_ends_together():
    t = np.arange(0, 5, 1 / 30)
    progress, steps = walk(t, (0.5, 4.0), 2.0, 7, -0.05, lead_foot=0)
    assert progress[0] == 0.0 and progress[-1] == pytest.approx(2.0)
    assert np.allclose(steps.ankle_f_m[-1], 1.95) and np.allclose(steps.ankle_f_m[0], -0.05)
    assert not np.any(~steps.stance[:, 0] & ~steps.stance[:, 1])  # never both feet in the air
    for foot in (0, 1):  # a planted foot does not move
        planted = steps.stance[1:, foot] & steps.stance[:-1, foot]
        assert np.abs(np.diff(steps.ankle_f_m[:, foot])[planted]).max() < 1e-12
    assert steps.ankle_lift_m.max() == pytest.approx(0.07, abs=2e-3)


def test_two_bone_middle_by_hand():
    # bones 3 and 4 reaching 5 away: a right angle at the middle joint, bent towards the pole
    mid, end, err = two_bone_middle(np.zeros(3), np.array([5.0, 0, 0]), np.array([0, 1.0, 0]), 3.0, 4.0)
    assert np.allclose(mid, [1.8, 2.4, 0.0]) and np.allclose(end, [5, 0, 0]) and err == 0
    _, end, err = two_bone_middle(np.zeros(3), np.array([8.0, 0, 0]), np.array([0, 1.0, 0]), 3.0, 4.0)
    assert err == pytest.approx(1.0, abs=1e-3) and end[0] == pytest.approx(7.0, abs=1e-3)


def test_solve_pose_meets_reachable_targets():
    skel = Skeleton.mean_shape()
    n = 4
    head = np.linspace(-1, 2, n)
    bend = np.linspace(0.0, 1.0, n)
    pel = np.stack([np.linspace(0, 0.5, n), np.zeros(n), np.linspace(0.96, 0.7, n)], -1)
    wrist, wrot = free_wrists(skel, pel, head, bend, np.full(n, 1.2), np.full(n, 0.3), np.full(n, 0.5))
    fwd, left = rot_z(head) @ [0, -1.0, 0], rot_z(head) @ [1.0, 0, 0]
    ankles = np.stack([pel + 0.1 * left - 0.05 * fwd, pel - 0.1 * left - 0.05 * fwd], 1)
    ankles[..., 2] = 0.09
    poles = np.stack([-fwd + left, -fwd - left], 1)
    tg = BodyTargets(pel, head, bend, ankles, np.stack([head, head], 1), wrist, wrot, np.stack([fwd, fwd], 1), poles)
    pose, trans, info = solve_pose(skel, tg)
    pos, rot = skel.forward_kinematics(pose, trans)
    assert np.abs(pos[:, [20, 21]] - wrist).max() < 1e-9 and np.abs(rot[:, [20, 21]] - wrot).max() < 1e-9
    assert np.abs(pos[:, [7, 8]] - ankles).max() < 1e-9
    assert np.abs(rot[:, [7, 8]] - upright(np.stack([head, head], 1))).max() < 1e-9  # flat feet
    assert np.abs(pos[:, 0] - pel).max() < 1e-12
    assert info["wrist_err_m"].max() == 0 and info["ankle_err_m"].max() == 0
    # knees bend forward
    assert np.all(np.sum((pos[:, 4] - pos[:, 1]) * fwd, -1) > 0)


def test_grasp_touches_without_sinking():
    sdf = lambda p: template_sdf("boxmedium", p)  # noqa: E731
    pos, rot = solve_grasp(sdf, 0, np.array([0.21, 0.0, 0.05]), np.array([-1.0, 0, 0]), np.array([0, -1.0, -0.5]))
    pts = hand_points()[0] @ rot.T + pos
    assert -sdf(pts).min() == pytest.approx(GRASP_PEN_M, abs=2e-4)
    assert np.allclose(rot @ [0, -1.0, 0], [-1, 0, 0])  # the palm faces into the box
