"""SMPL-H parameters + object pose <-> MuJoCo qpos of the HOI model (exact both ways).

qpos layout: humanoid free joint (pelvis position [m], quaternion w x y z), 3 hinges per joint of
``hoi.hinge_joints`` (see ``hinges.py``), then the object's free joint (template centre position,
quaternion). The pelvis position is ``trans_m + skeleton.pelvis_rest_m``; the pelvis rotation is the
global orientation. The ``body`` preset has no finger hinges: :func:`qpos_to_seq` gives the fingers
the rest pose (what was simulated).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle, matrix_to_quat, quat_to_matrix
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError


def seq_to_qpos(seq: HOISequence, hoi) -> np.ndarray:
    """Per-frame qpos (T, nq) of a sequence (finger poses are dropped for the ``body`` preset)."""
    pose = np.asarray(seq.human.pose_aa, np.float64)
    t = pose.shape[0]
    qpos = np.zeros((t, hoi.nq))
    qpos[:, 0:3] = np.asarray(seq.human.trans_m) + hoi.skeleton.pelvis_rest_m
    qpos[:, 3:7] = matrix_to_quat(axis_angle_to_matrix(pose[:, 0]))
    qpos[:, hoi.hinge_qpos] = hoi.hinge_map.aa_to_hinges(pose[:, list(hoi.hinge_joints)])
    o = hoi.obj_qpos
    qpos[:, o.start : o.start + 3] = seq.obj.trans_m
    qpos[:, o.start + 3 : o.stop] = matrix_to_quat(seq.obj.rot)
    return qpos


def qpos_to_pose(qpos: np.ndarray, hoi) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """qpos (..., nq) -> pose_aa (..., 52, 3), trans_m (..., 3), obj rot (..., 3, 3), obj trans_m (..., 3)."""
    qpos = np.asarray(qpos, np.float64)
    pose = np.zeros(qpos.shape[:-1] + (52, 3))
    pose[..., 0, :] = matrix_to_axis_angle(quat_to_matrix(qpos[..., 3:7]))
    pose[..., list(hoi.hinge_joints), :] = hoi.hinge_map.hinges_to_aa(qpos[..., hoi.hinge_qpos])
    trans = qpos[..., 0:3] - hoi.skeleton.pelvis_rest_m
    o = hoi.obj_qpos
    return pose, trans, quat_to_matrix(qpos[..., o.start + 3 : o.stop]), qpos[..., o.start : o.start + 3].copy()


def qpos_to_seq(qpos: np.ndarray, template_seq: HOISequence, hoi, frames: np.ndarray | None = None) -> HOISequence:
    """A sequence from per-frame qpos (L, nq), everything else (name, betas, mesh, ...) from the template.

    Args:
        qpos: (L, nq) states.
        template_seq: the sequence the states belong to.
        hoi: the HOIModel.
        frames: (L,) template frame index of each row (times and validity are taken from there);
            None means all template frames in order (L must equal its frame count).
    Raises:
        InputError: wrong shapes or non-finite states.
    """
    qpos = np.asarray(qpos, np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != hoi.nq:
        raise InputError("qpos_to_seq", f"expected qpos of shape (L, {hoi.nq}), got {qpos.shape}", "qpos")
    if not np.all(np.isfinite(qpos)):
        raise InputError("qpos_to_seq", "qpos has non-finite values", "qpos")
    if frames is None:
        if qpos.shape[0] != template_seq.num_frames:
            raise InputError(
                "qpos_to_seq",
                f"{qpos.shape[0]} states for a {template_seq.num_frames}-frame template (pass frames=)",
                "qpos",
            )
        frames = np.arange(template_seq.num_frames)
    frames = np.asarray(frames, np.int64)
    if (
        frames.shape != (qpos.shape[0],)
        or frames.min(initial=0) < 0
        or frames.max(initial=0) >= template_seq.num_frames
    ):
        raise InputError("qpos_to_seq", f"frames must be (L,) indices into {template_seq.num_frames} frames", "frames")
    pose, trans, orot, otrans = qpos_to_pose(qpos, hoi)
    return replace(
        template_seq,
        frame_times_s=np.asarray(template_seq.frame_times_s)[frames].copy(),
        valid=np.asarray(template_seq.valid)[frames].copy(),
        human=replace(template_seq.human, pose_aa=pose, trans_m=trans, betas=template_seq.human.betas.copy()),
        obj=replace(template_seq.obj, rot=orot, trans_m=otrans),
        meta=dict(template_seq.meta),
    )
