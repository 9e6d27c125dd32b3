"""A lifted object lies in the hands that carry it (sim/rigid_hold.py): the parts with hand-made numbers,
and a T-posed humanoid holding a long box between its wrists."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from repho_ros.data.rotations import rot_z
from repho_ros.sim import SimConfig, build_model_for, seq_to_qpos
from repho_ros.sim.kinematics import SurfaceQuery, hand_columns, state_from_qpos
from repho_ros.sim.rigid_hold import (
    carried_frames,
    hand_surface_vectors,
    held_depths,
    held_heights,
    held_rotations,
    rest_in_place,
    seat_in_hands,
    spread_edge_shifts,
)
from test.fixtures import standing_box_sequence


def test_edge_shifts_fade_out_horizontally_and_join_between_close_spells():
    carried = np.array([0, 0, 0, 1, 1], bool)
    shift = np.zeros((5, 3))
    shift[3:] = [0.3, 0.6, 0.9]
    out = spread_edge_shifts(shift, carried, fade=2)
    np.testing.assert_allclose(out[:, 0], [0.0, 0.1, 0.2, 0.3, 0.3])  # 1/3 and 2/3 of it before the spell
    np.testing.assert_allclose(out[:3, 2], 0.0)  # heights are not spread
    np.testing.assert_allclose(out[3:, 2], 0.9)
    carried = np.array([1, 0, 0, 1], bool)  # two frames apart: linear from one edge's shift to the other's
    shift = np.array([[0.3, 0, 0], [9, 9, 9], [9, 9, 9], [0.6, 0, 0]])
    np.testing.assert_allclose(spread_edge_shifts(shift, carried, fade=1)[:, 0], [0.3, 0.4, 0.5, 0.6])


def test_a_resting_object_stays_where_it_is_picked_up_and_put_down():
    """Frames 0-1 rest, 2-3 are carried, 4-5 rest, 6 is carried: a unit cube (corners at +-0.5 m)."""
    carried = np.array([0, 0, 1, 1, 0, 0, 1], bool)
    resting = ~carried
    pos = np.array([[5, 5, 0.5], [4, 4, 0.5], [1, 0, 2], [2, 0, 2], [7, 7, 0.5], [8, 8, 0.5], [3, 3, 2.0]])
    rot = np.stack([np.eye(3)] * 2 + [rot_z(0.0)] * 2 + [np.eye(3)] * 2 + [rot_z(np.pi / 2)])
    points = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    low = np.array([0.0, 0.1, 1.5, 1.5, 0.0, 0.0, 1.5])
    out_pos, out_rot = rest_in_place(pos, rot, carried, resting, low, points)
    np.testing.assert_allclose(out_pos[:2, :2], [[1, 0], [1, 0]])  # where the first carry picks it up
    np.testing.assert_allclose(out_pos[:2, 2], [0.5, 0.6])  # the lowest points stay at 0 and 0.1 m
    np.testing.assert_allclose(out_pos[4:6, :2], [[2 + 1 / 3, 1], [2 + 2 / 3, 2]])  # put down (2, 0) -> (3, 3)
    turned = Rotation.from_matrix(out_rot[4:6]).as_euler("xyz")[:, 2]
    np.testing.assert_allclose(turned, [np.pi / 6, np.pi / 3], atol=1e-9)  # slerp from 0 to 90 degrees
    np.testing.assert_allclose(out_pos[2:4], pos[2:4])  # carried frames keep theirs
    np.testing.assert_allclose(out_pos[6], pos[6])
    lone = np.array([1, 1, 0, 0, 0], bool)  # a resting run not next to a carry is left alone
    p, _ = rest_in_place(pos[:5], rot[:5], np.zeros(5, bool), lone, low[:5], points)
    np.testing.assert_allclose(p, pos[:5])


def test_a_carry_is_a_sustained_lift_within_reach_of_both_hands():
    cfg = SimConfig(carry_seat_min_height_m=0.1, carry_min_lift_s=3 / 30.0)  # 3 frames at 30 Hz
    low = np.array([0.0, 0.08, 0.2, 0.3, 0.3, 0.2, 0.0, 0.2, 0.2, 0.0])
    near = np.full((10, 2), 0.05)
    np.testing.assert_array_equal(carried_frames(low, near, cfg), [0, 1, 1, 1, 1, 1, 0, 0, 0, 0])  # 2 frames: no
    far = near.copy()
    far[3] = [0.05, 0.5]  # one hand out of reach splits the lift into runs too short to count
    np.testing.assert_array_equal(carried_frames(low, far, cfg), np.zeros(10, bool))
    untouched = np.full((10, 2), 0.2)  # both hands beyond 10 cm: up to 15 cm the object rests
    low2 = np.array([0.0, 0.12, 0.12, 0.2, 0.2, 0.2, 0.12, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(carried_frames(low2, untouched, cfg), [0, 0, 0, 1, 1, 1, 0, 0, 0, 0])
    # two carries 2 frames apart, a hand out of reach in between while the object stays at 0.3 m: one carry
    # with a gap of up to 2 frames (carry_gap_s 2/30 s), two with 1 frame; a resting frame never joins them
    low3 = np.array([0.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.0])
    gap = near.copy()
    gap[4:6] = [0.05, 0.5]
    join = dataclasses.replace(cfg, carry_gap_s=2 / 30.0)
    np.testing.assert_array_equal(carried_frames(low3, gap, join), [0, 1, 1, 1, 1, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(
        carried_frames(low3, gap, dataclasses.replace(cfg, carry_gap_s=1 / 30.0)), [0, 1, 1, 1, 0, 0, 1, 1, 1, 0]
    )
    low4 = low3.copy()
    low4[5] = 0.0
    np.testing.assert_array_equal(carried_frames(low4, gap, join), [0, 1, 1, 1, 0, 0, 1, 1, 1, 0])


def test_held_height_follows_the_hands_from_the_pick_up_to_the_put_down():
    carried = np.array([0, 1, 1, 1, 0], bool)
    resting = ~carried
    hands = np.array([0.5, 0.6, 0.7, 0.8, 0.5])
    floor = np.full(5, 0.15)  # centre height resting on the floor
    z = np.array([0.15, 0.9, 0.9, 0.9, 0.15])
    # offset -0.35 at the pick-up (frame 0) and at the put-down (frame 4): the object hangs 35 cm below
    np.testing.assert_allclose(held_heights(z, floor, hands, carried, resting), [0.15, 0.25, 0.35, 0.45, 0.15])
    # the clip starts carried: the spell's own mean offset on that side
    c2 = np.array([1, 1, 1, 0, 0], bool)
    out = held_heights(np.array([0.8, 0.9, 1.0, 0.15, 0.15]), floor, hands, c2, ~c2)
    # offsets 0.8 - 0.5 = 0.9 - 0.6 = 1.0 - 0.7 = 0.3 at the start, 0.15 - 0.8 = -0.65 at frame 3;
    # weights 1/4, 2/4, 3/4: 0.5 + 0.225 - 0.1625, 0.6 + 0.15 - 0.325, 0.7 + 0.075 - 0.4875
    np.testing.assert_allclose(out, [0.5625, 0.425, 0.2875, 0.15, 0.15])


def test_a_pick_up_the_hands_have_left_does_not_pin_the_held_height():
    carried = np.array([0, 1, 1, 1, 0], bool)
    hands = np.array([0.5, 0.6, 0.7, 0.8, 0.5])
    floor = np.full(5, 0.15)
    z = np.array([0.15, 0.45, 0.55, 0.65, 0.15])  # the carry's own offset: -0.15 throughout
    unheld = np.array([1, 0, 0, 0, 0], bool)  # at the pick-up (frame 0) the hands are away from the object
    # its offset there, 0.15 - 0.5 = -0.35, is 0.2 m from -0.15 (under MAX_EDGE_CHANGE_M): it pins, as the
    # put-down's -0.35 does
    np.testing.assert_allclose(held_heights(z, floor, hands, carried, ~carried, unheld), [0.15, 0.25, 0.35, 0.45, 0.15])
    # 10 cm higher hands there: offset -0.45, 0.3 m from the carry's own, so the carry starts from its own
    # -0.15: offsets -0.15 + w (-0.35 + 0.15) for w = 1/4, 2/4, 3/4 -> -0.2, -0.25, -0.3
    hands2 = hands.copy()
    hands2[0] = 0.6
    out = held_heights(z, floor, hands2, carried, ~carried, unheld)
    np.testing.assert_allclose(out, [0.15, 0.4, 0.45, 0.5, 0.15])
    # the same offsets with the hands at the object there: it pins, -0.45 -> -0.35 (-0.425, -0.4, -0.375)
    pinned = held_heights(z, floor, hands2, carried, ~carried, np.zeros(5, bool))
    np.testing.assert_allclose(pinned, [0.15, 0.175, 0.3, 0.425, 0.15])


def test_a_carried_object_keeps_its_distance_in_front_of_the_hands():
    carried = np.array([0, 1, 1, 1, 0], bool)
    mid = np.zeros((5, 3))
    mid[:, 0] = [0.0, 1.0, 2.0, 3.0, 4.0]  # the hands walk along x, facing +y
    forward = np.tile([0.0, 1.0, 0.0], (5, 1))
    pos = np.array([[0.1, 0.3, 0.2], [1.1, 0.5, 0.6], [2.1, 0.1, 0.7], [3.1, 0.4, 0.6], [4.1, 0.2, 0.2]])
    out = held_depths(pos, mid, forward, carried, ~carried)
    # 0.3 in front at the pick-up, 0.2 at the put-down; weights 1/4, 2/4, 3/4: 0.275, 0.25, 0.225
    np.testing.assert_allclose(out[:, 1], [0.3, 0.275, 0.25, 0.225, 0.2])
    np.testing.assert_array_equal(out[:, [0, 2]], pos[:, [0, 2]])  # across and up: unchanged
    # a clip that starts and ends carried holds the spell's mean depth, (0.5 + 0.1 + 0.4) / 3 along x + y
    diag = np.tile([np.sqrt(0.5), np.sqrt(0.5), 0.0], (5, 1))
    all_carried = np.ones(5, bool)
    depth = np.einsum("ti,ti->t", held_depths(pos, mid, diag, all_carried, ~all_carried) - mid, diag)
    np.testing.assert_allclose(depth, np.full(5, np.mean(np.einsum("ti,ti->t", pos - mid, diag))))


def test_a_carried_object_keeps_the_rotation_it_lay_in():
    frame = np.tile(np.eye(3), (6, 1, 1))
    rot = rot_z(np.array([0.2, 0.2, 0.9, -0.7, 0.9, 0.1]))  # lies at 0.2 rad; turned in the hands; 0.1 after
    carried = np.array([0, 0, 1, 1, 1, 0], bool)
    out = held_rotations(rot, frame, carried, lookback=2)
    np.testing.assert_allclose(out[:5], rot_z(np.full(5, 0.2)), atol=1e-9)
    # after the put-down, turned by the last carried frame's correction (0.2 - 0.9): 0.1 - 0.7 = -0.6 rad
    np.testing.assert_allclose(out[5], rot_z(np.array([-0.6]))[0], atol=1e-9)


@pytest.fixture(scope="module")
def held_box():
    """40 frames of the T pose holding a 1.40 x 0.30 x 0.30 m box between the wrists (2 cm off each
    side face, centre 1.46 m up)."""
    seq = standing_box_sequence(40)
    mesh = trimesh.creation.box(extents=(1.40, 0.30, 0.30))
    cfg = SimConfig(preset="body", carry_seat_min_height_m=0.1, carry_seat_smooth_s=0.0, carry_hold_depth=False)
    hoi = build_model_for(seq, cfg)
    q = seq_to_qpos(seq, hoi)
    st = state_from_qpos(hoi, q, np.zeros((40, hoi.nv)))
    wrists = st.body_pos[0, [20, 21]]
    obj = dataclasses.replace(seq.obj, mesh=mesh, trans_m=np.tile(wrists.mean(0), (40, 1)))
    seq = dataclasses.replace(seq, obj=obj)
    return seq, build_model_for(seq, cfg)


def _hand_gaps(hoi, q):
    st = state_from_qpos(hoi, q, np.zeros((len(q), hoi.nv)))
    v = hand_surface_vectors(
        SurfaceQuery(hoi.obj.points_m),
        st.body_pos[:, list(hoi.obs_joints)],
        st.obj_pos,
        st.obj_rot,
        hand_columns(hoi.obs_joints),
    )
    return np.linalg.norm(v, axis=-1)


def test_a_box_that_leaves_the_hands_is_moved_back_onto_them(held_box):
    seq, hoi = held_box
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    y0 = q[0, o + 1]
    q[10:20, o + 1] += 0.30  # 30 cm forward: the wrists are 15 cm behind its back face
    assert _hand_gaps(hoi, q)[10:20].min() > 0.14
    out, carried = seat_in_hands(hoi, q)
    assert carried.all()
    # moved back until the wrists (2 cm beside its side faces) are within 3 cm (ref_contact_m) of its back
    # edge, at most sqrt(0.03^2 - 0.02^2) = 2.2 cm behind it: its centre is 15-17.2 cm forward of where it was
    # (to within the 1 cm spacing of the surface sample)
    assert np.all(out[10:20, o + 1] > y0 + 0.14) and np.all(out[10:20, o + 1] < y0 + 0.182)
    np.testing.assert_allclose(out[:10, o : o + 3], q[:10, o : o + 3], atol=0.005)  # touching hands pull ~nothing
    assert _hand_gaps(hoi, out)[10:20].max() < 0.045
    off = build_model_for(seq, dataclasses.replace(hoi.cfg, carry_seat_min_height_m=0.0))
    from repho_ros.sim.cleanup import clean_object_poses

    np.testing.assert_allclose(clean_object_poses(off, q, seq.obj.mesh, 1.0)[:, o + 1], q[:, o + 1], atol=1e-9)


def test_a_box_that_slides_along_the_palms_keeps_one_depth(held_box):
    seq, hoi = held_box
    hoi = build_model_for(seq, dataclasses.replace(hoi.cfg, carry_hold_depth=True))
    q = seq_to_qpos(seq, hoi)
    o = hoi.obj_qpos.start
    y0 = q[0, o + 1]
    q[10:20, o + 1] += 0.30  # 30 cm forward in 10 of the 40 frames, all carried
    out, carried = seat_in_hands(hoi, q)
    assert carried.all()
    # the spell's mean depth, 0.30 * 10 / 40 = 7.5 cm forward, in every frame; the 30 cm deep box still has the
    # wrists 2 cm beside its side faces there, so no hand pulls it further
    np.testing.assert_allclose(out[:, o + 1], y0 + 0.075, atol=0.005)
    assert _hand_gaps(hoi, out).max() < 0.045
