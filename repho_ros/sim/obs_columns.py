"""Which columns of the policy and critic observations an environment keeps (``observations.py`` layout).

The full observation is the physical state (18 J + 18 columns) and, per goal, the differences
(12 J + 11) then the raw reference (9 J + 9), then the critic's extras. :func:`observed_columns` picks
a subset by block: without the raw goal blocks (``EnvConfig.raw_goal_features=False``) and without some
joints' kinematic or distance features (``EnvConfig.rigid_fingertip_features``).
"""

from __future__ import annotations

import numpy as np

#: Column layout of the physical state and of one goal block: (width per joint, or None for a block of
#: its own width, the block's kind). ``kin``: a joint's kinematics; ``dist``: its encoded d_t.
_STATE_LAYOUT = ((None, 1), (3, "kin"), (6, "kin"), (3, "kin"), (3, "kin"), (None, 15), (3, "dist"), (None, 2))
_GOAL_DIFFERENCE_LAYOUT = ((6, "kin"), (3, "kin"), (None, 9), (3, "dist"), (None, 2))
_GOAL_RAW_LAYOUT = ((6, "kin"), (3, "kin"), (None, 9))


def _layout_columns(layout, start: int, num_joints: int, kept: dict) -> tuple[list, int]:
    """The kept columns of blocks ``layout`` laid out from column ``start``; returns them and the end column."""
    out, o = [], start
    for width, kind in layout:
        if width is None:
            out.append(o + np.arange(kind))
            o += kind
            continue
        joints = kept[kind]
        out.append(o + (np.asarray(joints, np.int64)[:, None] * width + np.arange(width)).ravel())
        o += width * num_joints
    return out, o


def observed_columns(
    num_joints: int,
    num_goals: int,
    num_extra: int = 0,
    raw_goal_features: bool = True,
    kinematic_joints=None,
    distance_joints=None,
) -> np.ndarray:
    """Column indices (D',) int64 of the kept part of an observation with ``num_extra`` trailing critic features.

    ``raw_goal_features=False`` leaves out every goal's raw reference block. ``kinematic_joints`` /
    ``distance_joints``: positions in ``hoi.obs_joints`` whose kinematic features (positions,
    rotations, velocities, their goal differences and raw goals) / encoded d_t and its goal difference
    are kept (None: all J). E.g. J = 2, one goal, joint 1's kinematics left out: the physical state
    keeps 54 - 15 = 39 of 54 columns and the goal 62 - 9 - 9 = 44 of 62.
    """
    everyone = np.arange(num_joints)
    kept = {
        "kin": everyone if kinematic_joints is None else kinematic_joints,
        "dist": everyone if distance_joints is None else distance_joints,
    }
    blocks, o = _layout_columns(_STATE_LAYOUT, 0, num_joints, kept)
    for _ in range(num_goals):
        diff, o = _layout_columns(_GOAL_DIFFERENCE_LAYOUT, o, num_joints, kept)
        raw, o = _layout_columns(_GOAL_RAW_LAYOUT, o, num_joints, kept)
        blocks += diff + (raw if raw_goal_features else [])
    return np.concatenate(blocks + [o + np.arange(num_extra)]).astype(np.int64)


def difference_columns(num_joints: int, num_goals: int, num_extra: int = 0) -> np.ndarray:
    """Column indices (D',) int64 of an observation (with ``num_extra`` trailing critic features) that
    leave out every goal's raw reference block (``EnvConfig.raw_goal_features=False``).

    E.g. J = 1, one goal: physical 36 columns, goal 41 of which 23 are differences, so the kept
    columns are 0..58 (59 of 77), then the extras.
    """
    return observed_columns(num_joints, num_goals, num_extra, raw_goal_features=False)
