"""``drag_long``: crouch at the near end of a long object lying on the floor, grip its sides and
walk backwards dragging it 0.8-1.4 m along the floor, then let go and stand up.

The object lies on its side (its long template axis along the person's forward direction), so its
shape is a :class:`PosedShape`: the template turned by a fixed rotation before the kind's own yaw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.synth.kinds_box import (
    GRASP_BELOW_TOP_M,
    HELD_POLE,
    SIDE_TILT_RAD,
    _grasp_pair,
    _hand_keys,
    _hands_and_poles,
    side_top_z,
)
from repho_ros.synth.objects import template, template_sdf
from repho_ros.synth.posture import choose_posture
from repho_ros.synth.scene import ANKLE_BACK_M, STAND_PELVIS_Z, ObjectShape, PersonFrame, Script, attached, body_targets
from repho_ros.synth.timing import clip_frame_count, schedule_phases, track, walk

#: Lying on its side: the template's up axis (z) turned to the person's forward direction (-y).
LYING = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
#: Variants: the crouched pelvis this far ahead of the feet [m].
DRAG_EXTRA_M = (0.0, -0.06, 0.06)


@dataclass(frozen=True)
class PosedShape(ObjectShape):
    """An object shape whose frame is the template turned by ``base_rot`` (3x3 nested tuples):
    a point ``p`` of this frame is the template point ``base_rot^T p``."""

    base_rot: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    @property
    def rot(self) -> np.ndarray:
        return np.asarray(self.base_rot, float)

    @property
    def half_m(self) -> np.ndarray:
        return 0.5 * self.scale * np.abs(self.rot) @ template(self.name).extents_m

    @property
    def bottom_m(self) -> float:
        v = np.asarray(template(self.name).mesh.vertices) @ self.rot.T
        return float(-self.scale * v[:, 2].min())

    def sdf(self, points: np.ndarray) -> np.ndarray:
        return self.scale * template_sdf(self.name, (np.asarray(points) @ self.rot) / self.scale)


def drag_long(
    skel: Skeleton,
    rng: np.random.Generator,
    frame: PersonFrame,
    shape: ObjectShape,
    fps: float,
    tempo: float,
    max_s: float,
    variant: int = 0,
) -> Script:
    """Crouch, grip the sides of a lying long object at its near end and walk backwards dragging it.

    ``variant`` (0..2) leaves the crouched pelvis ``DRAG_EXTRA_M`` ahead of the feet.
    """
    posed = PosedShape(shape.name, shape.scale, LYING)
    hx, hy, _ = posed.half_m
    y = hy - rng.uniform(0.08, 0.14)  # the grip, behind the near end
    zc = max(0.0, side_top_z(posed, hx, y) - GRASP_BELOW_TOP_M)
    delta = rng.uniform(0.3, 0.6)
    fingers = np.array([0.0, -np.cos(delta), -np.sin(delta)])
    grasps = _grasp_pair(
        posed, [(hx, y, zc), (-hx, y, zc)], [(-1, 0, 0), (1, 0, 0)], [fingers, fingers], tilt_rad=SIDE_TILT_RAD
    )
    half_width = rng.uniform(0.11, 0.15)
    yaw = rng.uniform(-0.1, 0.1)
    distance = -rng.uniform(0.8, 1.4)
    steps = int(np.ceil(-distance / 0.25)) + 1
    slot = rng.uniform(0.5, 0.6)
    d = lambda lo, hi: tempo * rng.uniform(lo, hi)  # noqa: E731
    ph = schedule_phases(
        [
            ("idle0", d(0.3, 0.6)),
            ("reach", d(1.1, 1.4)),
            ("settle", d(0.15, 0.3)),
            ("walk", steps * slot * tempo),
            ("settle2", d(0.15, 0.3)),
            ("release", d(1.0, 1.3)),
            ("idle1", d(0.3, 0.6)),
        ],
        max_s,
    )
    n = clip_frame_count(ph, fps, max_s)
    t_s = np.arange(n) / fps
    rot_l = frame.yaw(yaw)
    box0 = frame.world(rng.uniform(0.45, 0.55) + hy, 0.0, posed.bottom_m)
    wrists = [(box0 + rot_l @ grasps[s][0][0], rot_l @ grasps[s][0][1]) for s in (0, 1)]
    crouch, _ = choose_posture(
        skel,
        frame,
        posed,
        rot_l,
        box0,
        wrists,
        np.full(2, -ANKLE_BACK_M),
        half_width,
        HELD_POLE,
        z_range=(0.36, 0.8),
        clearance_m=0.04,
        feet_follow=True,
        knee_out=0.6,
    )
    box0 = box0 - (crouch[0] - DRAG_EXTRA_M[variant]) * frame.forward
    crouch[0] = DRAG_EXTRA_M[variant]
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])
    progress, st = walk(
        t_s,
        ph["walk"][0],
        ph["walk"][1] - ph["walk"][0],
        distance,
        steps,
        -ANKLE_BACK_M,
        int(rng.integers(2)),
        lift_m=0.05,
    )
    rise0 = ph["release"][0] + 0.3 * (ph["release"][1] - ph["release"][0])
    body = track(
        [(0.0, stand), (ph["reach"][0], stand), (ph["reach"][1], crouch), (rise0, crouch), (ph["release"][1], stand)],
        t_s,
    )
    pelvis_fz = np.stack([body[:, 0] + progress, body[:, 1]], -1)
    obj_trans = box0 + np.outer(progress, frame.forward)
    obj_rot_l = np.broadcast_to(rot_l, (n, 3, 3)).copy()
    anchors = [tuple(attached(obj_rot_l, obj_trans, p, r) for p, r in grasps[s]) for s in (0, 1)]
    keys = _hand_keys(ph, "reach", "settle", "release")
    hands, poles = _hands_and_poles(skel, frame, t_s, pelvis_fz, body[:, 2], anchors, keys, HELD_POLE)
    targets = body_targets(
        skel, frame, t_s, pelvis_fz, body[:, 2], st.ankle_f_m, st.ankle_lift_m, half_width, hands, poles, 0.6
    )
    holding = (t_s >= ph["settle"][1]) & (t_s <= ph["release"][0])
    extra = {"drag_distance_m": float(-distance), "crouch_pelvis_z_m": float(crouch[1]), "object_yaw_rad": float(yaw)}
    return Script(t_s, shape, obj_rot_l @ posed.rot, obj_trans, targets, holding, np.ones(n, bool), extra)
