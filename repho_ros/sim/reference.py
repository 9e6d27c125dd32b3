"""The tracked reference: per-frame targets precomputed from a sequence (or from simulated states).

Rows are in the tracking direction's time order. A forward reference has ``frames = 0..T-1``; its
:meth:`Reference.reversed` view has the rows in reverse order (``frames = T-1..0``) with every
velocity negated, which is what the backward policy tracks. ``frames`` always holds forward-time
sequence indices.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from repho_ros.errors import InputError
from repho_ros.sim.cleanup import clean_object_poses
from repho_ros.sim.grasp import grip_offsets, snap_hands_to_object
from repho_ros.sim.grounding import ground_clip_ends
from repho_ros.sim.kinematics import (
    BodyState,
    SurfaceQuery,
    finite_difference_qvel,
    hand_distances,
    lowest_point_z,
    state_from_qpos,
)
from repho_ros.sim.retarget import seq_to_qpos

_VELOCITIES = ("qvel", "body_linvel", "body_angvel", "obj_linvel", "obj_angvel")


def reference_contacts(hand_dist: np.ndarray, obj_lowest_z: np.ndarray, cfg) -> np.ndarray:
    """Hand contact markers (T, 2) in {0, 1} from hand-object distances (T, 2) [m] and the object's lowest
    surface point height (T,) [m].

    A hand touches when it is within ``cfg.ref_contact_m`` of the surface, and also, while the object is
    off the floor (lowest point above ``cfg.carry_clearance_m``), when it is within ``cfg.carry_contact_m``:
    a carried object is held by the hands near it, even where a noisy reconstruction leaves them
    centimetres off its surface.
    """
    touch = hand_dist < cfg.ref_contact_m
    if cfg.carry_contact_m > 0:
        carried = (np.asarray(obj_lowest_z) > cfg.carry_clearance_m)[:, None]
        touch |= carried & (hand_dist < cfg.carry_contact_m)
    return touch.astype(np.float64)


@dataclass
class Reference(BodyState):
    """Per-frame reference quantities, T rows in tracking order (a :class:`BodyState` with more fields).

    Attributes:
        fps: frame rate [Hz]. direction: ``"forward"`` or ``"backward"``.
        frames: (T,) forward-time sequence index of each row.
        qpos: (T, nq), qvel: (T, nv) (velocities in this reference's time direction).
        body_pos (T, 52, 3) [m], body_rot (T, 52, 3, 3), body_linvel (T, 52, 3) [m/s],
        body_angvel (T, 52, 3) [rad/s]; obj_pos (T, 3), obj_rot (T, 3, 3), obj_linvel (T, 3),
        obj_angvel (T, 3): world frame.
        d: (T, 52, 3) vector from each joint to the nearest object surface point [m].
        c: (T, 2) hand contact markers (left, right) in {0, 1}: see :func:`reference_contacts`.
        hand_dist: (T, 2) closest hand-joint distance to the object surface [m] (over the hand joints
            in ``hoi.obs_joints``).
        grip: (T, nu) offsets [rad] added to the PD targets of the holding arms: the grip of
            :func:`repho_ros.sim.grasp.grip_offsets` (zeros when nothing is held).
    """

    fps: float
    direction: str
    frames: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    d: np.ndarray
    c: np.ndarray
    hand_dist: np.ndarray
    grip: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    @staticmethod
    def from_sequence(seq, hoi) -> Reference:
        """Forward reference of a sequence (qvel by central differences at ``seq.fps``), after the object
        pose clean-up of :func:`repho_ros.sim.cleanup.clean_object_poses`, the feet put on the floor at
        the clip's ends (:func:`repho_ros.sim.grounding.ground_clip_ends`) and the grasp retargeting of
        :func:`repho_ros.sim.grasp.snap_hands_to_object` (SimConfig switches)."""
        seq.validate(seq.name)
        qpos = clean_object_poses(hoi, seq_to_qpos(seq, hoi), seq.obj.mesh, seq.obj.scale)
        ref = Reference.from_qpos(hoi, qpos, None, seq.fps)
        cfg = hoi.cfg
        grounded = ground_clip_ends(
            hoi,
            qpos,
            seq.valid,
            seq.fps,
            cfg.ground_ends_tolerance_m,
            cfg.ground_ends_window_m,
            cfg.ground_ends_blend_s,
            held=ref.c.max(axis=1) > 0.5,
        )
        if not np.array_equal(grounded, qpos):
            qpos = grounded
            ref = Reference.from_qpos(hoi, qpos, None, seq.fps)
        if not ref.c.any():
            return ref
        if hoi.cfg.grasp_snap:
            qpos = snap_hands_to_object(hoi, qpos, ref.c > 0.5, seq.fps)
            ref = Reference.from_qpos(hoi, qpos, None, seq.fps)
        return replace(ref, grip=grip_offsets(hoi, qpos, ref.c > 0.5, seq.fps))  # the same states, plus the grip

    @staticmethod
    def from_qpos(
        hoi, qpos: np.ndarray, qvel: np.ndarray | None, fps: float, grip: np.ndarray | None = None
    ) -> Reference:
        """Forward reference from states (T, nq) and forward-time velocities (T, nv) (None: differences);
        ``grip`` (T, nu): PD-target offsets of the holding hands (None: zeros)."""
        qpos = np.array(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != hoi.nq or qpos.shape[0] < 2:
            raise InputError("Reference.from_qpos", f"expected qpos (T >= 2, {hoi.nq}), got {qpos.shape}", "qpos")
        if qvel is None:
            qvel = finite_difference_qvel(hoi, qpos, fps)
        qvel = np.array(qvel, dtype=np.float64)
        if qvel.shape != (qpos.shape[0], hoi.nv):
            raise InputError(
                "Reference.from_qpos", f"expected qvel {(qpos.shape[0], hoi.nv)}, got {qvel.shape}", "qvel"
            )
        for key, arr in (("qpos", qpos), ("qvel", qvel)):
            if not np.all(np.isfinite(arr)):
                raise InputError("Reference.from_qpos", "non-finite values", key)
        for s in (slice(3, 7), slice(hoi.obj_qpos.start + 3, hoi.obj_qpos.stop)):
            qpos[:, s] /= np.linalg.norm(qpos[:, s], axis=1, keepdims=True)
        st: BodyState = state_from_qpos(hoi, qpos, qvel)
        query = SurfaceQuery(hoi.obj.points_m)
        d = query.vectors(st.body_pos, st.obj_pos, st.obj_rot)
        hand = hand_distances(d[:, list(hoi.obs_joints)], hoi.obs_joints)
        lowest_z = lowest_point_z(hoi.obj.points_m, st.obj_pos, st.obj_rot)
        t = qpos.shape[0]
        grip = np.zeros((t, hoi.nu)) if grip is None else np.array(grip, dtype=np.float64)
        if grip.shape != (t, hoi.nu):
            raise InputError("Reference.from_qpos", f"expected grip {(t, hoi.nu)}, got {grip.shape}", "grip")
        return Reference(
            fps=float(fps),
            direction="forward",
            frames=np.arange(t),
            qpos=qpos,
            qvel=qvel,
            body_pos=st.body_pos,
            body_rot=st.body_rot,
            body_linvel=st.body_linvel,
            body_angvel=st.body_angvel,
            obj_pos=st.obj_pos,
            obj_rot=st.obj_rot,
            obj_linvel=st.obj_linvel,
            obj_angvel=st.obj_angvel,
            d=d,
            c=reference_contacts(hand, lowest_z, hoi.cfg),
            hand_dist=hand,
            grip=grip,
        )

    def reversed(self) -> Reference:
        """The time-reversed view: rows in reverse order, velocities negated, direction flipped."""
        kw = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v[::-1].copy()
                if f.name in _VELOCITIES:
                    v = -v
            kw[f.name] = v
        kw["direction"] = "backward" if self.direction == "forward" else "forward"
        return Reference(**kw)

    def forward(self) -> Reference:
        """This reference in forward time order."""
        return self if self.direction == "forward" else self.reversed()

    def row_of_frame(self, frames: np.ndarray) -> np.ndarray:
        """Row index of forward-time frames (n,) in this reference."""
        frames = np.asarray(frames, np.int64)
        return frames if self.direction == "forward" else self.num_frames - 1 - frames

    def with_states(self, hoi, rows: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> Reference:
        """A copy whose given rows are replaced by states (qpos, qvel in this reference's time direction)."""
        fwd = self.forward()
        q, v = fwd.qpos.copy(), fwd.qvel.copy()
        frames = self.frames[np.asarray(rows, np.int64)]
        q[frames] = qpos
        v[frames] = qvel if self.direction == "forward" else -np.asarray(qvel)
        out = Reference.from_qpos(hoi, q, v, self.fps, fwd.grip)
        return out if self.direction == "forward" else out.reversed()

    def copy(self) -> Reference:
        return replace(
            self,
            **{
                f.name: getattr(self, f.name).copy()
                for f in fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)
            },
        )
