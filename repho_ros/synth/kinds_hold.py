"""Kinds that hold a box with both hands without walking: ``squat_pickup`` and ``turn_hold``.

``squat_pickup``: a person stands in place (no step), squats deeply with the heels on the floor
(pelvis down to 0.40-0.52 m) to take a box from the floor in front, stands up holding it and
twists the hips a little with the feet planted. ``turn_hold``: a person holds a box in front and
turns on the spot by 60-180 degrees in small steps. Both write the motion facing one way and turn
it with ``turning.py``.
"""

from __future__ import annotations

import numpy as np

from repho_ros.synth.grasp import shoulder_offset
from repho_ros.synth.handling import (
    HELD_POLE,
    box_side_grasps,
    grasp_anchors,
    grasp_wrists,
    hands_and_poles,
    held_centre,
    posture_shoulders,
    shoulder_points,
)
from repho_ros.synth.kinds_box import LIFT_BACK_M, LIFT_RAISE_M, LIFT_RISE_M, lift_keys
from repho_ros.synth.posture import ARM_REACH_M, BALANCE_MARGIN_M, SHOULDER_HALF_WIDTH_M, choose_posture
from repho_ros.synth.scene import ClipSetup, ObjectShape, PersonFrame, Script, attached, per_frame
from repho_ros.synth.targets import STAND_PELVIS_Z, body_targets, elbow_poles, planted_feet
from repho_ros.synth.timing import phase_ranges, track
from repho_ros.synth.turning import step_angles, turn_about

#: squat_pickup variants: extra box distance [m] and knee spread (forward, out) ratio.
SQUAT_EXTRA_M = (0.0, 0.05, 0.10)
SQUAT_KNEE_OUT = (0.7, 1.1)
#: Lowest pelvis height of the later variants [m] (the first keep within 6 cm of the drawn depth).
SQUAT_LOWEST_M = 0.40


#: Phases of squat_pickup: name and duration range [s] (``timing.phase_schedule``).
SQUAT_PICKUP_PHASES = phase_ranges(
    "idle0 0.3-0.6, down 1.2-1.6, settle 0.2-0.35, up 1.3-1.7, hold 0.4-0.8, twist 0.8-1.2, idle1 0.4-0.8"
)


def held_offset(
    frame: PersonFrame, shape: ObjectShape, rot_obj: np.ndarray, grasps, carry_pose: np.ndarray, ahead_m: float = 0.17
) -> np.ndarray:
    """Object centre relative to the pelvis (forward, up) [m] for a box held in front at ``carry_pose``
    (pelvis f, pelvis z, bend): the wrists ``ARM_REACH_M`` from the shoulders, the box's near face at
    least ``ahead_m`` in front of the pelvis."""
    hy = float(shape.half_m[1])
    g = [rot_obj @ grasps[s][0][0] for s in (0, 1)]
    o = np.array([frame.origin_xy[0], frame.origin_xy[1], 0.0])
    w_loc = frame.local(o + 0.5 * (g[0] + g[1]))  # wrist midpoint vs the object centre (f, l, z)
    lateral = 0.5 * abs(frame.local(o + g[0])[1] - frame.local(o + g[1])[1])
    s_c = carry_pose[:2] + shoulder_offset(carry_pose[2])
    y_w = -w_loc[0]  # wrists this far behind the object centre
    w_f = max(ahead_m + hy - y_w + carry_pose[0], s_c[0] + 0.12)
    r2 = ARM_REACH_M**2 - (lateral - SHOULDER_HALF_WIDTH_M) ** 2 - (w_f - s_c[0]) ** 2
    w_z = s_c[1] - np.sqrt(max(r2, 0.01))
    return np.array([w_f + y_w - carry_pose[0], w_z - w_loc[2] - carry_pose[1]])


