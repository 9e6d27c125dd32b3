"""Object pose clean-up of noisy references: sunken, tilted and body-penetrating resting objects."""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_quat, quat_to_matrix, rot_z
from repho_ros.sim import Reference, SimConfig, build_model_for, seq_to_qpos
from repho_ros.sim.cleanup import (
    clean_object_poses,
    fade_corrections,
    push_out_of_body,
    settle_rotations,
    stable_down_directions,
)
from test.fixtures import standing_box_sequence


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(4)  # a 30 cm cube resting 0.6 m in front of a standing humanoid


@pytest.fixture(scope="module")
def hoi(seq):
    return build_model_for(seq, SimConfig(preset="body"))


def _obj(hoi, qpos):
    o = hoi.obj_qpos.start
    return qpos[:, o : o + 3], quat_to_matrix(qpos[:, o + 3 : o + 7])


def test_clean_sequence_is_unchanged(seq, hoi):
    q = seq_to_qpos(seq, hoi)
    np.testing.assert_allclose(clean_object_poses(hoi, q, seq.obj.mesh, 1.0), q, atol=1e-9)


def test_sunken_object_is_lifted_onto_the_floor(seq, hoi):
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    q[:, o + 2] = [0.10, 0.15, 0.17, 0.32]  # 5 cm sunken, resting, floating 2 cm, 17 cm up (above 15 cm)
    off = SimConfig(preset="body", settle_resting_object=False)
    out = clean_object_poses(build_model_for(seq, off), q, seq.obj.mesh, 1.0)
    np.testing.assert_allclose(out[:, o + 2], [0.15, 0.15, 0.17, 0.32], atol=1e-9)
    out = clean_object_poses(hoi, q, seq.obj.mesh, 1.0)  # settling also drops the 2 cm float
    # ... and its -2 cm fades out after the spell: 10 fade frames at 30 Hz, frame 3 keeps 10/11 of it
    np.testing.assert_allclose(out[:, o + 2], [0.15, 0.15, 0.15, 0.32 - 0.02 * 10 / 11], atol=1e-9)


def test_tilted_resting_box_is_turned_onto_a_face_keeping_its_heading(seq, hoi):
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    tilt = rot_z(np.full(4, 0.7)) @ axis_angle_to_matrix(np.tile([0.35, 0.0, 0.0], (4, 1)))  # 20 deg, yaw 0.7
    q[:, o + 3 : o + 7] = matrix_to_quat(tilt)
    pos, rot = _obj(hoi, clean_object_poses(hoi, q, seq.obj.mesh, 1.0))
    np.testing.assert_allclose(rot, rot_z(np.full(4, 0.7)), atol=1e-6)  # upright, the same heading
    np.testing.assert_allclose(pos[:, 2], 0.15, atol=1e-6)  # on a face: centre 15 cm up


def test_one_resting_pose_per_spell(seq):
    down = stable_down_directions(seq.obj.mesh, 1.0)
    assert len(down) == 6  # a cube rests on any face
    # 40 then 50 degrees about x: frame by frame the nearest face would flip; over the spell it is the bottom
    rot = axis_angle_to_matrix(np.array([[np.radians(40.0), 0, 0], [np.radians(50.0), 0, 0]]))
    out = settle_rotations(rot, down)
    np.testing.assert_allclose(out, np.tile(np.eye(3), (2, 1, 1)), atol=1e-6)


def test_object_around_the_feet_is_slid_out_horizontally(seq, hoi):
    q = seq_to_qpos(seq, hoi)[:1]
    o = hoi.obj_qpos.start
    q[0, o : o + 3] = [0.0, -0.12, 0.15]  # the cube's near face 3 cm into the legs
    out = push_out_of_body(hoi, q)
    assert out[0, o + 2] == q[0, o + 2]  # horizontal only
    assert -(out[0, o + 1] - q[0, o + 1]) == pytest.approx(0.12)  # pushed forward (-y) by the 12 cm cap
    np.testing.assert_allclose(out[0, :o], q[0, :o])  # the human is untouched


def test_reference_from_sequence_applies_the_cleanup(seq, hoi):
    noisy = standing_box_sequence(4)
    noisy.obj.trans_m[:, 2] = 0.1  # sunken by 5 cm
    ref = Reference.from_sequence(noisy, hoi)
    np.testing.assert_allclose(ref.obj_pos[:, 2], 0.15, atol=1e-9)
    assert np.abs(ref.obj_linvel).max() < 1e-9


