"""Batched analytic inverse kinematics on the built-in skeleton (numpy).

A limb (hip-knee-ankle or shoulder-elbow-wrist) is solved as a two-bone chain: the law of cosines
gives the middle joint in the plane spanned by the root-to-target line and a pole direction, then
each bone's global rotation maps its rest direction and rest hinge axis onto the solved ones. The
end effector's orientation is set directly; for the arm the twist about the forearm goes into the
elbow so the wrist keeps only a swing. Everything is batched over leading dimensions (frames).
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import matrix_to_quat, quat_to_matrix


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def orthonormal_frame(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Frames (..., 3, 3) with columns [d, n_perp, d x n_perp] from direction and normal (..., 3)."""
    d = _unit(direction)
    n = _unit(normal - np.sum(normal * d, axis=-1, keepdims=True) * d)
    return np.stack([d, n, np.cross(d, n)], axis=-1)


def align_bone(
    dir_rest: np.ndarray, hinge_rest: np.ndarray, dir_world: np.ndarray, hinge_world: np.ndarray
) -> np.ndarray:
    """Global rotation (..., 3, 3) taking a bone's rest direction and hinge axis onto world ones."""
    rest = orthonormal_frame(
        np.broadcast_to(dir_rest, np.shape(dir_world)), np.broadcast_to(hinge_rest, np.shape(dir_world))
    )
    return orthonormal_frame(dir_world, hinge_world) @ np.swapaxes(rest, -1, -2)


def two_bone_middle(
    root: np.ndarray, target: np.ndarray, pole: np.ndarray, len_a: float, len_b: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Middle joint of a two-bone chain.

    Args:
        root, target: (..., 3) chain root and wanted end position [m].
        pole: (..., 3) direction the middle joint should bend towards (need not be unit or orthogonal).
        len_a, len_b: bone lengths [m].
    Returns:
        middle (..., 3) and reached end (..., 3) positions [m], and the reach error (...) [m]
        (non-zero only where the target is closer than |a - b| or farther than a + b).
    """
    delta = target - root
    dist = np.linalg.norm(delta, axis=-1)
    lo, hi = abs(len_a - len_b) + 1e-4, (len_a + len_b) * (1.0 - 1e-4)
    d = np.clip(dist, lo, hi)
    u = _unit(delta)
    v = _unit(pole - np.sum(pole * u, axis=-1, keepdims=True) * u)
    cos_a = np.clip((len_a**2 + d**2 - len_b**2) / (2 * len_a * d), -1.0, 1.0)
    alpha = np.arccos(cos_a)[..., None]
    middle = root + len_a * (np.cos(alpha) * u + np.sin(alpha) * v)
    end = root + d[..., None] * u
    return middle, end, np.abs(dist - d)


def solve_limb(
    root_pos: np.ndarray,
    target_pos: np.ndarray,
    pole: np.ndarray,
    off_mid: np.ndarray,
    off_end: np.ndarray,
    hinge_local: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Global rotations of the two bones of a limb.

    Args:
        root_pos, target_pos, pole: (..., 3) root joint, wanted end joint [m], bend direction.
        off_mid: (3,) rest offset of the middle joint in the root joint's frame [m].
        off_end: (3,) rest offset of the end joint in the middle joint's frame [m].
        hinge_local: (3,) the limb's bend axis in the rest frame, oriented as cross(upper, lower)
            for a bent limb.
    Returns:
        global rotations of the upper (root) and lower (middle) bones (..., 3, 3) and the reach
        error (...) [m].
    """
    len_a, len_b = float(np.linalg.norm(off_mid)), float(np.linalg.norm(off_end))
    middle, end, err = two_bone_middle(root_pos, target_pos, pole, len_a, len_b)
    upper_dir, lower_dir = _unit(middle - root_pos), _unit(end - middle)
    u = _unit(target_pos - root_pos)
    v = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    hinge_world = _unit(np.cross(v, u))
    g_upper = align_bone(off_mid / len_a, hinge_local, upper_dir, hinge_world)
    g_lower = align_bone(off_end / len_b, hinge_local, lower_dir, hinge_world)
    return g_upper, g_lower, err


def twist_about(rel_rot: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Twist part (..., 3, 3) of rotations (..., 3, 3) about a unit ``axis`` (3,) (swing-twist split)."""
    q = matrix_to_quat(rel_rot)
    proj = np.sum(q[..., 1:] * axis, axis=-1, keepdims=True) * axis
    tw = np.concatenate([q[..., :1], proj], axis=-1)
    norm = np.linalg.norm(tw, axis=-1, keepdims=True)
    tw = np.where(norm > 1e-9, tw / np.maximum(norm, 1e-12), np.array([1.0, 0.0, 0.0, 0.0]))
    return quat_to_matrix(tw)


def local_from_global(parent_global: np.ndarray, child_global: np.ndarray) -> np.ndarray:
    """Parent-relative rotation (..., 3, 3) = parent^T @ child."""
    return np.swapaxes(parent_global, -1, -2) @ child_global
