"""Choosing a trunk posture for a grasp: a small batched search scored by IK reach and penetration.

For wrists fixed on an object, candidate postures put the shoulder midpoint at a few distances and
elevations from the wrists and try every trunk bend; the pelvis follows from the bend. All candidates
are solved in one batched IK call and scored against the object's signed distance; the most upright,
least crouched candidate, with the pelvis nearest above the feet, that reaches and does not sink into
the object wins. A caller that asks for balance (``balance_margin_m``) also needs the body's centre of
mass over the feet: in a deep squat with the heels down, the pelvis must then sit behind the heels
while the trunk leans forward, as a person's does, or the simulated body would fall forwards.
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.geometry import centre_of_mass
from repho_ros.body.skeleton import Skeleton
from repho_ros.synth.contacts import default_surface
from repho_ros.synth.grasp import shoulder_table
from repho_ros.synth.pose import solve_pose
from repho_ros.synth.scene import ObjectShape, PersonFrame
from repho_ros.synth.targets import ANKLE_BACK_M, STAND_PELVIS_Z, body_targets, elbow_poles

#: Lateral position of the shoulders [m].
SHOULDER_HALF_WIDTH_M = 0.195
#: Wanted shoulder-to-wrist distance while holding [m] (the arm reaches 0.52 m).
ARM_REACH_M = 0.44
#: Upper arms and forearms (shoulder, elbow and wrist bodies), which must come near a held object.
ARM_JOINTS = (16, 17, 18, 19, 20, 21)
#: Body surface points used to score candidates (fewer than the metrics use, for speed).
SEARCH_POINTS = 1500
#: Joints whose surface points on the floor make the feet's support (ankles with the heel-to-toe box, toes).
FOOT_JOINTS = (7, 8, 10, 11)
#: A foot point lower than this counts as on the floor for the support [m].
SUPPORT_Z_M = 0.02
#: How far inside the heel-to-toe support a balanced crouch keeps the body's centre of mass [m].
BALANCE_MARGIN_M = 0.03


def penetration_of(
    skel: Skeleton,
    frame: PersonFrame,
    shape: ObjectShape,
    obj_rot: np.ndarray,
    obj_trans: np.ndarray,
    pelvis_fz: np.ndarray,
    bend: np.ndarray,
    ankle_f: np.ndarray,
    half_width: float,
    hands,
    pole_held,
    clearance_m: float = 0.0,
    knee_out: float = 0.25,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per candidate (N,): deepest body point inside the object or the floor [m], the largest IK
    reach error [m], and how far the centre of mass lies outside the feet's support along the person's
    forward axis [m] (negative: inside, by that much from the nearer of heel and toe edge).

    With ``clearance_m`` > 0 the object counts as that much bigger for every point off the arms and
    hands (so the legs, trunk and head keep a margin).

    Args:
        obj_rot (3, 3), obj_trans (3,): the object pose (the same for every candidate).
        pelvis_fz (N, 2), bend (N,), ankle_f (N, 2): candidate postures in the person's frame.
        hands: ((pos (N, 3), rot (N, 3, 3)) left, (...) right) wrist targets.
        pole_held: elbow bend direction (forward, out, up).
    """
    n = len(bend)
    poles = elbow_poles(frame, np.ones(n), pole_held)
    tg = body_targets(
        skel, frame, np.zeros(n), pelvis_fz, bend, ankle_f, np.zeros((n, 2)), half_width, hands, poles, knee_out
    )
    pose, trans, info = solve_pose(skel, tg)
    pos, rot = skel.forward_kinematics(pose, trans)
    surf = default_surface(SEARCH_POINTS)
    pts = surf.world(pos, rot)[0]
    on_arms = surf.is_hand | np.isin(surf.joint, ARM_JOINTS)
    sdf = shape.sdf((pts - obj_trans) @ obj_rot) - np.where(on_arms, 0.0, clearance_m)
    below_floor = -pts[..., 2].min(axis=1)
    depth = np.maximum(0.0, np.maximum(-sdf.min(axis=1), below_floor))
    err = np.maximum(info["wrist_err_m"].max(axis=1), info["ankle_err_m"].max(axis=1))
    return depth, err, com_outside_support(frame, pts, surf.joint, centre_of_mass(skel, pos, rot))


def com_outside_support(frame: PersonFrame, body_pts_m: np.ndarray, joint: np.ndarray, com_m: np.ndarray) -> np.ndarray:
    """Distance (N,) [m] of the centre of mass com_m (N, 3) outside the feet's heel-to-toe support along the
    person's forward axis (negative inside), from body surface points body_pts_m (N, P, 3) of joints joint (P,);
    the support spans the foot points lower than ``SUPPORT_Z_M``."""
    feet = body_pts_m[:, np.isin(joint, FOOT_JOINTS)]
    fwd = frame.local(feet)[..., 0]
    on_floor = feet[..., 2] < SUPPORT_Z_M
    lo = np.where(on_floor, fwd, np.inf).min(axis=1)
    hi = np.where(on_floor, fwd, -np.inf).max(axis=1)
    c = frame.local(com_m)[..., 0]
    return np.maximum(lo - c, c - hi)


