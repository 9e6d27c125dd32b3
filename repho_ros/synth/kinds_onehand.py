"""``one_hand_carry``: pick up a toolbox or suitcase from the floor by its handle with one hand (the
flat palm on the top of the handle, fingers towards the body), carry it at the side of the body while
walking 1.2-1.8 m, put it down.

The other arm hangs relaxed. The stooping posture is searched as in ``posture.py``, but for one
wrist: the grasping side's shoulder is put at a few distances and elevations from it, and the free
hand follows the trunk.
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.synth.grasp import shoulder_offset, shoulder_table, solve_grasp
from repho_ros.synth.kinds_box import PRE_GRASP_M, RELEASE_SHARE, _hand_keys, _shoulders
from repho_ros.synth.posture import SHOULDER_HALF_WIDTH_M, local_coords, penetration_of
from repho_ros.synth.scene import (
    ANKLE_BACK_M,
    STAND_PELVIS_Z,
    ObjectShape,
    PersonFrame,
    Script,
    attached,
    body_targets,
    free_hands,
)
from repho_ros.synth.timing import blend_anchors, clip_frame_count, schedule_phases, track, walk

#: Elbow bend direction (forward, out, up) of the holding arm.
ONE_HAND_POLE = (-0.8, 0.6, -0.2)
FREE_POLE = (-1.0, 0.3, -0.2)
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
    ankle_f,
    half_width,
    reaches=(0.40, 0.44, 0.48, 0.5),
    elevations=(1.45, 1.25, 1.05, 0.85),
    z_range=(0.42, STAND_PELVIS_Z),
    max_pen_m=0.004,
    clearance_m=0.03,
):
    """Best ``(pelvis f, pelvis z, bend)`` for one wrist at ``wrist`` ((pos (3,), rot (3, 3))) of hand
    ``side``; the other hand hangs relaxed. Returns the posture (3,) and whether it is feasible."""
    w = local_coords(frame, wrist[0])
    sign = 1.0 if side == 0 else -1.0
    bends, table = shoulder_table()
    cands = []
    for r in reaches:
        r_fz = np.sqrt(max(r**2 - (w[1] - sign * SHOULDER_HALF_WIDTH_M) ** 2, 0.04))
        for elev in elevations:
            s = w[[0, 2]] + r_fz * np.array([-np.cos(elev), np.sin(elev)])
            pel = s[None, :] - table
            ok = (bends >= -0.05) & (pel[:, 1] >= z_range[0]) & (pel[:, 1] <= z_range[1])
            cands += [(pel[k, 0], pel[k, 1], bends[k]) for k in np.nonzero(ok)[0][::8]]
    c = np.array(cands or [(0.0, STAND_PELVIS_Z, 0.3)])
    n = len(c)
    free = free_hands(skel, frame, c[:, :2], c[:, 2], *STOOP_FREE_ARM)[1 - side]
    held = (np.broadcast_to(wrist[0], (n, 3)), np.broadcast_to(wrist[1], (n, 3, 3)))
    hands = (held, free) if side == 0 else (free, held)
    depth, err = penetration_of(
        skel,
        frame,
        shape,
        obj_rot,
        obj_trans,
        c[:, :2],
        c[:, 2],
        np.broadcast_to(ankle_f, (n, 2)),
        half_width,
        hands,
        ONE_HAND_POLE,
        clearance_m,
    )
    over_feet = np.mean(ankle_f) + ANKLE_BACK_M
    effort = c[:, 2] + 1.5 * (STAND_PELVIS_Z - c[:, 1]) + 2.0 * np.abs(c[:, 0] - over_feet)
    feasible = (depth <= max_pen_m) & (err < 1e-6)
    k = int(np.argmin(np.where(feasible, effort, 1e3 + 100 * depth + 100 * err + effort)))
    return c[k], bool(feasible[k])


def one_hand_carry(
    skel: Skeleton,
    rng: np.random.Generator,
    frame: PersonFrame,
    shape: ObjectShape,
    fps: float,
    tempo: float,
    max_s: float,
    variant: int = 0,
) -> Script:
    """Pick a small object up with one hand, carry it at the side while walking, put it down.

    ``variant`` (0..2) carries it 3 cm farther out to the side per variant.
    """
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
    stoop, _ = choose_one_hand_posture(
        skel,
        frame,
        shape,
        rot_obj,
        floor_c,
        (floor_c + rot_obj @ pos, rot_obj @ rot),
        side,
        np.full(2, -ANKLE_BACK_M),
        half_width,
    )
    distance = rng.uniform(1.2, 1.8)
    steps = int(np.ceil(distance / 0.34)) + 1
    slot = rng.uniform(0.48, 0.56)
    d = lambda a, b: tempo * rng.uniform(a, b)  # noqa: E731
    ph = schedule_phases(
        [
            ("idle0", d(0.3, 0.6)),
            ("reach", d(1.0, 1.3)),
            ("settle", d(0.15, 0.3)),
            ("lift", d(1.0, 1.3)),
            ("hold", d(0.2, 0.35)),
            ("walk", steps * slot * tempo),
            ("hold2", d(0.2, 0.35)),
            ("lower", d(1.0, 1.3)),
            ("settle2", d(0.15, 0.3)),
            ("release", d(0.9, 1.2)),
            ("idle1", d(0.3, 0.6)),
        ],
        max_s,
    )
    n = clip_frame_count(ph, fps, max_s)
    t_s = np.arange(n) / fps

    # Carry: the wrist hangs beside the hip, a little out and forward, the arm nearly straight.
    bend_c = rng.uniform(0.0, 0.08)
    carry_pose = np.array([0.0, STAND_PELVIS_Z - 0.02, bend_c])
    s_f, s_z = carry_pose[:2] + shoulder_offset(bend_c)
    hy_w = float(
        np.abs(local_coords(frame, frame.world(0, 0, 0) + rot_obj @ shape.half_m * [1, 0, 0])[1])
        + np.abs(local_coords(frame, frame.world(0, 0, 0) + rot_obj @ shape.half_m * [0, 1, 0])[1])
    )
    c_l = sign * (CARRY_CLEAR_M + hy_w + rng.uniform(0.0, 0.03) + 0.03 * variant)  # object centre, lateral
    w_l = c_l + local_coords(frame, frame.world(0, 0, 0) + rot_obj @ pos)[1]
    w_f = s_f + rng.uniform(0.0, 0.06)
    reach = rng.uniform(0.46, 0.49)
    w_z = s_z - np.sqrt(max(reach**2 - (w_l - sign * SHOULDER_HALF_WIDTH_M) ** 2 - (w_f - s_f) ** 2, 0.01))
    wrist_c = frame.world(w_f, w_l, w_z)
    progress, st = walk(
        t_s, ph["walk"][0], ph["walk"][1] - ph["walk"][0], distance, steps, -ANKLE_BACK_M, int(rng.integers(2))
    )
    (l0, l1), (d0, d1) = ph["lift"], ph["lower"]
    l_mid, d_mid = l0 + 0.45 * (l1 - l0), d0 + 0.55 * (d1 - d0)
    mid_body = stoop + np.array([-0.03, float(np.clip(STAND_PELVIS_Z - 0.08 - stoop[1], 0.0, 0.12)), 0.0])
    rise0 = ph["release"][0] + RELEASE_SHARE * (ph["release"][1] - ph["release"][0])
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])
    body = track(
        [
            (0.0, stand),
            (ph["reach"][0], stand),
            (ph["reach"][1], stoop),
            (l0, stoop),
            (l_mid, mid_body),
            (l1, carry_pose),
            (d0, carry_pose),
            (d_mid, mid_body),
            (d1, stoop),
            (rise0, stoop),
            (ph["release"][1], stand),
        ],
        t_s,
    )
    dip = track(
        [(ph["walk"][0], 0.0), (ph["walk"][0] + slot, 0.03), (ph["walk"][1] - slot, 0.03), (ph["walk"][1], 0.0)], t_s
    )  # crouch a little lower while walking
    pelvis_fz = np.stack([body[:, 0] + progress, body[:, 1] - dip], -1)
    bend = body[:, 2]
    shoulders = _shoulders(frame, pelvis_fz, bend)
    c_floor = floor_c - _shoulders(frame, stoop[None, :2], stoop[None, 2])[0]
    c_carry = wrist_c - rot_obj @ pos - _shoulders(frame, carry_pose[None, :2], carry_pose[None, 2])[0]
    c_mid = c_floor + np.array([0.0, 0.0, 0.08])
    c_rel = track([(l0, c_floor), (l_mid, c_mid), (l1, c_carry), (d0, c_carry), (d_mid, c_mid), (d1, c_floor)], t_s)
    in_hands = (t_s > l0) & (t_s < d1)
    obj_trans = np.where(in_hands[:, None], shoulders + c_rel, floor_c + np.outer(progress, frame.forward))
    obj_rot = np.broadcast_to(rot_obj, (n, 3, 3)).copy()
    stooped = track(
        [(ph["reach"][0], 0.0), (ph["reach"][1], 1.0), (l1, 0.0), (d0, 0.0), (d1, 1.0), (ph["release"][1], 0.0)], t_s
    )
    arm = [
        0.25 + stooped * (STOOP_FREE_ARM[0] - 0.25),
        0.12 + stooped * (STOOP_FREE_ARM[1] - 0.12),
        1.33 + stooped * (STOOP_FREE_ARM[2] - 1.33),
    ]
    free_arm = free_hands(skel, frame, pelvis_fz, bend, *arm)
    free = free_hands(skel, frame, pelvis_fz, bend)
    anchors = {
        "free": free[side],
        "pre": attached(obj_rot, obj_trans, pre, rot),
        "grasp": attached(obj_rot, obj_trans, pos, rot),
    }
    keys = _hand_keys(ph, "reach", "settle", "release")
    held = blend_anchors(keys, anchors, t_s, shoulders, ("free",))
    hands = (held, free_arm[1]) if side == 0 else (free_arm[0], held)
    wt = track([(t, 0.0 if name == "free" else 1.0) for t, name in keys], t_s)
    poles = []
    for s in (0, 1):
        sg = 1.0 if s == 0 else -1.0
        a = frame.direction(FREE_POLE[0], sg * FREE_POLE[1], FREE_POLE[2])
        b = frame.direction(ONE_HAND_POLE[0], sg * ONE_HAND_POLE[1], ONE_HAND_POLE[2])
        w = wt if s == side else np.zeros(n)
        poles.append((1 - w)[:, None] * a + w[:, None] * b)
    targets = body_targets(
        skel, frame, t_s, pelvis_fz, bend, st.ankle_f_m, st.ankle_lift_m, half_width, hands, np.stack(poles, 1)
    )
    holding = (t_s >= ph["settle"][1]) & (t_s <= ph["release"][0])
    extra = {"hold_hands": [side], "walk_distance_m": float(distance), "stoop_pelvis_z_m": float(stoop[1])}
    return Script(t_s, shape, obj_rot, obj_trans, targets, holding, ~in_hands, extra)
