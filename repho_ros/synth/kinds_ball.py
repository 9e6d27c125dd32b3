"""Ball kinds: ``overhead_lift`` (raise a ball held at the chest above the head and bring it back)
and ``kick_ball`` (kick a ball lying in front so that it rolls away along the floor).
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.synth.contacts import default_surface
from repho_ros.synth.grasp import shoulder_offset, solve_grasp
from repho_ros.synth.pose import solve_pose
from repho_ros.synth.posture import SHOULDER_HALF_WIDTH_M
from repho_ros.synth.scene import ClipSetup, Script, attached, bisect, per_frame
from repho_ros.synth.targets import (
    ANKLE_BACK_M,
    STAND_PELVIS_Z,
    body_targets,
    elbow_poles,
    free_hands,
    planted_feet,
    relaxed_elbows,
)
from repho_ros.synth.timing import phase_ranges, track

#: Elbow bend directions (forward, out, up) with the ball at the chest and overhead.
CHEST_POLE = (-0.4, 1.0, -0.8)
OVERHEAD_POLE = (0.1, 1.0, 0.1)
#: Phases of overhead_lift and kick_ball: name and duration range [s] (``timing.phase_schedule``).
OVERHEAD_LIFT_PHASES = phase_ranges("idle0 0.4-0.8, raise 1.0-1.4, over 0.5-1.2, lower 1.0-1.4, idle1 0.4-0.8")
KICK_BALL_PHASES = phase_ranges("idle0 0.5-0.9, back 0.45-0.65, kick 0.45-0.6, back_down 0.6-0.9, idle1 0.8-1.4")


def _rx(angle: np.ndarray) -> np.ndarray:
    a = np.atleast_1d(np.asarray(angle, float))
    return axis_angle_to_matrix(np.stack([a, 0 * a, 0 * a], -1))


def overhead_lift(setup: ClipSetup) -> Script:
    """Hold a ball at the chest, raise it overhead with the arms nearly straight, hold, bring it back.

    The grasp is fixed on the ball (palms on its sides, a little below the equator when overhead), so
    the ball pitches by about 70 degrees on the way up. ``variant`` (0..2) holds it 5 cm farther forward
    overhead per variant.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    r = float(shape.half_m[0])
    below = rng.uniform(0.1, 0.35)
    grasps = []
    for s in (0, 1):
        nrm = np.array([(1.0 if s == 0 else -1.0) * np.cos(below), 0.0, -np.sin(below)])
        grasps.append(solve_grasp(shape.sdf, s, r * nrm, -nrm, np.array([0.0, 0.0, 1.0]), tilt_rad=0.2))
    mid = 0.5 * (grasps[0][0] + grasps[1][0])
    lateral = 0.5 * abs(grasps[0][0][0] - grasps[1][0][0])
    half_width = rng.uniform(0.09, 0.13)
    bend = rng.uniform(-0.03, 0.06)
    pitch_chest, pitch_over = rng.uniform(1.1, 1.4), rng.uniform(-0.1, 0.15)
    ph, t_s = setup.phases(OVERHEAD_LIFT_PHASES)
    n = len(t_s)
    s_f, s_z = np.array([0.0, STAND_PELVIS_Z]) + shoulder_offset(bend)
    side = (lateral - SHOULDER_HALF_WIDTH_M) ** 2

    def wrist_mid(pitch: float, centre_f: float | None, w_f: float | None, reach: float, up: bool) -> np.ndarray:
        rm = frame.local(frame.world(0, 0, 0) + frame.yaw() @ _rx(pitch)[0] @ mid)  # R m in (f, l, z)
        f = centre_f + rm[0] if w_f is None else w_f
        dz = np.sqrt(max(reach**2 - side - (f - s_f) ** 2, 0.01))
        return np.array([f, 0.0, s_z + dz if up else s_z - dz + 0.04])

    w_chest = wrist_mid(pitch_chest, 0.14 + r + rng.uniform(0.03, 0.06), None, rng.uniform(0.42, 0.46), False)
    w_over = wrist_mid(pitch_over, None, s_f + rng.uniform(0.12, 0.2) + 0.05 * variant, rng.uniform(0.46, 0.49), True)
    # On the way up and down the ball passes in front of the face, the arms reaching forward.
    reach_f = rng.uniform(0.44, 0.48)
    w_front = np.array([s_f + np.sqrt(max(reach_f**2 - side - 0.15**2, 0.01)), 0.0, s_z + 0.15])
    pitch_front = 0.5 * (pitch_chest + pitch_over)
    (a0, a1), (b0, b1) = ph["raise"], ph["lower"]
    keys = [
        (a0, (w_chest, pitch_chest)),
        (0.5 * (a0 + a1), (w_front, pitch_front)),
        (a1, (w_over, pitch_over)),
        (b0, (w_over, pitch_over)),
        (0.5 * (b0 + b1), (w_front, pitch_front)),
        (b1, (w_chest, pitch_chest)),
    ]
    wm = track([(t, k[0]) for t, k in keys], t_s)
    pitch = track([(t, k[1]) for t, k in keys], t_s)
    w = track([(a0, 0.0), (a1, 1.0), (b0, 1.0), (b1, 0.0)], t_s)
    obj_rot = frame.yaw() @ _rx(pitch)
    obj_trans = frame.world(wm[:, 0], wm[:, 1], wm[:, 2]) - obj_rot @ mid
    hands = [attached(obj_rot, obj_trans, p, q) for p, q in grasps]
    pole = (
        elbow_poles(frame, np.ones(n), CHEST_POLE) * (1 - w)[:, None, None]
        + elbow_poles(frame, np.ones(n), OVERHEAD_POLE) * w[:, None, None]
    )
    pelvis_fz, bends = per_frame([0.0, STAND_PELVIS_Z], n), np.full(n, bend)
    targets = body_targets(skel, frame, t_s, pelvis_fz, bends, *planted_feet(n), half_width, hands, pole)
    extra = {"overhead_wrist_z_m": float(w_over[2]), "chest_pitch_rad": float(pitch_chest)}
    return Script(t_s, shape, obj_rot, obj_trans, targets, np.ones(n, bool), np.zeros(n, bool), extra)


