"""The SMPL-H kinematic tree with a built-in mean-shape skeleton, and forward kinematics.

The skeleton lives in SMPL's canonical frame: Y up, the body facing +Z, its left side at +X
(so a person standing upright in the Z-up world has a global orientation of +90 deg about X).
Joint rotations are SMPL-H axis-angle parameters, parent-relative. The built-in offsets are
the SMPL mean shape (body, from the public skeleton table, mirrored so both sides match) and a
plausible MANO-like hand; no licensed model file is needed. Betas are carried through but do not
change the built-in skeleton (see ``smplh_model.py`` for real model files).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repho_ros.data.rotations import axis_angle_to_matrix

NUM_JOINTS = 52
NUM_BODY_JOINTS = 22  # pelvis + 21 body joints (no fingers)

JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
) + tuple(
    f"{side}_{finger}{i}"
    for side in ("left", "right")
    for finger in ("index", "middle", "pinky", "ring", "thumb")
    for i in (1, 2, 3)
)

PARENTS: np.ndarray = np.array(
    [
        -1,
        0,
        0,
        0,
        1,
        2,
        3,
        4,
        5,
        6,
        7,
        8,
        9,
        9,
        9,
        12,
        13,
        14,
        16,
        17,
        18,
        19,
        20,
        22,
        23,
        20,
        25,
        26,
        20,
        28,
        29,
        20,
        31,
        32,
        20,
        34,
        35,
        21,
        37,
        38,
        21,
        40,
        41,
        21,
        43,
        44,
        21,
        46,
        47,
        21,
        49,
        50,
    ],
    dtype=np.int64,
)

LEFT_HAND_JOINTS = tuple(range(22, 37))
RIGHT_HAND_JOINTS = tuple(range(37, 52))
#: Joints that make up each hand (wrist + fingers), used for hand contact.
LEFT_HAND = (20,) + LEFT_HAND_JOINTS
RIGHT_HAND = (21,) + RIGHT_HAND_JOINTS
#: The 21 non-finger, non-root bodies InterMimic calls key bodies, plus the pelvis.
KEY_BODIES = tuple(range(NUM_BODY_JOINTS))

# Left-side body offsets (parent-relative, metres) from the SMPL mean-shape table.
_LEFT_BODY = {
    1: (0.0586, -0.0823, -0.0177),
    4: (0.0435, -0.3865, 0.0080),
    7: (-0.0148, -0.4269, -0.0374),
    10: (0.0410, -0.0603, 0.1220),
    13: (0.0717, 0.1140, -0.0189),
    16: (0.1229, 0.0452, -0.0190),
    18: (0.2553, -0.0156, -0.0229),
    20: (0.2657, 0.0127, -0.0073),
}
_MIRROR = {1: 2, 4: 5, 7: 8, 10: 11, 13: 14, 16: 17, 18: 19, 20: 21}
_CENTRE = {
    3: (0.0044, 0.1244, -0.0384),
    6: (0.0045, 0.1380, 0.0268),
    9: (-0.0023, 0.0560, 0.0029),
    12: (-0.0134, 0.2116, -0.0335),
    15: (0.0101, 0.0889, 0.0504),
}
# Left-hand offsets (the left arm points along +X in the rest pose, palm facing -Y).
_LEFT_HAND = {
    "index": [(0.095, 0.004, 0.026), (0.034, -0.002, 0.0), (0.024, -0.002, 0.0)],
    "middle": [(0.098, 0.004, 0.004), (0.036, -0.002, 0.0), (0.027, -0.002, 0.0)],
    "pinky": [(0.080, -0.002, -0.038), (0.022, -0.002, 0.0), (0.018, -0.002, 0.0)],
    "ring": [(0.092, 0.002, -0.018), (0.032, -0.002, 0.0), (0.025, -0.002, 0.0)],
    "thumb": [(0.030, -0.012, 0.026), (0.030, -0.006, 0.020), (0.026, -0.004, 0.014)],
}
#: Rest-pose pelvis position in the canonical frame (SMPL's J_0 for the mean shape).
PELVIS_REST_M = np.array([-0.0018, -0.2233, 0.0282])


def _mean_offsets() -> np.ndarray:
    off = np.zeros((NUM_JOINTS, 3))
    for j, v in _LEFT_BODY.items():
        off[j] = v
        off[_MIRROR[j]] = (-v[0], v[1], v[2])
    for j, v in _CENTRE.items():
        off[j] = v
    for side, base in (("left", 22), ("right", 37)):
        sign = 1.0 if side == "left" else -1.0
        for f, finger in enumerate(("index", "middle", "pinky", "ring", "thumb")):
            for i, v in enumerate(_LEFT_HAND[finger]):
                off[base + 3 * f + i] = (sign * v[0], v[1], v[2])
    return off


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree with fixed bone offsets.

    Attributes:
        offsets_m: (52, 3) joint position relative to its parent in the rest pose, canonical frame.
        pelvis_rest_m: (3,) pelvis position at zero pose and zero translation.
        parents: (52,) parent index, -1 for the root.
    """

    offsets_m: np.ndarray
    pelvis_rest_m: np.ndarray
    parents: np.ndarray = field(default_factory=PARENTS.copy)

    @staticmethod
    def mean_shape() -> Skeleton:
        """The built-in SMPL-H mean-shape skeleton."""
        return Skeleton(_mean_offsets(), PELVIS_REST_M.copy())

    def rest_joints(self) -> np.ndarray:
        """(52, 3) joint positions in the rest pose, pelvis at ``pelvis_rest_m``."""
        pos = np.zeros((NUM_JOINTS, 3))
        pos[0] = self.pelvis_rest_m
        for j in range(1, NUM_JOINTS):
            pos[j] = pos[self.parents[j]] + self.offsets_m[j]
        return pos

    def forward_kinematics(self, pose_aa: np.ndarray, trans_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Global joint positions and rotations.

        Args:
            pose_aa: (..., 52, 3) SMPL-H axis-angle (global orient first).
            trans_m: (..., 3) SMPL translation; the pelvis sits at ``trans_m + pelvis_rest_m``.
        Returns:
            positions (..., 52, 3) in metres and rotations (..., 52, 3, 3), world from joint.
        """
        local = axis_angle_to_matrix(pose_aa)
        return self.forward_kinematics_mat(local, trans_m)

    def forward_kinematics_mat(self, local_rot: np.ndarray, trans_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Like :meth:`forward_kinematics` with local rotation matrices (..., 52, 3, 3)."""
        batch = local_rot.shape[:-3]
        glob = np.empty(batch + (NUM_JOINTS, 3, 3))
        pos = np.empty(batch + (NUM_JOINTS, 3))
        glob[..., 0, :, :] = local_rot[..., 0, :, :]
        pos[..., 0, :] = np.asarray(trans_m) + self.pelvis_rest_m
        for j in range(1, NUM_JOINTS):
            p = self.parents[j]
            glob[..., j, :, :] = glob[..., p, :, :] @ local_rot[..., j, :, :]
            pos[..., j, :] = pos[..., p, :] + np.einsum("...ij,j->...i", glob[..., p, :, :], self.offsets_m[j])
        return pos, glob

    def children(self, j: int) -> list[int]:
        """Indices of the direct children of joint ``j``."""
        return [int(c) for c in np.nonzero(self.parents == j)[0]]


#: +90 deg about X: takes the canonical (Y-up, facing +Z) frame to the Z-up world, facing -Y.
CANONICAL_TO_ZUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
