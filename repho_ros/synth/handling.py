"""Hands on an object, shared by the kinds that hold one: grasps on the faces of a box, where the
shoulders are, and the hands' blend from relaxed arms to a pre-grasp 7 cm off the surface and to the
grasp, which is fixed in the object frame so that a held object carries the hands with it.
"""

from __future__ import annotations

import numpy as np

from repho_ros.synth.grasp import shoulder_offset, solve_grasp
from repho_ros.synth.scene import ObjectShape, PersonFrame, attached
from repho_ros.synth.targets import elbow_poles, free_hands
from repho_ros.synth.timing import blend_anchors, track

#: Side grasps: the palm centre sits this far below the top of the side face [m].
GRASP_BELOW_TOP_M = 0.05
#: Pre-grasp: how far the wrist backs off the surface [m].
PRE_GRASP_M = 0.07
#: Share of the release phase the hands take to back off to the pre-grasp (the body rises after).
RELEASE_SHARE = 0.3
#: Elbow bend directions (forward, out, up) while holding a box at its sides / pushing its near face.
HELD_POLE = (-0.5, 1.0, -0.6)
#: Side grasps tip the fingers into the face so the forearm clears the box [rad].
SIDE_TILT_RAD = 0.12


def side_top_z(shape: ObjectShape, hx: float, y: float, step_m: float = 0.005) -> float:
    """Height [m, object frame] of the top of the side face at x = +-``hx``, depth ``y``.

    The bounding box is not enough: a handle (suitcase) or a lid raises it above the faces the hands
    hold. Scans down the column just inside the face (1 cm in) for the first solid point.
    """
    hz = float(shape.half_m[2])
    z = np.arange(hz + 0.2, -hz - 0.2, -step_m)
    pts = np.stack([np.full_like(z, hx - 0.01), np.full_like(z, y), z], -1)
    inside = np.flatnonzero(np.minimum(shape.sdf(pts), shape.sdf(pts * [-1, 1, 1])) < 0)
    return float(z[inside[0]]) if inside.size else hz


def grasp_pair(shape: ObjectShape, contacts, inward, fingers, tilt_rad: float = 0.0):
    """Left/right (grasp, pre-grasp) wrist poses in the object frame."""
    out = []
    for side in (0, 1):
        pos, rot = solve_grasp(
            shape.sdf,
            side,
            np.asarray(contacts[side]),
            np.asarray(inward[side]),
            np.asarray(fingers[side]),
            tilt_rad=tilt_rad,
        )
        pre = pos - PRE_GRASP_M * np.asarray(inward[side], float) / np.linalg.norm(inward[side]) + [0, 0, 0.02]
        out.append(((pos, rot), (pre, rot)))
    return out


def side_grasps(shape: ObjectShape, y_m: float, finger_down_rad: float):
    """Left/right (grasp, pre-grasp) wrist poses on the side faces x = +-hx of a box at depth ``y_m``
    [m, object frame], the palm ``GRASP_BELOW_TOP_M`` below the top of the face, the fingers pointing
    forward and ``finger_down_rad`` down."""
    hx = shape.half_m[0]
    zc = max(0.0, side_top_z(shape, hx, y_m) - GRASP_BELOW_TOP_M)
    fingers = np.array([0.0, -np.cos(finger_down_rad), -np.sin(finger_down_rad)])
    return grasp_pair(
        shape, [(hx, y_m, zc), (-hx, y_m, zc)], [(-1, 0, 0), (1, 0, 0)], [fingers, fingers], tilt_rad=SIDE_TILT_RAD
    )


def box_side_grasps(rng: np.random.Generator, shape: ObjectShape):
    """:func:`side_grasps` of a box standing on the floor: the hands a little behind its middle, the fingers
    pointing 0.35-0.6 rad down (drawn from ``rng``)."""
    return side_grasps(shape, 0.15 * shape.half_m[1], rng.uniform(0.35, 0.6))


