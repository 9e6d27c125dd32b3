"""The reference: velocities, d_t, contact markers, the reversed view, rebuilding from states."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from repho_ros.data.rotations import axis_angle_to_matrix, rot_z
from repho_ros.errors import InputError
from repho_ros.sim import Reference, SimConfig, build_model_for, seq_to_qpos
from repho_ros.sim.scenes import holding_box_sequence
from test.fixtures import standing_box_sequence

FPS = 30.0


@pytest.fixture(scope="module")
def moving():
    """Body and box sliding at 0.6 m/s along +x; the box (tipped on its side) also spins at 1 rad/s about
    world z; the left knee bends."""
    seq = standing_box_sequence(10)
    t = np.arange(10) / FPS
    seq.human.trans_m[:, 0] += 0.6 * t
    seq.obj.trans_m[:, 0] += 0.6 * t
    seq.obj.rot[:] = rot_z(1.0 * t) @ axis_angle_to_matrix(np.array([np.pi / 2, 0.0, 0.0]))
    seq.human.pose_aa[:, 4] = np.stack([0.5 * t, 0 * t, 0 * t], 1)  # left knee about x at 0.5 rad/s
    return seq


@pytest.fixture(scope="module")
def hoi(moving):
    # the sliding cube rests on the floor untouched: the clean-up would hold it still (hold_untouched_object_m);
    # the bending knee puts a toe 1.6 cm into the floor at the last frame: grounding would lift the body
    return build_model_for(moving, SimConfig(preset="body", hold_untouched_object_m=0.0, ground_ends_window_m=0.0))


def test_velocities_by_hand(moving, hoi):
    ref = Reference.from_sequence(moving, hoi)
    np.testing.assert_allclose(ref.qvel[:, 0:3], np.tile([0.6, 0, 0], (10, 1)), atol=1e-9)
    np.testing.assert_allclose(ref.obj_linvel, np.tile([0.6, 0, 0], (10, 1)), atol=1e-9)
    np.testing.assert_allclose(ref.obj_angvel, np.tile([0, 0, 1.0], (10, 1)), atol=1e-9)
    # MuJoCo's free joint takes the angular velocity in the body frame: R^T (0, 0, 1) = (0, 1, 0) here
    np.testing.assert_allclose(ref.qvel[:, hoi.obj_qvel][:, 3:6], np.tile([0, 1.0, 0], (10, 1)), atol=1e-9)
    knee = list(hoi.hinge_joints).index(4)
    np.testing.assert_allclose(ref.qvel[:, 6 + 3 * knee], 0.5, atol=1e-9)  # first hinge of the knee is x
    # the pelvis, spine and head translate rigidly; the left ankle also swings about the knee
    np.testing.assert_allclose(ref.body_linvel[:, [0, 3, 15]], np.tile([0.6, 0, 0], (10, 3, 1)), atol=1e-9)
    np.testing.assert_allclose(ref.body_angvel[:, 0], 0.0, atol=1e-9)
    shin = ref.body_pos[:, 7] - ref.body_pos[:, 4]  # knee -> ankle
    w = ref.body_angvel[:, 4]
    np.testing.assert_allclose(ref.body_linvel[:, 7], ref.body_linvel[:, 4] + np.cross(w, shin), atol=1e-9)
    assert np.linalg.norm(w, axis=1) == pytest.approx(np.full(10, 0.5), abs=1e-9)


def test_d_points_to_the_object_surface():
    seq = standing_box_sequence(3)
    seq.obj.mesh = trimesh.creation.box(extents=(0.4, 0.4, 0.5))
    seq.obj.trans_m[:] = [0.0, 0.0, 0.25]  # box under the pelvis, top face at z = 0.5
    hoi = build_model_for(seq, SimConfig(preset="body"))
    ref = Reference.from_sequence(seq, hoi)
    d = ref.d[0, 0]  # pelvis (z = 0.9857)
    assert d[2] == pytest.approx(0.5 - 0.9857, abs=0.005)
    assert np.hypot(d[0], d[1]) < 0.03  # the nearest of 1024 samples, ~2 cm apart
    assert ref.c.sum() == 0 and ref.d.shape == (3, 52, 3)


def test_hand_contact_markers():
    held = Reference.from_sequence(
        holding := holding_box_sequence(8), build_model_for(holding, SimConfig(preset="body"))
    )
    assert held.c.min() == 1.0 and held.hand_dist.max() < 0.03
    far = standing_box_sequence(4)
    ref = Reference.from_sequence(far, build_model_for(far, SimConfig(preset="body")))
    assert ref.c.max() == 0.0 and ref.hand_dist.min() > 0.3


def test_carried_object_makes_nearby_hands_contacts():
    from repho_ros.sim.reference import reference_contacts

    cfg = SimConfig()  # touch < 3 cm; while carried (lowest point > 3 cm) also < 15 cm
    hand = np.array([[0.10, 0.02], [0.10, 0.02], [0.10, 0.20], [0.16, 0.14]])
    lowest = np.array([0.0, 0.05, 0.05, 0.05])
    np.testing.assert_array_equal(reference_contacts(hand, lowest, cfg), [[0, 1], [1, 1], [1, 0], [0, 1]])
    off = SimConfig(carry_contact_m=0.0)
    np.testing.assert_array_equal(reference_contacts(hand, lowest, off), [[0, 1], [0, 1], [0, 0], [0, 0]])


def test_reversed_view_is_consistent(moving, hoi):
    ref = Reference.from_sequence(moving, hoi)
    rev = ref.reversed()
    assert rev.direction == "backward" and list(rev.frames) == list(range(9, -1, -1))
    np.testing.assert_array_equal(rev.qpos, ref.qpos[::-1])
    np.testing.assert_array_equal(rev.qvel, -ref.qvel[::-1])
    np.testing.assert_array_equal(rev.obj_angvel, -ref.obj_angvel[::-1])
    np.testing.assert_array_equal(rev.d, ref.d[::-1])
    # the reversed view equals the reference built from the time-reversed motion
    direct = Reference.from_qpos(hoi, ref.qpos[::-1], None, FPS)
    for name in ("qvel", "body_linvel", "body_angvel", "obj_linvel", "obj_angvel", "body_pos", "c"):
        np.testing.assert_allclose(getattr(rev, name), getattr(direct, name), atol=1e-9, err_msg=name)
    back = rev.reversed()
    assert back.direction == "forward"
    for name in ("qpos", "qvel", "body_linvel", "frames", "hand_dist"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))
    np.testing.assert_array_equal(rev.row_of_frame(np.array([9, 0])), [0, 9])
    assert rev.forward().direction == "forward"


def test_from_qpos_uses_given_velocities_and_checks_input(moving, hoi):
    q = seq_to_qpos(moving, hoi)
    v = np.zeros((10, hoi.nv))
    v[:, 0] = 2.0
    ref = Reference.from_qpos(hoi, q, v, FPS)
    np.testing.assert_allclose(ref.body_linvel[:, 0], np.tile([2.0, 0, 0], (10, 1)), atol=1e-12)
    with pytest.raises(InputError, match="qpos"):
        Reference.from_qpos(hoi, q[:, :5], None, FPS)
    with pytest.raises(InputError, match="qvel"):
        Reference.from_qpos(hoi, q, v[:, :5], FPS)
    bad = q.copy()
    bad[3, 0] = np.inf
    with pytest.raises(InputError, match="non-finite"):
        Reference.from_qpos(hoi, bad, None, FPS)


def test_with_states_replaces_frames_in_either_direction(moving, hoi):
    ref = Reference.from_sequence(moving, hoi)
    state_q, state_v = ref.qpos[4].copy(), ref.qvel[4].copy()
    state_q[2] += 0.1
    new = ref.with_states(hoi, np.array([4]), state_q[None], state_v[None])
    assert new.body_pos[4, 0, 2] == pytest.approx(ref.body_pos[4, 0, 2] + 0.1)
    np.testing.assert_array_equal(new.body_pos[5], ref.body_pos[5])
    rev = ref.reversed()
    # row 5 of the reversed view is forward frame 4; its velocity is given in reversed time
    new_rev = rev.with_states(hoi, np.array([5]), state_q[None], -state_v[None])
    assert new_rev.direction == "backward"
    np.testing.assert_allclose(new_rev.forward().qpos, new.qpos)
    np.testing.assert_allclose(new_rev.forward().qvel[4], new.qvel[4])


def test_sequence_validation_errors_name_the_key():
    seq = standing_box_sequence(4)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    seq.human.pose_aa[2, 3, 0] = np.nan
    with pytest.raises(InputError, match="pose_aa"):
        Reference.from_sequence(seq, hoi)