def posture_candidates(
    wrist_fz: np.ndarray, lateral_gap_m: float, reaches, elevations, z_range: tuple[float, float], stride: int
) -> np.ndarray:
    """Candidate postures (N, 3) (pelvis f, pelvis z, bend) that put the shoulders at each of ``reaches`` [m]
    and ``elevations`` [rad] from a wrist point at (forward, up) ``wrist_fz`` [m], ``lateral_gap_m`` [m] to the
    side of the shoulder: every ``stride``-th trunk bend whose pelvis height is within ``z_range`` [m];
    a single standing bend when there is none."""
    bends, table = shoulder_table()
    cands = []
    for r in reaches:
        r_fz = np.sqrt(max(r**2 - lateral_gap_m**2, 0.04))
        for elev in elevations:
            s = wrist_fz + r_fz * np.array([-np.cos(elev), np.sin(elev)])
            pel = s[None, :] - table
            ok = (bends >= -0.05) & (pel[:, 1] >= z_range[0]) & (pel[:, 1] <= z_range[1])
            cands += [(pel[k, 0], pel[k, 1], bends[k]) for k in np.nonzero(ok)[0][::stride]]
    return np.array(cands or [(0.0, STAND_PELVIS_Z, 0.3)])


def best_posture(
    cands: np.ndarray,
    depth: np.ndarray,
    err: np.ndarray,
    over_feet_m: float,
    max_pen_m: float,
    feet_weight: float,
    unbalance_m: np.ndarray | None = None,
) -> tuple[int, bool]:
    """Index of the winning candidate posture (N, 3) and whether it is feasible (sinks at most ``max_pen_m``
    [m] by ``depth`` (N,) [m], reaches: ``err`` (N,) [m] about 0, and, with ``unbalance_m`` (N,) [m], misses
    the wanted centre-of-mass margin by 0): the most upright, least crouched one, with the pelvis nearest
    ``over_feet_m`` (weighted by ``feet_weight``); an infeasible one only when none is."""
    effort = cands[:, 2] + 1.5 * (STAND_PELVIS_Z - cands[:, 1]) + feet_weight * np.abs(cands[:, 0] - over_feet_m)
    unbalance = np.zeros(len(cands)) if unbalance_m is None else unbalance_m
    feasible = (depth <= max_pen_m) & (err < 1e-6) & (unbalance <= 0.0)
    k = int(np.argmin(np.where(feasible, effort, 1e3 + 100 * (depth + err + unbalance) + effort)))
    return k, bool(feasible[k])


def choose_posture(
    skel: Skeleton,
    frame: PersonFrame,
    shape: ObjectShape,
    obj_rot: np.ndarray,
    obj_trans: np.ndarray,
    wrists,
    half_width: float,
    pole_held,
    reaches=(0.40, 0.44, 0.48, 0.5),
    elevations=(1.45, 1.25, 1.05, 0.85),
    z_range=(0.38, STAND_PELVIS_Z),
    max_pen_m: float = 0.004,
    clearance_m: float = 0.03,
    knee_out: float = 0.25,
    feet_follow: bool = False,
    balance_margin_m: float | None = None,
) -> tuple[np.ndarray, dict]:
    """Best ``(pelvis f, pelvis z, bend)`` for wrists held at ``wrists`` ((pos (3,), rot (3, 3)) x 2), the feet
    standing ``ANKLE_BACK_M`` behind the person's origin.

    Body points off the arms must keep ``clearance_m`` from the object; arms and hands may sink
    ``max_pen_m``. With ``feet_follow`` the feet keep their place relative to the pelvis (for a caller
    that then moves the object so the pelvis lands where it wants). With ``balance_margin_m`` the centre of
    mass must also lie that far inside the feet's heel-to-toe support (None: not checked).
    Returns the posture (3,) and ``{"penetration_m", "reach_error_m", "com_outside_support_m",
    "balance_error_m", "feasible"}`` of the winner; ``balance_error_m`` [m] is how far its centre of mass
    misses the wanted margin (0 when balanced or not asked for).
    """
    w_loc = [frame.local(wrists[s][0]) for s in (0, 1)]
    mid = 0.5 * (w_loc[0] + w_loc[1])
    lateral = 0.5 * abs(w_loc[0][1] - w_loc[1][1])
    c = posture_candidates(mid[[0, 2]], lateral - SHOULDER_HALF_WIDTH_M, reaches, elevations, z_range, 4)
    n = len(c)
    hands = tuple((np.broadcast_to(wrists[s][0], (n, 3)), np.broadcast_to(wrists[s][1], (n, 3, 3))) for s in (0, 1))
    ankle_f = np.full(2, -ANKLE_BACK_M)
    over_feet = np.mean(ankle_f) + ANKLE_BACK_M  # where the pelvis sits when standing
    feet = np.broadcast_to(ankle_f, (n, 2)) + (c[:, :1] - over_feet if feet_follow else 0.0)
    depth, err, outside = penetration_of(
        skel,
        frame,
        shape,
        obj_rot,
        obj_trans,
        c[:, :2],
        c[:, 2],
        feet,
        half_width,
        hands,
        pole_held,
        clearance_m,
        knee_out,
    )
    unbalance = np.zeros(n) if balance_margin_m is None else np.maximum(outside + balance_margin_m, 0.0)
    k, feasible = best_posture(c, depth, err, over_feet, max_pen_m, 0.0 if feet_follow else 2.0, unbalance)
    info = {
        "penetration_m": float(depth[k]),
        "reach_error_m": float(err[k]),
        "com_outside_support_m": float(outside[k]),
        "balance_error_m": float(unbalance[k]),
    }
    return c[k], {**info, "feasible": feasible}
