"""``one_hand_carry``: pick up a toolbox or suitcase from the floor by its handle with one hand (the
flat palm on the top of the handle, fingers towards the body), carry it at the side of the body while
walking 1.2-1.8 m, put it down.

The other arm hangs relaxed. The stooping posture is searched as in ``posture.py``, but for one
wrist: the grasping side's shoulder is put at a few distances and elevations from it, and the free
hand follows the trunk.
"""

from __future__ import annotations

import numpy as np

from repho_ros.synth.grasp import shoulder_offset, solve_grasp
from repho_ros.synth.handling import PRE_GRASP_M, hand_keys, posture_shoulders, shoulder_points
from repho_ros.synth.kinds_box import lift_keys, lower_keys, pickup_body_track, pickup_phases, walk_dip
from repho_ros.synth.posture import SHOULDER_HALF_WIDTH_M, best_posture, penetration_of, posture_candidates
from repho_ros.synth.scene import ClipSetup, ObjectShape, Script, attached, per_frame
from repho_ros.synth.targets import ANKLE_BACK_M, STAND_PELVIS_Z, blend_arm, body_targets, elbow_poles, free_hands
from repho_ros.synth.timing import blend_anchors, track, walk

#: Elbow bend direction (forward, out, up) of the holding arm.
ONE_HAND_POLE = (-0.8, 0.6, -0.2)
#: The free arm while stooping: elbow flexion, forward swing, lowering [rad] (the hand off the floor).
STOOP_FREE_ARM = (1.4, 0.5, 1.2)
#: While carried, the object's inner side stays this far from the body's midline [m] (clear of the legs).
CARRY_CLEAR_M = 0.2


def top_z(shape: ObjectShape, x: float = 0.0, y: float = 0.0, step_m: float = 0.005) -> float:
    """Height [m, object frame] of the object's top at (x, y): the first solid point scanning down."""
    hz = float(shape.half_m[2])
    z = np.arange(hz + 0.05, -hz - 0.05, -step_m)
    inside = np.flatnonzero(shape.sdf(np.stack([np.full_like(z, x), np.full_like(z, y), z], -1)) < 0)
    return float(z[inside[0]]) if inside.size else hz


def choose_one_hand_posture(
    skel,
    frame,
    shape,
    obj_rot,
    obj_trans,
    wrist,
    side,
    half_width,
    reaches=(0.40, 0.44, 0.48, 0.5),
    elevations=(1.45, 1.25, 1.05, 0.85),
    z_range=(0.42, STAND_PELVIS_Z),
    max_pen_m=0.004,
    clearance_m=0.03,
):
    """Best ``(pelvis f, pelvis z, bend)`` for one wrist at ``wrist`` ((pos (3,), rot (3, 3))) of hand
    ``side``, the feet standing; the other hand hangs relaxed. Returns the posture (3,) and whether it is
    feasible."""
    w = frame.local(wrist[0])
    sign = 1.0 if side == 0 else -1.0
    c = posture_candidates(w[[0, 2]], w[1] - sign * SHOULDER_HALF_WIDTH_M, reaches, elevations, z_range, 8)
    n = len(c)
    ankle_f = np.full(2, -ANKLE_BACK_M)
    free = free_hands(skel, frame, c[:, :2], c[:, 2], *STOOP_FREE_ARM)[1 - side]
    held = (np.broadcast_to(wrist[0], (n, 3)), np.broadcast_to(wrist[1], (n, 3, 3)))
    hands = (held, free) if side == 0 else (free, held)
    feet = np.broadcast_to(ankle_f, (n, 2))
    depth, err, _ = penetration_of(
        skel, frame, shape, obj_rot, obj_trans, c[:, :2], c[:, 2], feet, half_width, hands, ONE_HAND_POLE, clearance_m
    )
    k, feasible = best_posture(c, depth, err, np.mean(ankle_f) + ANKLE_BACK_M, max_pen_m, 2.0)
    return c[k], feasible


