"""``drag_long``: crouch at the near end of a long object lying on the floor, grip its sides and
walk backwards dragging it 0.8-1.4 m along the floor, then let go and stand up.

The object lies on its side (its long template axis along the person's forward direction), so its
shape is a :class:`PosedShape`: the template turned by a fixed rotation before the kind's own yaw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.synth.handling import HELD_POLE, grasp_wrists, side_grasps
from repho_ros.synth.kinds_box import CrouchWalk, crouch_walk, crouch_walk_phases
from repho_ros.synth.objects import template, template_sdf
from repho_ros.synth.posture import choose_posture
from repho_ros.synth.scene import ClipSetup, ObjectShape, Script

#: Lying on its side: the template's up axis (z) turned to the person's forward direction (-y).
LYING = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
#: Variants: the crouched pelvis this far ahead of the feet [m].
DRAG_EXTRA_M = (0.0, -0.06, 0.06)
#: drag_long's crouch-walk: backwards, the feet lifted 5 cm, the knees spread.
DRAG_WALK = CrouchWalk(DRAG_EXTRA_M, 0.05, HELD_POLE, 0.6)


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


def drag_long(setup: ClipSetup) -> Script:
    """Crouch, grip the sides of a lying long object at its near end and walk backwards dragging it.

    ``variant`` (0..2) leaves the crouched pelvis ``DRAG_EXTRA_M`` ahead of the feet.
    """
    skel, rng, frame, shape = setup.skel, setup.rng, setup.frame, setup.shape
    posed = PosedShape(shape.name, shape.scale, LYING)
    hy = posed.half_m[1]
    y = hy - rng.uniform(0.08, 0.14)  # the grip, behind the near end
    grasps = side_grasps(posed, y, rng.uniform(0.3, 0.6))
    half_width = rng.uniform(0.11, 0.15)
    yaw = rng.uniform(-0.1, 0.1)
    distance = -rng.uniform(0.8, 1.4)
    steps = int(np.ceil(-distance / 0.25)) + 1
    slot = rng.uniform(0.5, 0.6)
    ph, t_s = setup.phases(crouch_walk_phases(steps * slot * setup.tempo))
    rot_l = frame.yaw(yaw)
    box0 = frame.world(rng.uniform(0.45, 0.55) + hy, 0.0, posed.bottom_m)
    crouch, _ = choose_posture(
        skel,
        frame,
        posed,
        rot_l,
        box0,
        grasp_wrists(rot_l, box0, grasps),
        half_width,
        HELD_POLE,
        z_range=(0.36, 0.8),
        clearance_m=0.04,
        feet_follow=True,
        knee_out=0.6,
    )
    script = crouch_walk(setup, DRAG_WALK, ph, t_s, grasps, rot_l, box0, crouch, distance, steps, half_width)
    script.obj_rot = script.obj_rot @ posed.rot  # the template lies on its side
    script.extra = {
        "drag_distance_m": float(-distance),
        "crouch_pelvis_z_m": float(crouch[1]),
        "object_yaw_rad": float(yaw),
    }
    return script
