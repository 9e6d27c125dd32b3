"""Hinge decomposition and SMPL-H/object <-> qpos retargeting (exact round trips)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_quat
from repho_ros.errors import InputError
from repho_ros.sim import SimConfig, build_model_for, qpos_to_seq, seq_to_qpos
from repho_ros.sim.hinges import angles_to_matrix, joint_order, matrix_to_angles
from repho_ros.sim.kinematics import state_from_qpos
from test.fixtures import standing_box_sequence


def _in_range_angles(rng, n):
    a = rng.uniform(-3.0, 3.0, (n, 3))
    a[:, 1] = rng.uniform(-1.5, 1.5, n)  # the middle hinge stays off gimbal lock (+-pi/2)
    return a


@pytest.mark.parametrize("order", ["xzy", "zxy", "xyz"])
def test_hinge_angle_round_trip(order):
    a = _in_range_angles(np.random.default_rng(0), 500)
    assert np.abs(matrix_to_angles(angles_to_matrix(a, order), order) - a).max() < 1e-9


def test_elementary_rotation_by_hand():
    # 90 deg about x, then the others zero: y -> z
    r = angles_to_matrix(np.array([np.pi / 2, 0.0, 0.0]), "xzy")
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    # order xzy composes R_x(a) R_z(b) R_y(c)
    a, b, c = 0.3, -0.4, 0.5
    rx = angles_to_matrix(np.array([a, 0, 0]), "xyz")
    rz = angles_to_matrix(np.array([0, 0, b]), "xyz")
    ry = angles_to_matrix(np.array([0, c, 0]), "xyz")
    np.testing.assert_allclose(angles_to_matrix(np.array([a, b, c]), "xzy"), rx @ rz @ ry, atol=1e-12)
    assert joint_order(18) == "zxy" and joint_order(4) == "xzy"


def test_mujoco_hinges_compose_like_the_decomposition():
    spec = """<mujoco><worldbody><body><joint type="hinge" axis="0 0 1"/><joint type="hinge" axis="1 0 0"/>
    <joint type="hinge" axis="0 1 0"/><geom size=".1"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(spec)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.7, -0.2, 1.1]
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.xmat[1].reshape(3, 3), angles_to_matrix(d.qpos, "zxy"), atol=1e-12)


@pytest.fixture(scope="module")
def random_seq():
    seq = standing_box_sequence(12)
    rng = np.random.default_rng(3)
    seq.human.pose_aa[:, 1:] = rng.normal(scale=0.5, size=(12, 51, 3))
    seq.human.trans_m += rng.normal(scale=0.2, size=(12, 3))
    seq.obj.rot[:] = axis_angle_to_matrix(rng.normal(size=(12, 3)))
    seq.obj.trans_m += rng.normal(scale=0.3, size=(12, 3))
    return seq


@pytest.mark.parametrize("preset", ["full", "body"])
def test_sequence_qpos_round_trip_and_kinematics_match(random_seq, preset):
    hoi = build_model_for(random_seq, SimConfig(preset=preset))
    q = seq_to_qpos(random_seq, hoi)
    back = qpos_to_seq(q, random_seq, hoi)
    hinged = list(hoi.hinge_joints)
    r_in = axis_angle_to_matrix(random_seq.human.pose_aa[:, [0] + hinged])
    r_out = axis_angle_to_matrix(back.human.pose_aa[:, [0] + hinged])
    assert np.abs(r_in - r_out).max() < 1e-9
    # |aa| < pi here, so the axis-angle vectors themselves come back (< 1e-6 rad)
    assert np.abs(back.human.pose_aa[:, hinged] - random_seq.human.pose_aa[:, hinged]).max() < 1e-6
    np.testing.assert_allclose(back.human.trans_m, random_seq.human.trans_m, atol=1e-12)
    np.testing.assert_allclose(back.obj.rot, random_seq.obj.rot, atol=1e-12)
    np.testing.assert_allclose(back.obj.trans_m, random_seq.obj.trans_m, atol=1e-12)
    assert np.abs(seq_to_qpos(back, hoi) - q).max() < 1e-9
    # MuJoCo's body frames are the skeleton's forward kinematics of the retargeted pose
    st = state_from_qpos(hoi, q, np.zeros((12, hoi.nv)))
    pos, rot = hoi.skeleton.forward_kinematics(back.human.pose_aa, back.human.trans_m)
    assert np.abs(st.body_pos - pos).max() < 1e-9 and np.abs(st.body_rot - rot).max() < 1e-9
    np.testing.assert_allclose(st.obj_pos, random_seq.obj.trans_m, atol=1e-12)
    if preset == "body":
        assert np.all(back.human.pose_aa[:, 22:] == 0.0)  # rigid hands: rest pose


def test_qpos_layout_by_hand():
    seq = standing_box_sequence(2)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    q = seq_to_qpos(seq, hoi)
    np.testing.assert_allclose(q[0, 0:3], [0.0, 0.0, 0.9857], atol=1e-12)  # pelvis = trans + rest pelvis
    np.testing.assert_allclose(q[0, 3:7], matrix_to_quat(axis_angle_to_matrix(seq.human.pose_aa[0, 0])))
    np.testing.assert_allclose(q[0, hoi.hinge_qpos], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[0, hoi.obj_qpos], [0.0, -0.6, 0.15, 1, 0, 0, 0], atol=1e-12)


def test_qpos_to_seq_rejects_bad_input():
    seq = standing_box_sequence(3)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    q = seq_to_qpos(seq, hoi)
    with pytest.raises(InputError, match="shape"):
        qpos_to_seq(q[:, :-1], seq, hoi)
    bad = q.copy()
    bad[1, 5] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        qpos_to_seq(bad, seq, hoi)
    with pytest.raises(InputError, match="frames"):
        qpos_to_seq(q[:2], seq, hoi)
    part = qpos_to_seq(q[:2], seq, hoi, frames=np.array([2, 0]))
    np.testing.assert_allclose(part.frame_times_s, [2 / 30, 0.0])


def test_exp_map_matches_rodrigues():
    from repho_ros.sim.hinges import exp_map

    v = np.random.default_rng(5).normal(size=(50, 3))
    v[0], v[1] = 0.0, [1e-9, 0, 0]
    np.testing.assert_allclose(exp_map(v), axis_angle_to_matrix(v), atol=1e-12)
    np.testing.assert_allclose(exp_map(np.array([0, 0, np.pi / 2])) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
