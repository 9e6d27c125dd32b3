"""Turning a scripted motion about the vertical: a twist with planted feet, or a turn in steps.

A kind first writes its motion facing one way (``PersonFrame``); :func:`turn_about` then turns
everything above the feet (pelvis, trunk heading, wrists, elbow bend directions and the object)
by a per-frame yaw about a vertical axis through ``pivot``, rigidly, so every reach and every
hand-object relation is kept. The feet either stay where they are (a twist of the hips) or turn by
their own per-foot angles, which :func:`step_angles` gives as alternating flat-footed steps.
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import rot_z
from repho_ros.synth.pose import BodyTargets
from repho_ros.synth.timing import Steps, walk


def _turn_points(p: np.ndarray, yaw: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """Points (T, ..., 3) turned by ``yaw`` (T,) [rad] about the vertical through ``pivot`` (3,)."""
    r = rot_z(yaw)  # (T, 3, 3)
    q = p - pivot
    extra = q.ndim - 2
    r = r.reshape(r.shape[:1] + (1,) * extra + (3, 3))
    return pivot + (r @ q[..., None])[..., 0]


def turn_about(
    tg: BodyTargets,
    obj_rot: np.ndarray,
    obj_trans_m: np.ndarray,
    yaw_rad: np.ndarray,
    pivot_m: np.ndarray,
    foot_yaw_rad: np.ndarray | None = None,
    foot_lift_m: np.ndarray | None = None,
) -> tuple[BodyTargets, np.ndarray, np.ndarray]:
    """Turn a scripted motion by ``yaw_rad`` (T,) about the vertical through ``pivot_m`` (3,) [m].

    Args:
        tg: body targets written facing the frame's heading.
        obj_rot (T, 3, 3), obj_trans_m (T, 3): the object pose (turned with the body).
        foot_yaw_rad: optional (T, 2) turn of each foot (ankles turn about the same pivot, feet yaw
            with them); None keeps the feet where they are.
        foot_lift_m: optional (T, 2) ankle lift added on top [m] (a stepping foot).
    Returns:
        turned targets, object rotations (T, 3, 3) and translations (T, 3).
    """
    yaw = np.asarray(yaw_rad, float)
    pivot = np.asarray(pivot_m, float) * np.array([1.0, 1.0, 0.0])
    r = rot_z(yaw)
    feet = np.zeros((len(yaw), 2)) if foot_yaw_rad is None else np.asarray(foot_yaw_rad, float)
    ankles = np.stack([_turn_points(tg.ankle_m[:, s], feet[:, s], pivot) for s in (0, 1)], 1)
    if foot_lift_m is not None:
        ankles[..., 2] += foot_lift_m
    knee_yaw = 0.5 * (feet + yaw[:, None])
    knee = np.stack([(rot_z(knee_yaw[:, s]) @ tg.knee_pole[:, s, :, None])[..., 0] for s in (0, 1)], 1)
    turned = BodyTargets(
        pelvis_m=_turn_points(tg.pelvis_m, yaw, pivot),
        heading_rad=tg.heading_rad + yaw,
        trunk_bend_rad=tg.trunk_bend_rad,
        ankle_m=ankles,
        foot_yaw_rad=tg.foot_yaw_rad + feet,
        wrist_m=_turn_points(tg.wrist_m, yaw, pivot),
        wrist_rot=r[:, None] @ tg.wrist_rot,
        knee_pole=knee,
        elbow_pole=(r[:, None] @ tg.elbow_pole[..., None])[..., 0],
    )
    return turned, r @ obj_rot, _turn_points(obj_trans_m, yaw, pivot)


def step_angles(
    t_s: np.ndarray, window_s: tuple[float, float], total_rad: float, max_step_rad: float = 0.45, lift_m: float = 0.05
) -> tuple[np.ndarray, Steps]:
    """A turn on the spot in alternating steps over ``window_s`` (start, end) [s]: body yaw (T,) [rad] and
    per-foot :class:`Steps` whose ``ankle_f_m`` holds each foot's yaw [rad] (the foot on the side turned to
    goes first)."""
    num = max(2, int(np.ceil(abs(total_rad) / max_step_rad)) + 1)
    lead = 0 if total_rad > 0 else 1  # turning left (counter-clockwise): the left foot leads
    return walk(t_s, window_s, total_rad, num, 0.0, lead, lift_m=lift_m)
