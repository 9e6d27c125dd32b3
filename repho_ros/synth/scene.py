"""Shared pieces of the generator's kinds: the person's frame, the object's shape, what a kind gets and
what it returns.

A kind describes its motion in the person's frame ``(forward f, left l, up z)`` [m] with the origin
on the floor; :class:`PersonFrame` maps that into the world. A kind's builder gets a :class:`ClipSetup`
and returns a :class:`Script`: the object trajectory and the :class:`~repho_ros.synth.pose.BodyTargets`
the IK solves (assembled with ``targets.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import rot_z
from repho_ros.synth.objects import template, template_sdf
from repho_ros.synth.pose import BodyTargets
from repho_ros.synth.timing import phase_schedule


@dataclass(frozen=True)
class PersonFrame:
    """Ground frame of the person: origin (x, y) on the floor [m] and heading [rad] (0 faces -Y)."""

    origin_xy: tuple[float, float]
    heading_rad: float

    @property
    def forward(self) -> np.ndarray:
        """World unit vector (3,) the person faces."""
        return rot_z(self.heading_rad) @ np.array([0.0, -1.0, 0.0])

    @property
    def left(self) -> np.ndarray:
        """World unit vector (3,) to the person's left."""
        return rot_z(self.heading_rad) @ np.array([1.0, 0.0, 0.0])

    def world(self, fwd, left, up) -> np.ndarray:
        """World points (..., 3) of local coordinates forward, left, up (broadcast arrays) [m]."""
        fwd, left, up = np.broadcast_arrays(np.asarray(fwd, float), np.asarray(left, float), np.asarray(up, float))
        o = np.array([self.origin_xy[0], self.origin_xy[1], 0.0])
        z_axis = np.array([0.0, 0.0, 1.0])
        return o + fwd[..., None] * self.forward + left[..., None] * self.left + up[..., None] * z_axis

    def local(self, points_m) -> np.ndarray:
        """Person-frame (forward, left, up) coordinates (..., 3) of world points (..., 3) [m] (the inverse of
        :meth:`world`)."""
        d = np.asarray(points_m) - np.array([self.origin_xy[0], self.origin_xy[1], 0.0])
        return np.stack([d @ self.forward, d @ self.left, d[..., 2]], -1)

    def direction(self, fwd, left, up) -> np.ndarray:
        """World direction (3,) of a local direction (forward, left, up)."""
        return fwd * self.forward + left * self.left + up * np.array([0.0, 0.0, 1.0])

    def yaw(self, extra_rad: float = 0.0) -> np.ndarray:
        """Rotation (3, 3) of an object turned with the person: template +x along ``left``, +y backwards."""
        return rot_z(self.heading_rad + extra_rad)


@dataclass(frozen=True)
class ObjectShape:
    """A procedural object at a uniform scale; ``half_m`` is its scaled half bounding box [m]."""

    name: str
    scale: float

    @property
    def half_m(self) -> np.ndarray:
        return 0.5 * self.scale * template(self.name).extents_m

    @property
    def bottom_m(self) -> float:
        """Height of the template centre above its lowest point, scaled [m]."""
        return float(-self.scale * np.asarray(template(self.name).mesh.vertices)[:, 2].min())

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] of object-frame points (..., 3) (metres, scale applied)."""
        return self.scale * template_sdf(self.name, np.asarray(points) / self.scale)


@dataclass
class Script:
    """What a kind produces before IK.

    Attributes:
        t_s: (T,) frame times [s].
        shape: the object and its scale.
        obj_rot: (T, 3, 3), obj_trans_m: (T, 3) object pose in the world.
        targets: body targets for :func:`repho_ros.synth.pose.solve_pose`.
        holding: (T,) bool, frames where the hands are at their grasp on the object.
        supported: (T,) bool, frames where the object rests on the floor.
        extra: JSON-friendly facts for the sequence meta.
    """

    t_s: np.ndarray
    shape: ObjectShape
    obj_rot: np.ndarray
    obj_trans_m: np.ndarray
    targets: BodyTargets
    holding: np.ndarray
    supported: np.ndarray
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ClipSetup:
    """What a kind's builder gets.

    Attributes:
        skel: the body.
        rng: the clip's random draws (every variant of a clip makes the same draws).
        frame: where the person stands and faces.
        shape: the object at its scale.
        fps: frame rate [Hz].
        tempo: factor on every drawn phase duration.
        max_s: longest clip [s]; the phases are compressed to fit.
        variant: which of the kind's variants of the motion to make (0 = the first).
    """

    skel: Skeleton
    rng: np.random.Generator
    frame: PersonFrame
    shape: ObjectShape
    fps: float
    tempo: float
    max_s: float
    variant: int = 0

    def phases(self, phases) -> tuple[dict[str, tuple[float, float]], np.ndarray]:
        """Phase name -> (start, end) [s] and the frame times ``t_s`` (T,) [s] of this clip's ``phases``
        (:func:`~repho_ros.synth.timing.phase_schedule`)."""
        return phase_schedule(self.rng, self.tempo, phases, self.fps, self.max_s)


def attached(
    obj_rot: np.ndarray, obj_trans_m: np.ndarray, pos_local: np.ndarray, rot_local: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World pose per frame of a pose fixed in the object frame: (T, 3) and (T, 3, 3)."""
    return obj_rot @ pos_local + obj_trans_m, obj_rot @ rot_local


def per_frame(value, n: int) -> np.ndarray:
    """``n`` copies (n, ...) of ``value`` (an array or nested list), one per frame."""
    return np.broadcast_to(value, (n, *np.shape(value))).copy()


def bisect(moves_low_up, lo: float, hi: float, iterations: int) -> tuple[float, float]:
    """Bracket ``(lo, hi)`` after ``iterations`` halvings: the midpoint replaces ``lo`` where
    ``moves_low_up(mid)`` is true, else ``hi``."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if moves_low_up(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def segments(mask: np.ndarray) -> list[list[int]]:
    """``[[start, stop), ...]`` runs of True in a (T,) bool mask."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.nonzero(np.diff(m.astype(int)))[0]
    return [[int(a), int(b)] for a, b in zip(edges[::2], edges[1::2])]