def _roll(progress_m: np.ndarray, direction: np.ndarray, radius_m: float) -> np.ndarray:
    """Rotations (T, 3, 3) of a ball rolled ``progress_m`` (T,) along ``direction`` (3,) without slipping."""
    axis = np.cross([0.0, 0.0, 1.0], direction)
    return axis_angle_to_matrix((progress_m / radius_m)[:, None] * axis[None, :])


def kick_ball(setup: ClipSetup) -> Script:
    """Stand on one leg and kick a ball lying in front with the other foot; the ball rolls away.

    The foot swings back, then forward through the ball at its fastest; the ball starts rolling at the
    frame of contact, faster than the foot, and slows down exponentially. The ball is placed where the
    foot just touches it (searched on the posed body). ``variant`` (0..2) swings the foot 3 cm higher.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    fps = setup.fps
    r = float(shape.half_m[0])
    foot = int(rng.integers(2))
    half_width = rng.uniform(0.09, 0.13)
    f_back, f_follow = -rng.uniform(0.22, 0.32), rng.uniform(0.2, 0.3)
    lift_back, lift_hit, lift_follow = rng.uniform(0.08, 0.12), rng.uniform(0.02, 0.04), rng.uniform(0.1, 0.15)
    lift_hit += 0.03 * variant
    ph, t_s = setup.phases(KICK_BALL_PHASES)
    n = len(t_s)
    k0, k1 = ph["kick"]
    hit = int(round(0.5 * (k0 + k1) * fps))  # contact on a frame, mid-swing (the foot at its fastest)
    k1 = 2 * hit / fps - k0
    b0, b1 = ph["back"]
    r1 = ph["back_down"][1]
    ankle_f, lift = planted_feet(n)
    land = r1 - 0.2 * (r1 - k1)  # the foot is back over its place before it touches down (no slide)
    lifted = b0 + 0.2 * (b1 - b0)  # and leaves the floor before it swings back
    ankle_f[:, foot] = track([(lifted, -ANKLE_BACK_M), (b1, f_back), (k1, f_follow), (land, -ANKLE_BACK_M)], t_s)
    lift[:, foot] = track([(b0, 0.0), (b1, lift_back), (hit / fps, lift_hit), (k1, lift_follow), (r1, 0.0)], t_s)
    bend = track([(b1, 0.0), (hit / fps, -0.08), (r1, 0.0)], t_s) + rng.uniform(0.0, 0.08)
    pelvis_fz = per_frame([0.0, STAND_PELVIS_Z], n)
    hands = free_hands(skel, frame, pelvis_fz, bend, 0.35, 0.15, track([(b1, 1.33), (hit / fps, 1.1), (r1, 1.33)], t_s))
    targets = body_targets(
        skel, frame, t_s, pelvis_fz, bend, ankle_f, lift, half_width, hands, relaxed_elbows(frame, n)
    )

    # The ball: still until the hit, then rolling forward with an exponentially decaying speed.
    foot_speed = 1.875 * (f_follow - f_back) / (k1 - k0)
    speed, tau = rng.uniform(1.15, 1.3) * foot_speed, rng.uniform(0.5, 0.9)
    after = np.maximum(t_s - hit / fps, 0.0)
    progress = speed * tau * (1.0 - np.exp(-after / tau))
    lateral = (1 - 2 * foot) * half_width
    pose, trans, _ = solve_pose(skel, targets)
    frames = np.arange(max(0, hit - int(0.4 * fps)), n)
    pos, rot = skel.forward_kinematics(pose[frames], trans[frames])
    pts = default_surface().world(pos, rot)[0]

    def depth(ball_f: float) -> float:
        c = frame.world(ball_f + progress[frames], lateral, r)
        return float(np.max(r - np.linalg.norm(pts - c[:, None, :], axis=-1)))

    _, hi = bisect(lambda ball_f: depth(ball_f) > 0.002, 0.0, 1.2, 30)
    obj_trans = frame.world(hi + progress, lateral, r)
    obj_rot = _roll(progress, frame.forward, r) @ frame.yaw(rng.uniform(-np.pi, np.pi))
    extra = {
        "kick_frame": hit,
        "kick_foot": foot,
        "roll_distance_m": float(progress[-1]),
        "ball_speed_m_s": float(speed),
    }
    return Script(t_s, shape, obj_rot, obj_trans, targets, np.zeros(n, bool), np.ones(n, bool), extra)
