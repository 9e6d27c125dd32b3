"""Policy observations (paper Sec. 3.3), all in the humanoid's root heading frame.

The heading frame has its origin at the pelvis and is the world frame turned about +Z by the
pelvis's facing direction (SMPL's +Z axis projected on the floor). Rotations are given by the first
two columns of their matrix (6 numbers). With J observed joints (``hoi.obs_joints``):

physical state s^s (18 J + 18):
    pelvis height (1); joint positions relative to the pelvis (3 J); joint rotations (6 J); joint
    linear and angular velocities (3 J + 3 J); object position (3), rotation (6), linear and angular
    velocity (3 + 3); d_t as ``d/|d| exp(-decay |d|)`` (3 J); hand contacts c_t (2).
goal per offset k (21 J + 20):
    joint rotation differences ``R^T R_ref`` (6 J); joint position differences (3 J); object
    rotation difference (6) and position difference (3); encoded d difference (3 J); contact
    difference (2); raw reference joint rotations (6 J), positions (3 J), object rotation (6) and
    position (3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ObsState:
    """Quantities of N worlds (or reference rows) the observation reads (J observed joints).

    body_pos (N, J, 3), body_rot (N, J, 3, 3), obj_pos (N, 3), obj_rot (N, 3, 3), d_enc (N, J, 3)
    world frame, c (N, 2); velocities (N, J, 3) / (N, 3), None for goal rows.
    """

    body_pos: np.ndarray
    body_rot: np.ndarray
    obj_pos: np.ndarray
    obj_rot: np.ndarray
    d_enc: np.ndarray
    c: np.ndarray
    body_linvel: np.ndarray | None = None
    body_angvel: np.ndarray | None = None
    obj_linvel: np.ndarray | None = None
    obj_angvel: np.ndarray | None = None


def encode_d(d: np.ndarray, decay: float) -> np.ndarray:
    """``d / |d| * exp(-decay |d|)`` for vectors (..., 3) [m] (zero vectors stay zero)."""
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return d * (np.exp(-decay * n) / np.maximum(n, 1e-9))


def heading_inverse(root_rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking world vectors into the heading frame of pelvis rotations (N, 3, 3)."""
    fx, fy = root_rot[:, 0, 2], root_rot[:, 1, 2]
    norm = np.maximum(np.hypot(fx, fy), 1e-9)
    c, s = fx / norm, fy / norm
    out = np.zeros((root_rot.shape[0], 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, s, -s, c, 1.0
    return out


def rot6(rot: np.ndarray) -> np.ndarray:
    """First two columns of rotation matrices (..., 3, 3) -> (..., 6)."""
    return rot[..., :, :2].reshape(rot.shape[:-2] + (6,))


def physical_size(num_joints: int) -> int:
    return 18 * num_joints + 18


def goal_size(num_joints: int) -> int:
    return 21 * num_joints + 20


def observation(sim: ObsState, goals: list[ObsState]) -> np.ndarray:
    """Observation vectors (N, physical_size + len(goals) * goal_size), float64.

    All world-frame vectors and rotations are stacked and turned into the heading frame by one
    batched matrix product each (this runs every control step for every world).
    """
    n, j = sim.body_pos.shape[:2]
    ng = len(goals)
    hinv = heading_inverse(sim.body_rot[:, 0])
    root = sim.body_pos[:, 0:1]
    # vectors: sim joints rel, sim obj rel, lin, ang, obj lin, obj ang, d_enc, then per goal: joints rel, obj rel, d_enc
    vecs = [sim.body_pos - root, sim.obj_pos[:, None] - root, sim.body_linvel, sim.body_angvel,
            sim.obj_linvel[:, None], sim.obj_angvel[:, None], sim.d_enc]
    rots = [sim.body_rot, sim.obj_rot[:, None]]
    for g in goals:
        vecs += [g.body_pos - root, g.obj_pos[:, None] - root, g.d_enc]
        rots += [g.body_rot, g.obj_rot[:, None]]
    v = np.concatenate(vecs, axis=1) @ np.swapaxes(hinv, 1, 2)  # (N, K, 3) in the heading frame
    r = np.concatenate(rots, axis=1)[..., :, :2]  # (N, M, 3, 2)
    m = r.shape[1]
    r = (hinv @ np.swapaxes(r, 1, 2).reshape(n, 3, 2 * m)).reshape(n, 3, m, 2)
    r6 = np.swapaxes(r, 1, 2).reshape(n, m, 6)
    o = 0
    p_rel, o = v[:, o:o + j], o + j
    obj_rel, o = v[:, o], o + 1
    lin, ang, o = v[:, o:o + j], v[:, o + j:o + 2 * j], o + 2 * j
    obj_lin, obj_ang, o = v[:, o], v[:, o + 1], o + 2
    d_enc, o = v[:, o:o + j], o + j
    flat = [sim.body_pos[:, 0, 2:3], p_rel.reshape(n, -1), r6[:, :j].reshape(n, -1), lin.reshape(n, -1),
            ang.reshape(n, -1), obj_rel, r6[:, j], obj_lin, obj_ang, d_enc.reshape(n, -1), sim.c]
    # rotation differences R^T R_ref (first two columns) of every goal in one product
    both = np.concatenate([sim.body_rot, sim.obj_rot[:, None]], axis=1)
    goal_cols = np.concatenate([np.concatenate([g.body_rot, g.obj_rot[:, None]], axis=1)[..., :, :2] for g in goals],
                               axis=-1) if goals else None
    diff = np.swapaxes(both, -1, -2) @ goal_cols if goals else None  # (N, J + 1, 3, 2 * ng)
    for k, g in enumerate(goals):
        gp, o = v[:, o:o + j], o + j
        go, o = v[:, o], o + 1
        gd, o = v[:, o:o + j], o + j
        gr6 = r6[:, (j + 1) * (k + 1):(j + 1) * (k + 2)]
        drot = diff[:, :j, :, 2 * k:2 * k + 2]
        dobj = diff[:, j, :, 2 * k:2 * k + 2]
        flat += [drot.reshape(n, -1), (gp - p_rel).reshape(n, -1), dobj.reshape(n, -1), go - obj_rel,
                 (gd - d_enc).reshape(n, -1), g.c - sim.c, gr6[:, :j].reshape(n, -1), gp.reshape(n, -1),
                 gr6[:, j], go]
    assert o == v.shape[1] and ng * (j + 1) + j + 1 == m
    return np.concatenate(flat, axis=1)