def one_hand_carry(setup: ClipSetup) -> Script:
    """Pick a small object up with one hand, carry it at the side while walking, put it down.

    ``variant`` (0..2) carries it 3 cm farther out to the side per variant.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    side = int(rng.integers(2))
    sign = 1.0 if side == 0 else -1.0
    yaw = np.pi / 2 + rng.uniform(-0.15, 0.15)  # long side along the walking direction
    rot_obj = frame.yaw(yaw)
    inward = rot_obj.T @ (-sign * frame.left)  # fingers point towards the body's midline
    contact = np.array([0.0, 0.0, top_z(shape)])
    pos, rot = solve_grasp(shape.sdf, side, contact, np.array([0.0, 0.0, -1.0]), inward)
    pre = pos + np.array([0.0, 0.0, PRE_GRASP_M + 0.02])
    half_width = rng.uniform(0.09, 0.13)
    floor_c = frame.world(rng.uniform(0.4, 0.48), sign * rng.uniform(0.3, 0.36), shape.bottom_m)
    wrist_floor = (floor_c + rot_obj @ pos, rot_obj @ rot)
    stoop, _ = choose_one_hand_posture(skel, frame, shape, rot_obj, floor_c, wrist_floor, side, half_width)
    distance = rng.uniform(1.2, 1.8)
    steps = int(np.ceil(distance / 0.34)) + 1
    slot = rng.uniform(0.48, 0.56)
    ph, t_s = setup.phases(pickup_phases(steps * slot * setup.tempo, carry=True))
    n = len(t_s)

    # Carry: the wrist hangs beside the hip, a little out and forward, the arm nearly straight.
    bend_c = rng.uniform(0.0, 0.08)
    carry_pose = np.array([0.0, STAND_PELVIS_Z - 0.02, bend_c])
    s_f, s_z = carry_pose[:2] + shoulder_offset(bend_c)
    hy_w = float(
        np.abs(frame.local(frame.world(0, 0, 0) + rot_obj @ shape.half_m * [1, 0, 0])[1])
        + np.abs(frame.local(frame.world(0, 0, 0) + rot_obj @ shape.half_m * [0, 1, 0])[1])
    )
    c_l = sign * (CARRY_CLEAR_M + hy_w + rng.uniform(0.0, 0.03) + 0.03 * variant)  # object centre, lateral
    w_l = c_l + frame.local(frame.world(0, 0, 0) + rot_obj @ pos)[1]
    w_f = s_f + rng.uniform(0.0, 0.06)
    reach = rng.uniform(0.46, 0.49)
    w_z = s_z - np.sqrt(max(reach**2 - (w_l - sign * SHOULDER_HALF_WIDTH_M) ** 2 - (w_f - s_f) ** 2, 0.01))
    wrist_c = frame.world(w_f, w_l, w_z)
    progress, st = walk(t_s, ph["walk"], distance, steps, -ANKLE_BACK_M, int(rng.integers(2)))
    mid_body = stoop + np.array([-0.03, float(np.clip(STAND_PELVIS_Z - 0.08 - stoop[1], 0.0, 0.12)), 0.0])
    body = pickup_body_track(ph, t_s, stoop, mid_body, carry_pose)
    dip = walk_dip(ph, slot, t_s)  # crouch a little lower while walking
    pelvis_fz = np.stack([body[:, 0] + progress, body[:, 1] - dip], -1)
    bend = body[:, 2]
    shoulders = shoulder_points(frame, pelvis_fz, bend)
    c_floor = floor_c - posture_shoulders(frame, stoop)
    c_carry = wrist_c - rot_obj @ pos - posture_shoulders(frame, carry_pose)
    c_mid = c_floor + np.array([0.0, 0.0, 0.08])
    c_rel = track(
        lift_keys(ph["lift"], c_floor, c_mid, c_carry) + lower_keys(ph["lower"], c_carry, c_mid, c_floor), t_s
    )
    (l0, l1), (d0, d1) = ph["lift"], ph["lower"]
    in_hands = (t_s > l0) & (t_s < d1)
    obj_trans = np.where(in_hands[:, None], shoulders + c_rel, floor_c + np.outer(progress, frame.forward))
    obj_rot = per_frame(rot_obj, n)
    stooped = track(
        [(ph["reach"][0], 0.0), (ph["reach"][1], 1.0), (l1, 0.0), (d0, 0.0), (d1, 1.0), (ph["release"][1], 0.0)], t_s
    )
    free_arm = free_hands(skel, frame, pelvis_fz, bend, *blend_arm(stooped, STOOP_FREE_ARM))
    free = free_hands(skel, frame, pelvis_fz, bend)
    anchors = {
        "free": free[side],
        "pre": attached(obj_rot, obj_trans, pre, rot),
        "grasp": attached(obj_rot, obj_trans, pos, rot),
    }
    keys = hand_keys(ph, "reach", "settle", "release")
    held = blend_anchors(keys, anchors, t_s, shoulders, ("free",))
    hands = (held, free_arm[1]) if side == 0 else (free_arm[0], held)
    held_weight = np.zeros((n, 2))  # the holding arm's elbow turns to ONE_HAND_POLE, the other stays free
    held_weight[:, side] = track([(t, 0.0 if name == "free" else 1.0) for t, name in keys], t_s)
    poles = elbow_poles(frame, held_weight, ONE_HAND_POLE)
    targets = body_targets(skel, frame, t_s, pelvis_fz, bend, st.ankle_f_m, st.ankle_lift_m, half_width, hands, poles)
    holding = (t_s >= ph["settle"][1]) & (t_s <= ph["release"][0])
    extra = {"hold_hands": [side], "walk_distance_m": float(distance), "stoop_pelvis_z_m": float(stoop[1])}
    return Script(t_s, shape, obj_rot, obj_trans, targets, holding, ~in_hands, extra)
