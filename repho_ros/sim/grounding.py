"""Feet on the floor where a refinement starts: the first and last valid frames of a reference.

A forward policy starts its clip at the first valid frame and a backward one at the last. A monocular
reconstruction puts a standing person's soles a few centimetres into or above the floor at any single
frame, even when the floor itself is well estimated (per-frame noise of the root height). Started from
such a frame, the simulated feet are ejected from the floor or drop onto it before the policy acts.

:func:`ground_clip_ends` moves the human (and an object held off the floor) vertically so that the
lowest point of the four foot boxes is on the floor (z = 0) at each end frame whose feet are near it,
and fades that shift out over ``blend_s``: nothing jumps, and frames away from the ends are untouched.
An end whose feet are far from the floor (a jump, a person seated on something high) is left alone.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho_ros.data.rotations import quat_to_matrix
from repho_ros.sim.kinematics import lowest_point_z

FOOT_JOINTS = (7, 8, 10, 11)  # SMPL-H ankles and feet: the bodies that carry the foot boxes
_CORNER_SIGNS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)


def lowest_foot_z(hoi, qpos_row: np.ndarray) -> float:
    """Height [m] of the lowest corner of the humanoid's foot boxes in state ``qpos_row`` (nq,)."""
    m, d = hoi.model, mujoco.MjData(hoi.model)
    d.qpos[:] = qpos_row
    mujoco.mj_kinematics(m, d)
    feet = {int(hoi.body_ids[j]) for j in FOOT_JOINTS}
    return min(
        float((d.geom_xpos[g] + (_CORNER_SIGNS * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T)[:, 2].min())
        for g in range(m.ngeom)
        if m.geom_bodyid[g] in feet and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    )


def end_shift_weights(num_frames: int, end_frame: int, blend_frames: int, towards_start: bool) -> np.ndarray:
    """(T,) weight of an end frame's shift: 1 at ``end_frame`` and beyond it (towards the clip's edge),
    falling linearly to 0 over ``blend_frames`` frames into the clip.

    >>> end_shift_weights(6, 1, 2, towards_start=True).tolist()
    [1.0, 1.0, 0.5, 0.0, 0.0, 0.0]
    """
    t = np.arange(num_frames, dtype=np.float64)
    into_clip = (t - end_frame) if towards_start else (end_frame - t)
    return np.clip(1.0 - into_clip / max(int(blend_frames), 1), 0.0, 1.0)


def ground_clip_ends(
    hoi,
    qpos: np.ndarray,
    valid: np.ndarray,
    fps: float,
    tolerance_m: float,
    window_m: float,
    blend_s: float,
    held: np.ndarray | None = None,
) -> np.ndarray:
    """States (T, nq) with the feet put on the floor at the first and the last valid frame.

    Args:
        hoi: the HOIModel (its foot boxes and the human root / object free joints).
        qpos: (T, nq) reference states.
        valid: (T,) bool, the frames a refinement may start from.
        fps: frame rate [Hz].
        tolerance_m: an end whose lowest foot point is within this of the floor is left as it is [m].
        window_m: an end whose lowest foot point is farther than this from the floor is left as it is [m].
        blend_s: the shift fades out over this long into the clip [s].
        held: (T,) bool, frames whose object is held by a hand; the object moves with the human there,
            unless it is resting on the floor.

    Returns:
        a copy of ``qpos``; the root height (column 2) and a held object's height change near the ends.
    """
    out = np.array(qpos, dtype=np.float64)
    ids = np.flatnonzero(np.asarray(valid, bool))
    if ids.size == 0 or window_m <= tolerance_m:
        return out
    t = out.shape[0]
    blend = int(round(blend_s * fps))
    obj_z = hoi.obj_qpos.start + 2
    for end, towards_start in ((int(ids[0]), True), (int(ids[-1]), False)):
        low = lowest_foot_z(hoi, out[end])
        if not tolerance_m < abs(low) <= window_m:
            continue
        shift = -low * end_shift_weights(t, end, blend, towards_start)
        out[:, 2] += shift
        if held is not None and held[end]:
            st = out[end, hoi.obj_qpos]
            resting = lowest_point_z(hoi.obj.points_m, st[None, :3], quat_to_matrix(st[3:7])[None])[0] < 0.02
            if not resting:
                out[:, obj_z] += shift
    return out
