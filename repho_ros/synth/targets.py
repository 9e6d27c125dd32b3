"""Body targets of the generator's kinds in the person's frame: the standing posture, relaxed arms,
elbow bend directions and the assembly of :class:`~repho_ros.synth.pose.BodyTargets` from local tracks.
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.geometry import build_shapes
from repho_ros.body.skeleton import Skeleton
from repho_ros.synth.pose import BodyTargets, free_wrists
from repho_ros.synth.scene import PersonFrame

#: Pelvis height when standing with slightly bent knees [m].
STAND_PELVIS_Z = 0.965
#: Ankles sit this far behind the pelvis when standing [m].
ANKLE_BACK_M = 0.05
#: Relaxed arms: elbow flexion, forward swing and lowering [rad] (see :func:`free_hands`).
RELAXED_ARM = (0.25, 0.12, 1.33)


def sole_depth_m(skel: Skeleton) -> float:
    """Distance [m] from the ankle joint down to the lowest foot shape point with a flat foot."""
    off = skel.offsets_m
    lows = []
    for s in build_shapes(skel):
        if s.kind == "box" and s.body in (7, 8):
            lows.append(s.p0[1] - s.size[1])
        elif s.kind == "box" and s.body in (10, 11):
            lows.append(off[s.body][1] + s.p0[1] - s.size[1])
    return float(-min(lows))


def planted_feet(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Ankle forward coordinate (n, 2) [m] and lift (n, 2) [m] of both feet standing still under the pelvis."""
    return np.full((n, 2), -ANKLE_BACK_M), np.zeros((n, 2))


def blend_arm(weight: np.ndarray, arm: tuple[float, float, float]) -> list[np.ndarray]:
    """Arm pose tracks (elbow flexion, forward swing, lowering) [rad], each (T,), from :data:`RELAXED_ARM`
    (``weight`` 0) to ``arm`` (``weight`` 1); ``weight`` (T,)."""
    return [r + weight * (a - r) for r, a in zip(RELAXED_ARM, arm)]


def body_targets(
    skel: Skeleton,
    frame: PersonFrame,
    t_s: np.ndarray,
    pelvis_fz: np.ndarray,
    bend: np.ndarray,
    ankle_f: np.ndarray,
    ankle_lift: np.ndarray,
    half_width_m: float,
    hands: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    elbow_pole: np.ndarray,
    knee_out: float = 0.25,
) -> BodyTargets:
    """Assemble :class:`BodyTargets` from local tracks.

    Args:
        pelvis_fz: (T, 2) pelvis forward and up coordinates [m] (pelvis stays at l = 0).
        bend: (T,) trunk flexion [rad].
        ankle_f, ankle_lift: (T, 2) ankle forward coordinate and lift above standing [m].
        half_width_m: lateral ankle offset [m].
        hands: ((pos (T, 3), rot (T, 3, 3)) left, (...) right) world wrist targets.
        elbow_pole: (T, 2, 3) world elbow bend directions.
    """
    n = len(t_s)
    ankle_z = sole_depth_m(skel)
    ankles = np.stack(
        [frame.world(ankle_f[:, s], (1 - 2 * s) * half_width_m, ankle_z + ankle_lift[:, s]) for s in (0, 1)], 1
    )
    knee = np.stack([frame.direction(1.0, (1 - 2 * s) * knee_out, 0.0) for s in (0, 1)])
    return BodyTargets(
        pelvis_m=frame.world(pelvis_fz[:, 0], 0.0, pelvis_fz[:, 1]),
        heading_rad=np.full(n, frame.heading_rad),
        trunk_bend_rad=np.asarray(bend, float),
        ankle_m=ankles,
        foot_yaw_rad=np.full((n, 2), frame.heading_rad),
        wrist_m=np.stack([hands[0][0], hands[1][0]], 1),
        wrist_rot=np.stack([hands[0][1], hands[1][1]], 1),
        knee_pole=np.broadcast_to(knee, (n, 2, 3)).copy(),
        elbow_pole=np.asarray(elbow_pole, float),
    )


def free_hands(
    skel: Skeleton,
    frame: PersonFrame,
    pelvis_fz: np.ndarray,
    bend: np.ndarray,
    elbow_flex_rad: np.ndarray | float = RELAXED_ARM[0],
    forward_rad: np.ndarray | float = RELAXED_ARM[1],
    down_rad: np.ndarray | float = RELAXED_ARM[2],
) -> tuple[tuple, tuple]:
    """World wrist poses of relaxed arms on the given trunk, as ((pos, rot) left, (pos, rot) right)."""
    n = len(bend)
    pel = frame.world(pelvis_fz[:, 0], 0.0, pelvis_fz[:, 1])
    full = lambda v: np.broadcast_to(np.asarray(v, float), (n,)).copy()  # noqa: E731
    pos, rot = free_wrists(
        skel, pel, np.full(n, frame.heading_rad), bend, full(down_rad), full(forward_rad), full(elbow_flex_rad)
    )
    return (pos[:, 0], rot[:, 0]), (pos[:, 1], rot[:, 1])


def elbow_poles(
    frame: PersonFrame,
    weights: np.ndarray,
    held: tuple[float, float, float],
    free: tuple[float, float, float] = (-1.0, 0.3, -0.2),
) -> np.ndarray:
    """(T, 2, 3) elbow bend directions blended from ``free`` to ``held`` (each (forward, out, up)) by
    ``weights``: (T,) for both arms or (T, 2) per arm (left, right)."""
    out = []
    for s in (0, 1):
        sign = 1.0 if s == 0 else -1.0
        a = frame.direction(free[0], sign * free[1], free[2])
        b = frame.direction(held[0], sign * held[1], held[2])
        w = weights if weights.ndim == 1 else weights[:, s]
        out.append((1 - w)[:, None] * a + w[:, None] * b)
    return np.stack(out, 1)


def relaxed_elbows(frame: PersonFrame, n: int) -> np.ndarray:
    """(n, 2, 3) elbow bend directions of relaxed arms (the ``free`` direction of :func:`elbow_poles`)."""
    return elbow_poles(frame, np.zeros(n), (0, 0, 0))
