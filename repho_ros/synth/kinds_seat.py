"""``sit_chair``: sit down on a chair with a backrest and get up again; the chair stays on the floor.

Like ``sit_stool``, but the chair faces the person's way (backrest behind), the seat is found among
the template's parts, and the pelvis lands over the seat, not over the object's centre.
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.synth.kinds_body import _seated_height, sit_stand_track
from repho_ros.synth.objects import template
from repho_ros.synth.scene import (
    ANKLE_BACK_M,
    STAND_PELVIS_Z,
    ObjectShape,
    PersonFrame,
    Script,
    body_targets,
    elbow_poles,
    free_hands,
)
from repho_ros.synth.timing import clip_frame_count, schedule_phases


def seat_of(shape: ObjectShape) -> tuple[np.ndarray, float, float]:
    """The seat of a chair-like template: its centre (x, y) in the object frame [m, scaled], how far
    the chair reaches in front of it (+y, the side away from the backrest; a wide base counts) [m] and
    the height of its top above the floor [m].
    The seat is the highest thin, wide horizontal slab among the box parts."""
    parts = template(shape.name).parts
    slabs = [p for p in parts if p.kind == "box" and p.half[2] < 0.05 and p.half[0] >= 0.15]
    seat = max(slabs, key=lambda p: p.centre[2] + p.half[2])
    front = max(p.centre[1] + p.half[1] for p in parts) - seat.centre[1]
    top = shape.bottom_m + shape.scale * float(seat.centre[2] + seat.half[2])
    return shape.scale * np.asarray(seat.centre[:2], float), shape.scale * float(front), top


def sit_chair(
    skel: Skeleton,
    rng: np.random.Generator,
    frame: PersonFrame,
    shape: ObjectShape,
    fps: float,
    tempo: float,
    max_s: float,
    variant: int = 0,
) -> Script:
    """Sit down on a chair behind the person and stand up again.

    ``variant`` (0..2) puts the chair 3 cm farther back per variant.
    """
    seat_xy, seat_front, seat_top = seat_of(shape)
    yaw = np.pi + rng.uniform(-0.25, 0.25)  # template -y (the backrest) points backwards
    seat_f = -(seat_front + rng.uniform(0.14, 0.19) + 0.03 * variant)
    half_width = rng.uniform(0.1, 0.14)
    d = lambda lo, hi: tempo * rng.uniform(lo, hi)  # noqa: E731
    ph = schedule_phases(
        [
            ("idle0", d(0.4, 0.8)),
            ("down", d(1.3, 1.7)),
            ("seated", d(0.8, 1.8)),
            ("up", d(1.4, 1.8)),
            ("idle1", d(0.4, 0.8)),
        ],
        max_s,
    )
    n = clip_frame_count(ph, fps, max_s)
    t_s = np.arange(n) / fps
    rot = frame.yaw(yaw)
    centre = frame.world(seat_f, 0.0, shape.bottom_m) - rot @ np.array([seat_xy[0], seat_xy[1], 0.0])
    obj_rot = np.broadcast_to(rot, (n, 3, 3)).copy()
    obj_trans = np.broadcast_to(centre, (n, 3)).copy()
    sit_f = seat_f + rng.uniform(0.02, 0.06)
    sit_bend = rng.uniform(0.05, 0.2)
    seated_arm = (1.0, 0.35, 1.25)  # elbow flex, forward swing, lowering: hands over the thighs
    sit_z = _seated_height(
        skel, frame, shape, rot, centre, sit_f, sit_bend, half_width, seated_arm, (seat_top, seat_top + 0.4)
    )
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])
    seated = np.array([sit_f, sit_z, sit_bend])
    mid = np.array([0.45 * sit_f, 0.5 * (STAND_PELVIS_Z + sit_z) + 0.04, rng.uniform(0.6, 0.8)])
    body, arm = sit_stand_track(ph, t_s, stand, mid, seated, seated_arm)
    hands = free_hands(skel, frame, body[:, :2], body[:, 2], *arm)
    targets = body_targets(
        skel,
        frame,
        t_s,
        body[:, :2],
        body[:, 2],
        np.full((n, 2), -ANKLE_BACK_M),
        np.zeros((n, 2)),
        half_width,
        hands,
        elbow_poles(frame, np.zeros(n), (0, 0, 0)),
    )
    extra = {"seat_pelvis_z_m": float(sit_z), "object_yaw_rad": float(yaw)}
    return Script(t_s, shape, obj_rot, obj_trans, targets, np.zeros(n, bool), np.ones(n, bool), extra)
