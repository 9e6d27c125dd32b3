"""Kinds where the body itself meets the object: ``sit_stool`` and ``turn_ball``."""

from __future__ import annotations

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.synth.contacts import default_surface
from repho_ros.synth.grasp import GRASP_PEN_M, shoulder_offset, solve_grasp
from repho_ros.synth.pose import solve_pose
from repho_ros.synth.posture import ARM_REACH_M, SHOULDER_HALF_WIDTH_M
from repho_ros.synth.scene import ClipSetup, PersonFrame, Script, attached, bisect, per_frame
from repho_ros.synth.targets import (
    STAND_PELVIS_Z,
    blend_arm,
    body_targets,
    elbow_poles,
    free_hands,
    planted_feet,
    relaxed_elbows,
)
from repho_ros.synth.timing import phase_ranges, track

#: The seated arm pose: elbow flexion, forward swing, lowering [rad] (the hands over the thighs).
SEATED_ARM = (1.0, 0.35, 1.25)
#: Phases of sit_stool and turn_ball: name and duration range [s] (``timing.phase_schedule``).
SIT_STOOL_PHASES = phase_ranges("idle0 0.4-0.8, down 1.3-1.7, seated 0.8-1.6, up 1.3-1.7, idle1 0.4-0.8")
TURN_BALL_PHASES = phase_ranges(
    "idle0 0.3-0.6, turn1 0.9-1.3, pause1 0.2-0.4, turn2 1.5-2.1, pause2 0.2-0.4, turn3 0.9-1.3, idle1 0.3-0.6"
)


def seated_height(
    skel, frame, shape, obj_rot, obj_trans, pelvis_f, bend, half_width, search_m: tuple | None = None
) -> float:
    """Lowest pelvis height [m] at which the seated body (arms at ``SEATED_ARM``) sinks at most ``GRASP_PEN_M``
    into the seat, searched within ``search_m`` (low, high) [m] (default: the object's centre height and
    0.45 m above)."""
    surf = default_surface()

    def depth(z: float) -> float:
        fz, bends = np.array([[pelvis_f, z]]), np.array([bend])
        hands = free_hands(skel, frame, fz, bends, *SEATED_ARM)
        tg = body_targets(
            skel, frame, np.zeros(1), fz, bends, *planted_feet(1), half_width, hands, relaxed_elbows(frame, 1)
        )
        pose, trans, _ = solve_pose(skel, tg)
        pos, rot = skel.forward_kinematics(pose, trans)
        pts = surf.world(pos, rot)[0][0]
        local = (pts - obj_trans) @ obj_rot
        return float(-shape.sdf(local).min())

    lo, hi = search_m or (shape.bottom_m, shape.bottom_m + 0.45)
    return bisect(lambda z: depth(z) > GRASP_PEN_M, lo, hi, 18)[1]


def sit_stand_targets(
    skel: Skeleton,
    rng: np.random.Generator,
    frame: PersonFrame,
    ph: dict,
    t_s: np.ndarray,
    seated: np.ndarray,
    half_width: float,
):
    """Body targets of sitting down over phase ``down`` to ``seated`` (pelvis f, pelvis z, bend) and getting
    up again over ``up``, the feet planted; the trunk's lean halfway is drawn from ``rng``."""
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])  # upright: pelvis = heading x CANONICAL_TO_ZUP
    mid = np.array([0.45 * seated[0], 0.5 * (STAND_PELVIS_Z + seated[1]) + 0.04, rng.uniform(0.6, 0.8)])
    body, arm = sit_stand_track(ph, t_s, stand, mid, seated, SEATED_ARM)
    hands = free_hands(skel, frame, body[:, :2], body[:, 2], *arm)
    n = len(t_s)
    return body_targets(
        skel, frame, t_s, body[:, :2], body[:, 2], *planted_feet(n), half_width, hands, relaxed_elbows(frame, n)
    )


def sit(setup: ClipSetup) -> Script:
    """Sit down on a stool behind the person and stand up again; the stool stays on the floor."""
    skel, rng, frame, shape = setup.skel, setup.rng, setup.frame, setup.shape
    hx, hy, hz = shape.half_m
    yaw = rng.uniform(-0.3, 0.3)
    stool_f = -(max(hx, hy) + rng.uniform(0.17, 0.22))
    half_width = rng.uniform(0.1, 0.14)
    ph, t_s = setup.phases(SIT_STOOL_PHASES)
    n = len(t_s)
    obj_rot = per_frame(frame.yaw(yaw), n)
    obj_trans = per_frame(frame.world(stool_f, 0.0, shape.bottom_m), n)
    sit_f = stool_f + rng.uniform(0.0, 0.04)
    sit_bend = rng.uniform(0.1, 0.25)
    sit_z = seated_height(skel, frame, shape, obj_rot[0], obj_trans[0], sit_f, sit_bend, half_width)
    targets = sit_stand_targets(skel, rng, frame, ph, t_s, np.array([sit_f, sit_z, sit_bend]), half_width)
    extra = {"seat_pelvis_z_m": float(sit_z), "object_yaw_rad": float(yaw)}
    return Script(t_s, shape, obj_rot, obj_trans, targets, np.zeros(n, bool), np.ones(n, bool), extra)