def squat_pickup(setup: ClipSetup) -> Script:
    """Stand in place, squat deeply (heels down) to take a box from the floor, stand up holding it, twist.

    ``variant`` (0..5) places the box farther (``SQUAT_EXTRA_M``) and, from 3 on, spreads the knees more
    and lets the pelvis go down to ``SQUAT_LOWEST_M``.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    hy = float(shape.half_m[1])
    grasps = box_side_grasps(rng, shape)
    half_width = rng.uniform(0.13, 0.17)
    near = rng.uniform(0.30, 0.36) + SQUAT_EXTRA_M[variant % 3]
    yaw = rng.uniform(-0.15, 0.15)
    lat = rng.uniform(-0.03, 0.03)
    bend_c = rng.uniform(0.05, 0.15)
    z_top = rng.uniform(0.46, 0.52)  # the deepest pelvis height allowed [m]
    twist = rng.uniform(0.2, 0.5) * rng.choice([-1.0, 1.0])
    knee_out = SQUAT_KNEE_OUT[variant // 3]
    ph, t_s = setup.phases(SQUAT_PICKUP_PHASES)
    n = len(t_s)
    rot_obj = frame.yaw(yaw)
    floor_a = frame.world(near + hy, lat, shape.bottom_m)
    wrists_floor = grasp_wrists(rot_obj, floor_a, grasps)
    z_range = (z_top - 0.06 if variant < 3 else SQUAT_LOWEST_M, z_top)
    squat, squat_info = choose_posture(
        skel,
        frame,
        shape,
        rot_obj,
        floor_a,
        wrists_floor,
        half_width,
        HELD_POLE,
        knee_out=knee_out,
        z_range=z_range,
        balance_margin_m=BALANCE_MARGIN_M,
    )
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])
    carry_pose = np.array([0.0, STAND_PELVIS_Z - 0.01, bend_c])
    carry_off = held_offset(frame, shape, rot_obj, grasps, carry_pose)

    # Legs first on the way up (as lift_box): the pelvis rises and backs off, the trunk straightens last.
    mid_body = squat + np.array([-LIFT_BACK_M, LIFT_RISE_M, 0.0])
    down_keys = [(0.0, stand), (ph["down"][0], stand), (ph["down"][1], squat)]
    body = track(down_keys + lift_keys(ph["up"], squat, mid_body, carry_pose), t_s)
    pelvis_fz, bend = body[:, :2], body[:, 2]
    c_squat = floor_a - posture_shoulders(frame, squat)
    c_carry = held_centre(frame, carry_pose, carry_off, lat) - posture_shoulders(frame, carry_pose)
    c_rel = track(lift_keys(ph["up"], c_squat, c_squat + np.array([0.0, 0.0, LIFT_RAISE_M]), c_carry), t_s)
    in_hands = t_s > ph["up"][0]
    obj_trans = np.where(in_hands[:, None], shoulder_points(frame, pelvis_fz, bend) + c_rel, floor_a)
    obj_rot = per_frame(rot_obj, n)
    anchors = grasp_anchors(obj_rot, obj_trans, grasps)
    r0, r1 = ph["down"]
    keys = [(0.0, "free"), (r0 + 0.2 * (r1 - r0), "free"), (r1, "pre"), (ph["settle"][1], "grasp")]
    hands, poles = hands_and_poles(skel, frame, t_s, pelvis_fz, bend, anchors, keys, HELD_POLE)
    tg = body_targets(skel, frame, t_s, pelvis_fz, bend, *planted_feet(n), half_width, hands, poles, knee_out)
    turn = track([(ph["twist"][0], 0.0), (ph["twist"][1], twist)], t_s)
    tg, obj_rot, obj_trans = turn_about(tg, obj_rot, obj_trans, turn, frame.world(0.0, 0.0, 0.0))
    holding = t_s >= ph["settle"][1]
    extra = {
        "squat_pelvis_z_m": float(squat[1]),
        "twist_rad": float(twist),
        "object_yaw_rad": float(yaw),
        "balance_error_m": squat_info["balance_error_m"],
    }
    return Script(t_s, shape, obj_rot, obj_trans, tg, holding, ~in_hands, extra)


def turn_hold(setup: ClipSetup) -> Script:
    """Hold a box in front with both hands and turn on the spot by 60-180 degrees in small steps.

    ``variant`` (0..2) holds the box farther ahead (3 cm per variant).
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    grasps = box_side_grasps(rng, shape)
    half_width = rng.uniform(0.09, 0.13)
    bend_c = rng.uniform(0.05, 0.15)
    total = rng.uniform(np.pi / 3, np.pi) * rng.choice([-1.0, 1.0])
    max_step = rng.uniform(0.35, 0.5)
    num_steps = max(2, int(np.ceil(abs(total) / max_step)) + 1)
    slot = rng.uniform(0.5, 0.6)
    phases = [("idle0", (0.4, 0.8)), ("turn", num_steps * slot * setup.tempo), ("idle1", (0.4, 0.8))]
    ph, t_s = setup.phases(phases)
    n = len(t_s)
    rot_obj = frame.yaw(rng.uniform(-0.1, 0.1))
    carry_pose = np.array([0.0, STAND_PELVIS_Z - 0.01, bend_c])
    off = held_offset(frame, shape, rot_obj, grasps, carry_pose, ahead_m=0.17 + 0.03 * variant)
    centre = frame.world(off[0], 0.0, carry_pose[1] + off[1])
    obj_rot, obj_trans = per_frame(rot_obj, n), per_frame(centre, n)
    hands = [attached(obj_rot, obj_trans, *grasps[s][0]) for s in (0, 1)]
    pelvis_fz, bend = per_frame(carry_pose[:2], n), np.full(n, bend_c)
    poles = elbow_poles(frame, np.ones(n), HELD_POLE)
    tg = body_targets(skel, frame, t_s, pelvis_fz, bend, *planted_feet(n), half_width, hands, poles)
    yaw, st = step_angles(t_s, ph["turn"], total, abs(total) / (num_steps - 1))
    tg, obj_rot, obj_trans = turn_about(
        tg, obj_rot, obj_trans, yaw, frame.world(0.0, 0.0, 0.0), st.ankle_f_m, st.ankle_lift_m
    )
    extra = {"turn_rad": float(total), "steps": int(num_steps)}
    return Script(t_s, shape, obj_rot, obj_trans, tg, np.ones(n, bool), np.zeros(n, bool), extra)
