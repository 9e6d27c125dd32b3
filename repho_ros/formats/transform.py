"""Rigid frame changes of a whole HOI sequence (camera <-> world).

SMPL semantics: a rigid change ``x' = R x + p`` turns the global orientation ``R_g`` into
``R @ R_g`` and moves the translation so that the pelvis (``trans + pelvis_rest``) moves rigidly:
``trans' = R (trans + J0) + p - J0`` with ``J0`` the skeleton's rest pelvis. The object
(``V = s R_o V_c + t``) becomes ``R @ R_o`` and ``R t + p``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError


def rigid(rot: np.ndarray, trans_m: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a rotation (3, 3) and a translation (3,) [m]."""
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, trans_m
    return out


def invert_rigid(mat: np.ndarray) -> np.ndarray:
    """Inverse of a (4, 4) rigid transform."""
    rot, p = mat[:3, :3], mat[:3, 3]
    return rigid(rot.T, -rot.T @ p)


def check_rigid(mat: np.ndarray, name: str = "transform", tol: float = 1e-6) -> np.ndarray:
    """(4, 4) float array with an orthonormal, det +1 rotation block; InputError otherwise."""
    mat = np.asarray(mat, dtype=np.float64)
    if mat.shape != (4, 4) or not np.isfinite(mat).all():
        raise InputError(name, f"expected a finite (4, 4) rigid transform, got shape {mat.shape}")
    rot = mat[:3, :3]
    if np.abs(rot @ rot.T - np.eye(3)).max() > tol or np.linalg.det(rot) < 0:
        raise InputError(name, "the rotation block is not a proper rotation (orthonormal, det +1)")
    if np.abs(mat[3] - [0, 0, 0, 1]).max() > tol:
        raise InputError(name, "the last row must be (0, 0, 0, 1)")
    return mat


def transform_sequence(
    seq: HOISequence, new_from_old: np.ndarray, skeleton: Skeleton | None = None, convention: str | None = None
) -> HOISequence:
    """``seq`` expressed in another frame (a new sequence; the mesh is shared).

    Args:
        seq: the sequence in frame "old".
        new_from_old: (4, 4) rigid transform taking old-frame points into the new frame.
        skeleton: gives the rest pelvis ``J0`` (default: the built-in mean shape).
        convention: the new ``world_convention`` label (default: unchanged).
    Returns:
        The sequence in the new frame, ``world_from_source = new_from_old @ seq.world_from_source``.
    """
    mat = check_rigid(new_from_old, "new_from_old")
    rot, p = mat[:3, :3], mat[:3, 3]
    j0 = (skeleton or Skeleton.mean_shape()).pelvis_rest_m
    pose = np.array(seq.human.pose_aa, dtype=np.float64)
    pose[:, 0] = matrix_to_axis_angle(rot @ axis_angle_to_matrix(pose[:, 0]))
    trans = (np.asarray(seq.human.trans_m) + j0) @ rot.T + p - j0
    out = seq.copy()
    out.human = replace(out.human, pose_aa=pose, trans_m=trans)
    out.obj = replace(out.obj, rot=rot @ np.asarray(seq.obj.rot), trans_m=np.asarray(seq.obj.trans_m) @ rot.T + p)
    out.world_from_source = mat @ np.asarray(seq.world_from_source, dtype=np.float64)
    if convention is not None:
        out.world_convention = convention
    return out
