"""``sit_chair``: sit down on a chair with a backrest and get up again; the chair stays on the floor.

Like ``sit_stool``, but the chair faces the person's way (backrest behind), the seat is found among
the template's parts, and the pelvis lands over the seat, not over the object's centre.
"""

from __future__ import annotations

import numpy as np

from repho_ros.synth.kinds_body import seated_height, sit_stand_targets
from repho_ros.synth.objects import template
from repho_ros.synth.scene import ClipSetup, ObjectShape, Script, per_frame
from repho_ros.synth.timing import phase_ranges

#: Phases of sit_chair: name and duration range [s] (``timing.phase_schedule``).
SIT_CHAIR_PHASES = phase_ranges("idle0 0.4-0.8, down 1.3-1.7, seated 0.8-1.8, up 1.4-1.8, idle1 0.4-0.8")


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


def sit_chair(setup: ClipSetup) -> Script:
    """Sit down on a chair behind the person and stand up again.

    ``variant`` (0..2) puts the chair 3 cm farther back per variant.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    seat_xy, seat_front, seat_top = seat_of(shape)
    yaw = np.pi + rng.uniform(-0.25, 0.25)  # template -y (the backrest) points backwards
    seat_f = -(seat_front + rng.uniform(0.14, 0.19) + 0.03 * variant)
    half_width = rng.uniform(0.1, 0.14)
    ph, t_s = setup.phases(SIT_CHAIR_PHASES)
    n = len(t_s)
    rot = frame.yaw(yaw)
    centre = frame.world(seat_f, 0.0, shape.bottom_m) - rot @ np.array([seat_xy[0], seat_xy[1], 0.0])
    sit_f = seat_f + rng.uniform(0.02, 0.06)
    sit_bend = rng.uniform(0.05, 0.2)
    sit_z = seated_height(skel, frame, shape, rot, centre, sit_f, sit_bend, half_width, (seat_top, seat_top + 0.4))
    targets = sit_stand_targets(skel, rng, frame, ph, t_s, np.array([sit_f, sit_z, sit_bend]), half_width)
    extra = {"seat_pelvis_z_m": float(sit_z), "object_yaw_rad": float(yaw)}
    return Script(
        t_s, shape, per_frame(rot, n), per_frame(centre, n), targets, np.zeros(n, bool), np.ones(n, bool), extra
    )