#: Variants of the ball hold: elbows spread wider, then the hands also further behind the equator.
BALL_POLES = ((-0.4, 1.0, -0.8), (-0.2, 1.0, -0.3), (-0.2, 1.0, -0.3))
BALL_BEHIND_EXTRA_RAD = (0.0, 0.0, 0.25)


def turn_ball(setup: ClipSetup) -> Script:
    """Hold a ball in front with both hands and turn it one way, the other way and back.

    ``variant`` (0..2) spreads the elbows (``BALL_POLES``) and moves the hands back (``BALL_BEHIND_EXTRA_RAD``).
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    r = float(shape.half_m[0])
    behind = (0.2 if r < 0.2 else 0.6) + BALL_BEHIND_EXTRA_RAD[variant]  # contact behind the equator [rad]
    amp_max = min(1.0, 0.16 / (r + 0.04))
    amp = rng.uniform(0.6, 1.0) * amp_max * rng.choice([-1.0, 1.0])
    axis = np.array([rng.uniform(-0.25, 0.25), -1.0, rng.uniform(-0.3, 0.3)])
    axis /= np.linalg.norm(axis)
    lift = rng.uniform(-0.2, 0.2)
    contacts, inward = [], []
    for s in (0, 1):
        sign = 1.0 if s == 0 else -1.0
        nrm = np.array([sign * np.cos(behind), np.sin(behind), lift])
        nrm /= np.linalg.norm(nrm)
        contacts.append(r * nrm)
        inward.append(-nrm)
    fingers = np.array([0.0, -1.0, 0.25])
    grasps = [solve_grasp(shape.sdf, s, contacts[s], inward[s], fingers, tilt_rad=0.2) for s in (0, 1)]
    half_width = rng.uniform(0.09, 0.13)
    bend = rng.uniform(0.0, 0.08)
    ph, t_s = setup.phases(TURN_BALL_PHASES)
    n = len(t_s)
    # Ball placement: in front of the chest, wrists at a comfortable distance from the shoulders.
    s_fz = np.array([0.0, STAND_PELVIS_Z]) + shoulder_offset(bend)
    wrist_mid = 0.5 * (grasps[0][0] + grasps[1][0])  # object frame: +y is towards the person
    lateral = 0.5 * abs(grasps[0][0][0] - grasps[1][0][0])
    ball_f = 0.14 + r + rng.uniform(0.03, 0.06)
    w_f = ball_f - wrist_mid[1]
    dz2 = ARM_REACH_M**2 - (lateral - SHOULDER_HALF_WIDTH_M) ** 2 - (w_f - s_fz[0]) ** 2
    w_z = s_fz[1] - np.sqrt(max(dz2, 0.01)) + 0.04
    centre = frame.world(ball_f, 0.0, w_z - wrist_mid[2])
    angle = track(
        [
            (ph["turn1"][0], 0.0),
            (ph["turn1"][1], amp),
            (ph["turn2"][0], amp),
            (ph["turn2"][1], -amp),
            (ph["turn3"][0], -amp),
            (ph["turn3"][1], 0.0),
        ],
        t_s,
    )
    base = frame.yaw(0.0)
    obj_rot = base @ axis_angle_to_matrix(angle[:, None] * axis[None, :])
    obj_trans = per_frame(centre, n)
    hands = [attached(obj_rot, obj_trans, p, q) for p, q in grasps]
    pelvis_fz, bends = per_frame([0.0, STAND_PELVIS_Z], n), np.full(n, bend)
    poles = elbow_poles(frame, np.ones(n), BALL_POLES[variant])
    targets = body_targets(skel, frame, t_s, pelvis_fz, bends, *planted_feet(n), half_width, hands, poles)
    extra = {"turn_amplitude_rad": float(amp), "turn_axis": [float(v) for v in axis]}
    return Script(t_s, shape, obj_rot, obj_trans, targets, np.ones(n, bool), np.zeros(n, bool), extra)


def sit_stand_track(
    ph: dict, t_s: np.ndarray, stand: np.ndarray, mid: np.ndarray, seated: np.ndarray, seated_arm: tuple
) -> tuple[np.ndarray, list]:
    """Sitting down over phase ``down`` and getting up over ``up`` (phases name -> (start, end) [s]).

    ``stand``, ``mid``, ``seated``: (pelvis forward [m], pelvis height [m], bend [rad]) standing, halfway and
    seated; ``seated_arm``: the seated arm pose (elbow flex, forward swing, lowering). Returns the body track
    (T, 3) at times ``t_s`` (T,) and the three arm-pose tracks (T,) blended from standing to seated."""
    down_mid = ph["down"][0] + 0.5 * (ph["down"][1] - ph["down"][0])
    up_mid = ph["up"][0] + 0.5 * (ph["up"][1] - ph["up"][0])
    body = track(
        [
            (0.0, stand),
            (ph["down"][0], stand),
            (down_mid, mid),
            (ph["down"][1], seated),
            (ph["seated"][1], seated),
            (up_mid, mid),
            (ph["up"][1], stand),
        ],
        t_s,
    )
    sitting = track([(ph["down"][0], 0.0), (ph["down"][1], 1.0), (ph["seated"][1], 1.0), (ph["up"][1], 0.0)], t_s)
    return body, blend_arm(sitting, seated_arm)
