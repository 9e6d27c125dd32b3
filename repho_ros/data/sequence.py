"""The HOI sequence: one person, one rigid object, per-frame poses.

World convention: Z up, gravity along -Z, the floor is the plane z = 0, metres, seconds.
Object vertices in the world: ``V_world = scale * R_t @ V_template + t_t`` with the template
mean-centred. Human: SMPL-H parameters (axis-angle, see ``repho_ros.body.skeleton``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from repho_ros.errors import InputError

#: The world convention every sequence in memory uses.
WORLD_CONVENTION = "z_up_gravity_-z_floor_z0"
#: Largest Frobenius norm of ``R^T R - I`` a stored object rotation may have (float32 round trips stay
#: below 1e-6; a scaled or sheared matrix is far beyond).
ROTATION_TOL = 1e-4


@dataclass
class HumanMotion:
    """SMPL-H parameters over T frames.

    Attributes:
        pose_aa: (T, 52, 3) axis-angle [rad]: global orientation then 51 joints.
        betas: (10,) shape coefficients, shared by all frames.
        trans_m: (T, 3) SMPL root translation [m] (pelvis = trans + rest pelvis).
        gender: "male", "female" or "neutral".
    """

    pose_aa: np.ndarray
    betas: np.ndarray
    trans_m: np.ndarray
    gender: str = "neutral"


@dataclass
class ObjectMotion:
    """A rigid object over T frames.

    Attributes:
        name: object name (e.g. ``boxmedium``).
        mesh: template mesh, mean-centred, in metres before ``scale``.
        rot: (T, 3, 3) rotation matrices, world from object (column vectors).
        trans_m: (T, 3) object position [m] (the template's centre in the world).
        scale: uniform scale applied to the template.
    """

    name: str
    mesh: trimesh.Trimesh
    rot: np.ndarray
    trans_m: np.ndarray
    scale: float = 1.0

    def vertices(self, frames: np.ndarray | slice | None = None) -> np.ndarray:
        """World vertices (T', V, 3) of the chosen frames (all by default)."""
        sel = slice(None) if frames is None else frames
        v = np.asarray(self.mesh.vertices) * self.scale
        return np.einsum("tij,vj->tvi", self.rot[sel], v) + self.trans_m[sel][:, None, :]


@dataclass
class HOISequence:
    """A human-object interaction sequence in the world convention.

    Attributes:
        name: sequence name (e.g. ``Date03_Sub03_boxmedium``).
        fps: frame rate [Hz].
        frame_times_s: (T,) time of each frame [s] from the sequence start.
        valid: (T,) bool, False where a frame was not reconstructed/registered or a
            rollout failed; such frames hold interpolated or held values.
        human: SMPL-H motion.
        obj: object motion.
        world_from_source: (4, 4) homogeneous transform that took the source frame (e.g. the
            camera) into this world; identity for data generated in the world.
        meta: free-form provenance (strings/numbers), kept by the file format.
    """

    name: str
    fps: float
    frame_times_s: np.ndarray
    valid: np.ndarray
    human: HumanMotion
    obj: ObjectMotion
    world_from_source: np.ndarray = field(default_factory=lambda: np.eye(4))
    meta: dict = field(default_factory=dict)
    world_convention: str = WORLD_CONVENTION

    @property
    def num_frames(self) -> int:
        return int(self.frame_times_s.shape[0])

    def validate(self, source: str = "<memory>") -> HOISequence:
        """The one check every sequence passes, whatever its source (loaders, bags, the publisher).

        Shapes; finite values; at least 2 frames; fps > 0; frame times strictly increasing; object
        scale > 0; every object rotation orthonormal with det +1 within :data:`ROTATION_TOL`
        (Frobenius norm of ``R^T R - I``). Raises :class:`InputError` naming ``source``, the key and
        the first offending frame.
        """
        t = self.num_frames
        checks = {
            "frame_times_s": (self.frame_times_s, (t,)),
            "valid": (self.valid, (t,)),
            "human.pose_aa": (self.human.pose_aa, (t, 52, 3)),
            "human.betas": (self.human.betas, (10,)),
            "human.trans_m": (self.human.trans_m, (t, 3)),
            "obj.rot": (self.obj.rot, (t, 3, 3)),
            "obj.trans_m": (self.obj.trans_m, (t, 3)),
        }
        for key, (arr, shape) in checks.items():
            if np.shape(arr) != shape:
                raise InputError(source, f"expected shape {shape}, got {np.shape(arr)}", key)
            if key != "valid" and not np.all(np.isfinite(arr)):
                bad = tuple(int(i) for i in np.argwhere(~np.isfinite(np.asarray(arr, dtype=float)))[0])
                raise InputError(source, f"non-finite value at index {bad}", key)
        if t < 2:
            raise InputError(source, f"a sequence needs at least 2 frames, got {t}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(source, f"fps must be positive, got {self.fps}", "fps")
        steps = np.diff(np.asarray(self.frame_times_s, float))
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0)) + 1
            raise InputError(
                source,
                f"frame times must increase: frame {i} at {self.frame_times_s[i]:.6g} s "
                f"follows {self.frame_times_s[i - 1]:.6g} s",
                "frame_times_s",
            )
        if not np.isfinite(self.obj.scale) or self.obj.scale <= 0:
            raise InputError(source, f"object scale must be positive, got {self.obj.scale}", "obj.scale")
        rot = np.asarray(self.obj.rot, float)
        err = np.linalg.norm(np.einsum("tji,tjk->tik", rot, rot) - np.eye(3), axis=(1, 2))
        det = np.linalg.det(rot)
        bad = (err > ROTATION_TOL) | (det <= 0)
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(
                source,
                f"frame {i} is not a rotation (|R^T R - I| = {err[i]:.3g}, tolerance "
                f"{ROTATION_TOL:g}; det {det[i]:.3g}, expected +1)",
                "obj.rot",
            )
        return self

    def slice(self, start: int, stop: int) -> HOISequence:
        """Frames [start, stop) as a new sequence (arrays copied)."""
        sl = slice(start, stop)
        return replace(
            self,
            frame_times_s=self.frame_times_s[sl].copy(),
            valid=self.valid[sl].copy(),
            human=replace(self.human, pose_aa=self.human.pose_aa[sl].copy(), trans_m=self.human.trans_m[sl].copy()),
            obj=replace(self.obj, rot=self.obj.rot[sl].copy(), trans_m=self.obj.trans_m[sl].copy()),
        )

    def copy(self) -> HOISequence:
        """A deep copy of the per-frame arrays (the mesh is shared)."""
        out = self.slice(0, self.num_frames)
        out.human.betas = self.human.betas.copy()
        out.meta = dict(self.meta)
        return out


def hold_invalid_frames(seq: HOISequence) -> HOISequence:
    """Fill frames marked invalid with the nearest valid frame's values (in place; returns seq)."""
    valid = np.asarray(seq.valid, bool)
    if valid.all() or not valid.any():
        return seq
    idx = np.arange(seq.num_frames)
    nearest = np.interp(idx, idx[valid], idx[valid])
    prev_valid = np.maximum.accumulate(np.where(valid, idx, -1))
    src = np.where(prev_valid >= 0, prev_valid, np.round(nearest).astype(int))
    seq.human.pose_aa[:] = seq.human.pose_aa[src]
    seq.human.trans_m[:] = seq.human.trans_m[src]
    seq.obj.rot[:] = seq.obj.rot[src]
    seq.obj.trans_m[:] = seq.obj.trans_m[src]
    return seq
