"""The tracked reference built frame by frame, as a live stream delivers it (causal clean-up).

:class:`CausalReference` takes one kinematic state (qpos, world frame) at a time and keeps, per frame,
the cleaned state and its :class:`~repho_ros.sim.reference.Reference` row. Every correction uses the
frame itself and earlier ones only, so a row never changes once it is built:

kept (per frame, as :meth:`Reference.from_sequence` does them)
    ``object_above_floor`` (a sunken object is raised onto the floor); ``settle_resting_object`` (a
    resting object is turned into a stable resting pose and put on the floor, slid out of the body),
    with the stable pose chosen at the spell's first frame and kept through the spell (offline: the one
    nearest straight down over the whole spell); the grasp snap and the grip squeeze of the hands the
    frame's contacts say hold the object (``grasp_snap``, ``grasp_squeeze_m``).
left out (they need later frames than the lookahead gives, or the clip's ends)
    carried objects seated in the hands (``carry_seat_min_height_m``: a 1 s lift spell), resting objects
    held in one pose over a spell (``hold_untouched_object_m``, ``hold_max_travel_m``: spell medians), the
    fade of the settling correction around a spell (``settle_blend_s``), the feet grounded at the clip's
    ends (``ground_clip_ends``), the grasp lead before a holding spell (``grasp_lead_s``) and the
    smoothing of the grasp offsets over time (``grasp_smooth_frames``).

Velocities of the rows are backward differences (the reference's velocities feed the rewards only;
the observation's goals and the termination rules read positions, rotations, d_t and contacts); the
state a rollout starts from gets the central difference of :meth:`CausalReference.state`.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from repho_ros.data.rotations import matrix_to_quat, quat_to_matrix
from repho_ros.sim.kinematics import finite_difference_qvel, lowest_point_z
from repho_ros.sim.reference import Reference

#: Frames a :class:`CausalReference` keeps (older ones are dropped as new ones arrive).
KEEP_FRAMES = 512


def stack_rows(rows: list[Reference]) -> Reference:
    """One forward :class:`Reference` of 1-row references, in order (``frames`` = 0..len-1)."""
    first = rows[0]
    kw = {}
    for f in fields(Reference):
        v = getattr(first, f.name)
        kw[f.name] = np.concatenate([getattr(r, f.name) for r in rows]) if isinstance(v, np.ndarray) else v
    kw["frames"] = np.arange(len(rows))
    kw["direction"] = "forward"
    return Reference(**kw)


class CausalReference:
    """Reference rows of a stream of kinematic states (module doc).

    Args:
        hoi: the HOIModel (its ``cfg`` holds the clean-up switches).
        mesh, scale: the object's template mesh and scale (stable resting poses).
        fps: frame rate [Hz].
        cleanup: apply the causal clean-up; False: the states as given (a reference equal, row by row
            but for the velocities, to ``Reference.from_qpos`` of the whole clip).
    """

    def __init__(self, hoi, mesh, scale: float, fps: float, cleanup: bool = True):
        self.hoi, self.fps, self.cleanup = hoi, float(fps), bool(cleanup)
        self._mesh, self._scale = mesh, float(scale)
        self._down: np.ndarray | None = None  # stable down directions (S, 3), object frame (computed once)
        self._spell_dir: np.ndarray | None = None  # the current resting spell's down direction
        self.qpos: dict[int, np.ndarray] = {}  # frame -> cleaned state (nq,)
        self.rows: dict[int, Reference] = {}  # frame -> its 1-row reference
        self.clearance: dict[int, float] = {}  # frame -> the object's lowest point above the floor [m]
        self.first: int | None = None  # first frame of the current segment
        self.last: int | None = None  # newest frame

    def restart(self) -> None:
        """Forget every frame: the next one starts a new segment (after a gap in the stream)."""
        self.qpos.clear()
        self.rows.clear()
        self.clearance.clear()
        self.first = self.last = None
        self._spell_dir = None

    def add(self, frame: int, qpos: np.ndarray) -> Reference:
        """Clean up and add the state (nq,) of ``frame`` (the newest + 1, or any frame to start a
        segment); returns its 1-row reference."""
        q = np.array(qpos, np.float64)
        if self.cleanup:
            q = self._clean(q)
        prev = self.qpos.get(frame - 1, q)
        row = self._row(prev, q)
        if self.cleanup and row.c.any():
            q, row = self._grasp(prev, q, row)
        if self.first is None:
            self.first = frame
        self.last = frame
        self.qpos[frame], self.rows[frame] = q, row
        self.clearance[frame] = float(lowest_point_z(self.hoi.obj.points_m, row.obj_pos, row.obj_rot)[0])
        for store in (self.qpos, self.rows, self.clearance):  # keep the last KEEP_FRAMES
            store.pop(frame - KEEP_FRAMES, None)
        return row

    def window(self, start: int, size: int) -> Reference:
        """Rows ``start .. start + size - 1``; rows past the newest frame repeat it (as the goal rows of an
        offline rollout are clamped to the clip's last frame)."""
        newest = self.last
        return stack_rows([self.rows[min(f, newest)] for f in range(start, start + size)])

    def state(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """The cleaned state (nq,) of ``frame`` and its central-difference velocity (nv,) (one-sided at the
        segment's ends), the start state of a rollout there."""
        frames = [f for f in (frame - 1, frame, frame + 1) if f in self.qpos]
        if len(frames) == 1:  # a segment of one frame: at rest
            return self.qpos[frame].copy(), np.zeros(self.hoi.nv)
        q = np.stack([self.qpos[f] for f in frames])
        v = finite_difference_qvel(self.hoi, q, self.fps)
        return self.qpos[frame].copy(), v[frames.index(frame)]

    # ------------------------------------------------------------------ internals
    def _row(self, prev: np.ndarray, q: np.ndarray, grip: np.ndarray | None = None) -> Reference:
        two = np.stack([prev, q])
        qvel = finite_difference_qvel(self.hoi, two, self.fps)  # both rows: the backward difference
        g = None if grip is None else np.stack([grip, grip])
        ref = Reference.from_qpos(self.hoi, two, qvel, self.fps, g)
        return stack_rows([_take(ref, 1)])

    def _clean(self, q: np.ndarray) -> np.ndarray:
        from repho_ros.sim.cleanup import push_out_of_body, settle_rotations, stable_down_directions, untouched_frames

        hoi, cfg = self.hoi, self.hoi.cfg
        o = hoi.obj_qpos.start
        rot = quat_to_matrix(q[o + 3 : o + 7] / np.linalg.norm(q[o + 3 : o + 7]))
        low = float(lowest_point_z(hoi.obj.points_m, q[None, o : o + 3], rot[None])[0])
        if cfg.object_above_floor and low < 0:
            q[o + 2] -= low
            low = 0.0
        rest = low < cfg.resting_clearance_m
        if not rest and cfg.settle_resting_object and cfg.unsupported_object_max_m > 0:
            if cfg.hold_untouched_object_m > 0 and low < cfg.unsupported_object_max_m:
                rest = bool(untouched_frames(hoi, q[None])[0])
        if not (cfg.settle_resting_object and rest):
            self._spell_dir = None
            return q
        if self._down is None:
            self._down = stable_down_directions(self._mesh, self._scale)
        if self._spell_dir is None:  # the spell's first frame: the stable pose nearest straight down now
            world_down = rot @ self._down.T  # (3, S)
            self._spell_dir = self._down[int(np.argmax(-world_down[2]))][None]
        rot = settle_rotations(rot[None], self._spell_dir)[0]
        q[o + 3 : o + 7] = matrix_to_quat(rot)
        q[o + 2] -= float(lowest_point_z(hoi.obj.points_m, q[None, o : o + 3], rot[None])[0])
        return push_out_of_body(hoi, q[None])[0]

    def _grasp(self, prev: np.ndarray, q: np.ndarray, row: Reference) -> tuple[np.ndarray, Reference]:
        from repho_ros.sim.grasp import grip_offsets, snap_hands_to_object

        hoi = self.hoi
        holding = row.c > 0.5  # (1, 2)
        if hoi.cfg.grasp_snap:
            q = snap_hands_to_object(hoi, q[None], holding, self.fps)[0]
            row = self._row(prev, q)
            holding = row.c > 0.5
        grip = grip_offsets(hoi, q[None], holding, self.fps)[0]
        return q, self._row(prev, q, grip)


def _take(ref: Reference, row: int) -> Reference:
    kw = {f.name: getattr(ref, f.name) for f in fields(Reference)}
    for k, v in kw.items():
        if isinstance(v, np.ndarray):
            kw[k] = v[row : row + 1].copy()
    return Reference(**kw)
