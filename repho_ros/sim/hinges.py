"""Three hinges per SMPL-H joint: the exact map between joint rotations and hinge angles.

Each non-root joint of the humanoid has three hinges about its body frame's axes, applied in a fixed
per-joint order ``(i, j, k)`` (MuJoCo composes the hinges of one body intrinsically, so the joint's
local rotation is ``R = R_i(q0) @ R_j(q1) @ R_k(q2)``). Converting a rotation back is a Tait-Bryan
decomposition: the middle angle lies in [-pi/2, pi/2], the outer ones in (-pi, pi]. The round trip
``angles -> matrix -> angles`` is exact (to float precision) for angles in those ranges away from
the middle angle's gimbal lock at +-pi/2.

The order puts each joint's smallest usual motion in the middle: legs, spine, neck and head use
``x z y`` (flexion about x first, lateral bend about z in the middle, twist about y last); arms,
wrists and fingers (which point along +-x in the rest pose) use ``z x y`` (twist about the bone axis
x in the middle).
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle

_AXES = {"x": 0, "y": 1, "z": 2}
LEG_TORSO_ORDER = "xzy"
ARM_HAND_ORDER = "zxy"
#: Joints (1..51) whose hinges use :data:`ARM_HAND_ORDER`; the others use :data:`LEG_TORSO_ORDER`.
ARM_HAND_JOINTS = frozenset((13, 14, 16, 17, 18, 19, 20, 21) + tuple(range(22, 52)))


def joint_order(joint: int) -> str:
    """Hinge axis order (e.g. ``"xzy"``) of SMPL-H joint ``joint`` (1..51)."""
    return ARM_HAND_ORDER if joint in ARM_HAND_JOINTS else LEG_TORSO_ORDER


def _parity(order: str) -> float:
    i, j, _ = (_AXES[c] for c in order)
    return 1.0 if (j - i) % 3 == 1 else -1.0


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    a, b = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., a, a], out[..., b, b] = c, c
    out[..., a, b], out[..., b, a] = -s, s
    return out


def angles_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Hinge angles (..., 3) [rad] in ``order`` -> rotation matrices (..., 3, 3)."""
    angles = np.asarray(angles, dtype=np.float64)
    i, j, k = (_AXES[c] for c in order)
    return _elementary(i, angles[..., 0]) @ _elementary(j, angles[..., 1]) @ _elementary(k, angles[..., 2])


def matrix_to_angles(rot: np.ndarray, order: str) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> hinge angles (..., 3) [rad] in ``order`` (middle in [-pi/2, pi/2])."""
    r = np.asarray(rot, dtype=np.float64)
    i, j, k = (_AXES[c] for c in order)
    s = _parity(order)
    mid = np.arcsin(np.clip(s * r[..., i, k], -1.0, 1.0))
    first = np.arctan2(-s * r[..., j, k], r[..., k, k])
    last = np.arctan2(-s * r[..., i, j], r[..., i, i])
    return np.stack([first, mid, last], axis=-1)


def exp_map(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of exponential-map vectors (..., 3) [rad] (Rodrigues, written out)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    th2 = x * x + y * y + z * z
    small = th2 < 1e-12
    th = np.sqrt(np.where(small, 1.0, th2))
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(th) / th)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / (th * th))
    out = np.empty(v.shape[:-1] + (3, 3))
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    out[..., 0, 0] = 1.0 - b * (y * y + z * z)
    out[..., 1, 1] = 1.0 - b * (x * x + z * z)
    out[..., 2, 2] = 1.0 - b * (x * x + y * y)
    out[..., 0, 1], out[..., 1, 0] = bxy - a * z, bxy + a * z
    out[..., 0, 2], out[..., 2, 0] = bxz + a * y, bxz - a * y
    out[..., 1, 2], out[..., 2, 1] = byz - a * x, byz + a * x
    return out


class HingeMap:
    """Axis-angle <-> hinge-angle conversion for a list of SMPL-H joints (vectorised per order).

    Args:
        joints: the joints (1..51) that have hinges, in qpos order.
    """

    def __init__(self, joints: tuple[int, ...]):
        self.joints = tuple(int(j) for j in joints)
        orders = [joint_order(j) for j in self.joints]
        self.groups = {
            o: np.array([n for n, oo in enumerate(orders) if oo == o], np.int64) for o in sorted(set(orders))
        }

    def axes(self) -> list[tuple[int, np.ndarray]]:
        """``(joint, (3, 3) unit axes in hinge order)`` for building the model."""
        out = []
        for j in self.joints:
            out.append((j, np.eye(3)[[_AXES[c] for c in joint_order(j)]]))
        return out

    def matrices_to_hinges(self, local_rot: np.ndarray) -> np.ndarray:
        """Local rotations (..., len(joints), 3, 3) -> hinge angles (..., 3 * len(joints))."""
        out = np.empty(local_rot.shape[:-2] + (3,))
        for order, idx in self.groups.items():
            out[..., idx, :] = matrix_to_angles(local_rot[..., idx, :, :], order)
        return out.reshape(out.shape[:-2] + (-1,))

    def hinges_to_matrices(self, hinges: np.ndarray) -> np.ndarray:
        """Hinge angles (..., 3 * len(joints)) -> local rotations (..., len(joints), 3, 3)."""
        h = np.asarray(hinges, dtype=np.float64)
        h = h.reshape(h.shape[:-1] + (len(self.joints), 3))
        out = np.empty(h.shape[:-1] + (3, 3))
        for order, idx in self.groups.items():
            out[..., idx, :, :] = angles_to_matrix(h[..., idx, :], order)
        return out

    def aa_to_hinges(self, pose_aa: np.ndarray) -> np.ndarray:
        """Axis-angle (..., len(joints), 3) -> hinge angles (..., 3 * len(joints))."""
        return self.matrices_to_hinges(axis_angle_to_matrix(pose_aa))

    def hinges_to_aa(self, hinges: np.ndarray) -> np.ndarray:
        """Hinge angles (..., 3 * len(joints)) -> axis-angle (..., len(joints), 3), angle in [0, pi]."""
        return matrix_to_axis_angle(self.hinges_to_matrices(hinges))