def test_settling_correction_fades_out_around_the_resting_spell():
    t = 8
    pos, rot = np.zeros((t, 3)), np.tile(np.eye(3), (t, 1, 1))
    rest = np.zeros(t, bool)
    rest[3:5] = True
    new_pos, new_rot = pos.copy(), rot.copy()
    new_pos[3:5, 2] = -0.09
    new_rot[3:5] = axis_angle_to_matrix(np.tile([np.radians(30.0), 0.0, 0.0], (2, 1)))
    out_pos, out_rot = fade_corrections(pos, rot, new_pos, new_rot, rest, frames=2)
    # weights 1 - k/3: frames 1, 2 before the spell get 1/3, 2/3; frames 5, 6 after it 2/3, 1/3
    np.testing.assert_allclose(out_pos[:, 2], [0, -0.03, -0.06, -0.09, -0.09, -0.06, -0.03, 0], atol=1e-12)
    angles = np.degrees(np.arccos(np.clip((np.trace(out_rot, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    np.testing.assert_allclose(angles, [0, 10, 20, 30, 30, 20, 10, 0], atol=1e-6)


def _min_body_gap_m(hoi, q):
    """Smallest distance [m] from the object to the legs and torso (hands and arms excepted) at state q."""
    import mujoco

    from repho_ros.sim.grasp import ARM_CHAINS

    m = hoi.model
    data = mujoco.MjData(m)
    data.qpos[:] = q
    mujoco.mj_kinematics(m, data)
    arms = {int(hoi.body_ids[j]) for chain in ARM_CHAINS for j in chain}
    hands = {int(g) for side in hoi.hand_geom_ids for g in side}
    obj = np.flatnonzero(m.geom_bodyid == hoi.obj_body_id)
    fromto = np.zeros(6)
    return min(
        mujoco.mj_geomDistance(m, data, g, int(k), 1.0, fromto)
        for g in range(m.ngeom)
        for k in obj
        if m.geom_bodyid[g] not in (0, hoi.obj_body_id) and g not in hands and m.geom_bodyid[g] not in arms
    )


def test_untouched_resting_object_holds_one_pose_clear_of_the_body():
    seq = standing_box_sequence(9)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    wander = np.array([0.00, 0.02, -0.01, 0.03, 0.01, -0.02, 0.02, 0.0, 0.01])
    q[:, o] += wander  # a reconstruction's resting cube wanders by centimetres
    out = clean_object_poses(hoi, q, seq.obj.mesh, 1.0)
    np.testing.assert_allclose(out[:, o : o + 7], np.tile(out[4, o : o + 7], (9, 1)), atol=1e-12)  # one pose
    assert out[0, o] == pytest.approx(q[0, o] - wander[0] + np.median(wander))  # the median position
    # the same cube 3 cm from the legs is slid away until they are 6 cm clear (horizontally)
    close = seq_to_qpos(seq, hoi)
    assert _min_body_gap_m(hoi, close[0]) == pytest.approx(0.315, abs=0.001)  # at y = -0.6
    close[:, o + 1] = -0.6 + 0.285
    assert _min_body_gap_m(hoi, close[0]) == pytest.approx(0.03, abs=0.001)
    out = clean_object_poses(hoi, close, seq.obj.mesh, 1.0)
    assert _min_body_gap_m(hoi, out[0]) == pytest.approx(hoi.cfg.untouched_clearance_m, abs=0.005)
    assert out[0, o + 2] == pytest.approx(close[0, o + 2])


def test_an_object_no_hand_is_near_rests_on_the_floor_up_to_the_unsupported_limit():
    """The cube's centre at 15 cm rests; lifted 8 cm with both hands far from it, nothing holds it up, so
    it settles onto the floor (unsupported_object_max_m 0.15); lifted 25 cm it is left alone, and its
    -8 cm correction fades out over the 10 frames after the spell. Counting every hand as near
    (hold_untouched_object_m 5 m) leaves the 8 cm frames as they were."""
    seq = standing_box_sequence(6)
    hoi = build_model_for(seq, SimConfig(preset="body"))  # unsupported_object_max_m 0.15
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    q[:, o + 2] = [0.15, 0.15, 0.23, 0.23, 0.40, 0.40]
    out = clean_object_poses(hoi, q, seq.obj.mesh, 1.0)
    np.testing.assert_allclose(out[:, o + 2], [0.15] * 4 + [0.40 - 0.08 * 10 / 11, 0.40 - 0.08 * 9 / 11], atol=1e-9)
    near = build_model_for(seq, SimConfig(preset="body", hold_untouched_object_m=5.0))
    np.testing.assert_allclose(clean_object_poses(near, q, seq.obj.mesh, 1.0)[:, o + 2], q[:, o + 2], atol=1e-9)
    off = build_model_for(seq, SimConfig(preset="body", unsupported_object_max_m=0.0))
    np.testing.assert_allclose(clean_object_poses(off, q, seq.obj.mesh, 1.0)[:, o + 2], q[:, o + 2], atol=1e-9)
