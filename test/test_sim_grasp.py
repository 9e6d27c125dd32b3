"""Grasp retargeting of the reference (repho_ros/sim/grasp.py): hands onto the held object, grip offsets."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from repho_ros.sim import Reference, SimConfig, build_model_for
from repho_ros.sim.grasp import (
    close_gaps,
    closest_hand_point,
    dilate_backward,
    grip_offsets,
    smooth_rows,
    snap_hands_to_object,
)
from repho_ros.sim.retarget import seq_to_qpos
from repho_ros.sim.scenes import holding_box_sequence


def test_dilate_backward_extends_each_spell_earlier():
    mask = np.array([[0, 0, 0, 1, 1, 0, 0, 1]], bool).T
    np.testing.assert_array_equal(dilate_backward(mask, 2)[:, 0], [0, 1, 1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(dilate_backward(mask, 0), mask)


def test_close_gaps_fills_short_breaks_between_spells():
    mask = np.array([1, 0, 0, 1, 0, 0, 0, 1, 0], bool)
    np.testing.assert_array_equal(close_gaps(mask, 2), [1, 1, 1, 1, 0, 0, 0, 1, 0])
    np.testing.assert_array_equal(close_gaps(mask, 3), [1, 1, 1, 1, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(close_gaps(mask, 0), mask)


def test_smooth_rows_is_a_centred_moving_average():
    step = np.array([[0.0], [0.0], [3.0], [3.0], [3.0]])
    np.testing.assert_allclose(smooth_rows(step, 3)[:, 0], [0.0, 1.0, 2.0, 3.0, 3.0])
    np.testing.assert_allclose(smooth_rows(step, 1), step)


def _gap_m(hoi, qpos):
    """Signed distance [m] of each hand's closest geom to the object at state qpos."""
    data = mujoco.MjData(hoi.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(hoi.model, data)
    obj = np.flatnonzero(hoi.model.geom_bodyid == hoi.obj_body_id)
    return [closest_hand_point(hoi.model, data, hoi.hand_geom_ids[s], obj, 0.2)[0] for s in (0, 1)]


@pytest.fixture(scope="module")
def open_hands():
    seq = holding_box_sequence(8, squeeze_m=-0.02, lift_deg=10.0)  # each palm 2 cm off the box
    hoi = build_model_for(seq, SimConfig(preset="body", grasp_lead_s=0.0, grasp_smooth_frames=1))
    return seq, hoi, seq_to_qpos(seq, hoi)


def test_snap_puts_the_holding_hands_on_the_object(open_hands):
    seq, hoi, qpos = open_hands
    before = _gap_m(hoi, qpos[3])
    assert min(before) > 0.01  # the palms are 2 cm off (the thumbs a little closer)
    holding = np.zeros((8, 2), bool)
    holding[3:] = True
    snapped = snap_hands_to_object(hoi, qpos, holding, seq.fps)
    np.testing.assert_allclose(_gap_m(hoi, snapped[3]), -hoi.cfg.grasp_touch_depth_m, atol=0.0015)
    np.testing.assert_array_equal(snapped[:3], qpos[:3])  # not holding: untouched
    np.testing.assert_array_equal(snapped[:, hoi.obj_qpos], qpos[:, hoi.obj_qpos])  # only the arms move
    moved = np.flatnonzero(np.abs(snapped[3] - qpos[3]) > 1e-9)
    assert moved.size and moved.min() >= hoi.hinge_qpos.start


def test_grip_offsets_move_the_wrist_targets_toward_each_other(open_hands):
    seq, hoi, qpos = open_hands
    holding = np.zeros((8, 2), bool)
    holding[4:] = True
    grip = grip_offsets(hoi, qpos, holding, seq.fps)
    assert grip.shape == (8, hoi.nu) and not grip[:4].any() and grip[4:].any()
    data = mujoco.MjData(hoi.model)
    gripped = qpos[5].copy()
    gripped[hoi.hinge_qpos] += grip[5]
    pos = []
    for q in (qpos[5], gripped):
        data.qpos[:] = q
        mujoco.mj_kinematics(hoi.model, data)
        pos.append(data.xpos[hoi.body_ids[[20, 21]]].copy())
    closer = np.linalg.norm(pos[0][0] - pos[0][1]) - np.linalg.norm(pos[1][0] - pos[1][1])
    assert closer == pytest.approx(2 * hoi.cfg.grasp_squeeze_m, abs=0.02)  # each wrist ~5 cm inward


def test_reference_carries_the_grip_and_switches_turn_it_off(open_hands):
    seq, _, _ = open_hands
    on = Reference.from_sequence(seq, build_model_for(seq, SimConfig(preset="body")))
    off = Reference.from_sequence(
        seq, build_model_for(seq, SimConfig(preset="body", grasp_snap=False, grasp_squeeze_m=0.0))
    )
    assert on.grip.any() and not off.grip.any()
    assert on.hand_dist.max() < off.hand_dist.min()  # snapped hands are closer to the box
    rev = on.reversed()
    np.testing.assert_array_equal(rev.grip, on.grip[::-1])  # a position offset: reversed, not negated


@pytest.mark.parametrize("centre, lateral_m", [(False, 0.066), (True, 0.0)])
def test_centred_snap_slides_the_palms_to_opposite_faces(centre, lateral_m):
    # the box moved 6 cm sideways (across the grip axis, +x here): the nearest-point snap keeps the
    # palms 6-7 cm off the box's centre line, the centred one puts them on it
    seq = holding_box_sequence(8, squeeze_m=-0.02, lift_deg=10.0)
    cfg = SimConfig(preset="body", grasp_lead_s=0.0, grasp_smooth_frames=1, grasp_centre_two_hands=centre)
    hoi = build_model_for(seq, cfg)
    qpos = seq_to_qpos(seq, hoi)
    qpos[:, hoi.obj_qpos.start + 1] -= 0.06  # -y: across the grip axis (x), cross(x, z) = -y
    holding = np.zeros((8, 2), bool)
    holding[3:] = True
    snapped = snap_hands_to_object(hoi, qpos, holding, seq.fps)
    data = mujoco.MjData(hoi.model)
    data.qpos[:] = snapped[3]
    mujoco.mj_kinematics(hoi.model, data)
    palms = np.array([data.geom_xpos[hoi.hand_geom_ids[s][0]] for s in (0, 1)]) - data.xpos[hoi.obj_body_id]
    np.testing.assert_allclose(palms[:, 1], lateral_m, atol=0.006)
    np.testing.assert_allclose(_gap_m(hoi, snapped[3]), -cfg.grasp_touch_depth_m, atol=0.003)