def grasp_wrists(obj_rot: np.ndarray, obj_trans_m: np.ndarray, grasps) -> list[tuple[np.ndarray, np.ndarray]]:
    """World wrist poses (pos (3,), rot (3, 3)), left and right, of the grasps (not the pre-grasps) on an
    object at one pose (rotation (3, 3), position (3,) [m])."""
    return [(obj_trans_m + obj_rot @ g[0][0], obj_rot @ g[0][1]) for g in grasps]


def grasp_anchors(obj_rot: np.ndarray, obj_trans_m: np.ndarray, grasps) -> list[tuple]:
    """Per hand, the (grasp, pre-grasp) world wrist poses per frame on an object moving along
    ``obj_rot`` (T, 3, 3), ``obj_trans_m`` (T, 3) (the anchors of :func:`hands_and_poles`)."""
    return [tuple(attached(obj_rot, obj_trans_m, p, r) for p, r in grasps[s]) for s in (0, 1)]


def shoulder_points(frame: PersonFrame, pelvis_fz: np.ndarray, bend: np.ndarray) -> np.ndarray:
    """World shoulder midpoints (T, 3) of trunk postures."""
    off = np.array([shoulder_offset(b) for b in np.atleast_1d(bend)])
    return frame.world(pelvis_fz[:, 0] + off[:, 0], 0.0, pelvis_fz[:, 1] + off[:, 1])


def held_centre(frame: PersonFrame, carry_pose: np.ndarray, offset_fz: np.ndarray, lateral_m: float) -> np.ndarray:
    """World centre (3,) of an object held at ``offset_fz`` (forward, up) [m] from the pelvis of ``carry_pose``
    (pelvis f, pelvis z, bend), ``lateral_m`` to the left."""
    return frame.world(carry_pose[0] + offset_fz[0], lateral_m, carry_pose[1] + offset_fz[1])


def posture_shoulders(frame: PersonFrame, posture: np.ndarray) -> np.ndarray:
    """World shoulder midpoint (3,) of one posture (pelvis f, pelvis z, bend)."""
    return shoulder_points(frame, posture[None, :2], posture[None, 2])[0]


def hands_and_poles(skel, frame, t_s, pelvis_fz, bend, anchors_lr, keys, held_pole):
    """Both hands' world wrist poses ((pos (T, 3), rot (T, 3, 3)) left, right) and elbow bend directions
    (T, 2, 3) along ``keys`` (``[(time_s, "free" | "pre" | "grasp"), ...]``, see :func:`hand_keys`): relaxed
    arms on the trunk (``pelvis_fz`` (T, 2), ``bend`` (T,)) or the per-hand (grasp, pre-grasp) anchors
    ``anchors_lr``, blended relative to the shoulders; the elbows turn to ``held_pole`` off the free key."""
    free = free_hands(skel, frame, pelvis_fz, bend)
    hands = []
    for side in (0, 1):
        (grasp, pre) = anchors_lr[side]
        anchors = {"free": free[side], "pre": pre, "grasp": grasp}
        hands.append(blend_anchors(keys, anchors, t_s, shoulder_points(frame, pelvis_fz, bend), ("free",)))
    w = track([(t, 0.0 if name == "free" else 1.0) for t, name in keys], t_s)
    return hands, elbow_poles(frame, w, held_pole)


def hand_keys(ph: dict, start: str, grasp_at: str, release: str) -> list[tuple[float, str]]:
    """Hands leave late on the way in (the trunk leads) and early on the way out (the hands lead)."""
    r0, r1 = ph[start]
    g = ph[grasp_at][1]
    q0, q1 = ph[release]
    return [
        (0.0, "free"),
        (r0 + 0.2 * (r1 - r0), "free"),
        (r1, "pre"),
        (g, "grasp"),
        (q0, "grasp"),
        (q0 + RELEASE_SHARE * (q1 - q0), "pre"),
        (q0 + 0.8 * (q1 - q0), "free"),
    ]
