"""Vectorised kinematic quantities shared by the reference and the simulated worlds.

Everything is in the world frame. Body velocities are those of the body frame origin (the SMPL
joint), from MuJoCo's com-based spatial velocities ``cvel``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND
from repho_ros.data.rotations import matrix_to_axis_angle, quat_to_matrix, wrap_angle


@dataclass
class BodyState:
    """Per-world (or per-frame) kinematic state, leading dims (N,).

    Attributes:
        body_pos: (N, 52, 3) joint positions [m]. body_rot: (N, 52, 3, 3) world from joint.
        body_linvel: (N, 52, 3) [m/s]. body_angvel: (N, 52, 3) [rad/s].
        obj_pos: (N, 3) template centre [m]. obj_rot: (N, 3, 3).
        obj_linvel: (N, 3) [m/s] of the template centre. obj_angvel: (N, 3) [rad/s].
    """

    body_pos: np.ndarray
    body_rot: np.ndarray
    body_linvel: np.ndarray
    body_angvel: np.ndarray
    obj_pos: np.ndarray
    obj_rot: np.ndarray
    obj_linvel: np.ndarray
    obj_angvel: np.ndarray


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of (..., 3) arrays (faster than np.cross for small batches)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def norm_last(v: np.ndarray) -> np.ndarray:
    """Euclidean norms over the last axis (= np.linalg.norm(v, axis=-1), without its call overhead)."""
    return np.sqrt((v * v).sum(-1))


def state_from_fields(
    hoi, xpos: np.ndarray, xmat: np.ndarray, cvel: np.ndarray, subtree_com: np.ndarray, joints: np.ndarray | None = None
) -> BodyState:
    """Body state from MjData fields stacked over N worlds.

    Args:
        xpos (N, nbody, 3), xmat (N, nbody, 9), cvel (N, nbody, 6) [rot; lin at the tree's com],
        subtree_com (N, nbody, 3).
        joints: SMPL-H joints to return (default all 52), in that order.
    """
    ids = hoi.body_ids if joints is None else hoi.body_ids[np.asarray(joints, np.int64)]
    n, j = xpos.shape[0], len(ids)
    root_h, root_o = int(hoi.body_ids[0]), hoi.obj_body_id
    # one gather per field for the joints and the object (copies: the inputs may be live MjData views)
    sel = np.append(ids, root_o)
    pos, rot, cv = xpos[:, sel], xmat[:, sel].reshape(n, j + 1, 3, 3), cvel[:, sel]
    com = subtree_com[:, [root_h] * j + [root_o]]  # the com each body's cvel refers to
    w = cv[..., 0:3]
    lin = cv[..., 3:6] + cross(w, pos - com)
    return BodyState(pos[:, :j], rot[:, :j], lin[:, :j], w[:, :j], pos[:, j], rot[:, j], lin[:, j], w[:, j])


def state_from_qpos(hoi, qpos: np.ndarray, qvel: np.ndarray) -> BodyState:
    """Body state of T configurations (T, nq) with velocities (T, nv), via MuJoCo kinematics."""
    m = hoi.model
    d = mujoco.MjData(m)
    t = qpos.shape[0]
    xpos = np.empty((t, m.nbody, 3))
    xmat = np.empty((t, m.nbody, 9))
    cvel = np.empty((t, m.nbody, 6))
    com = np.empty((t, m.nbody, 3))
    for i in range(t):
        d.qpos[:] = qpos[i]
        d.qvel[:] = qvel[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        xpos[i], xmat[i], cvel[i], com[i] = d.xpos, d.xmat, d.cvel, d.subtree_com
    return state_from_fields(hoi, xpos, xmat, cvel, com)


def _rot_log_rate(r_a: np.ndarray, r_b: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """World angular velocity (..., 3) taking r_a to r_b over dt: log(r_b r_a^T) / dt."""
    return matrix_to_axis_angle(r_b @ np.swapaxes(r_a, -1, -2)) / dt[..., None]


def finite_difference_qvel(hoi, qpos: np.ndarray, fps: float) -> np.ndarray:
    """qvel (T, nv) by central differences (one-sided at the ends) of qpos (T, nq) at ``fps``.

    Free joints: world linear velocity, body-frame angular velocity (MuJoCo's convention);
    hinge differences are wrapped to (-pi, pi].
    """
    t = qpos.shape[0]
    prev = np.maximum(np.arange(t) - 1, 0)
    nxt = np.minimum(np.arange(t) + 1, t - 1)
    dt = (nxt - prev) / fps
    qvel = np.zeros((t, hoi.nv))
    for qs, vs in ((slice(0, 7), slice(0, 6)), (hoi.obj_qpos, hoi.obj_qvel)):
        p = qpos[:, qs]
        qvel[:, vs.start : vs.start + 3] = (p[nxt, 0:3] - p[prev, 0:3]) / dt[:, None]
        rot = quat_to_matrix(p[:, 3:7])
        w_world = _rot_log_rate(rot[prev], rot[nxt], dt)
        qvel[:, vs.start + 3 : vs.start + 6] = np.einsum("tji,tj->ti", rot, w_world)
    h = qpos[:, hoi.hinge_qpos]
    qvel[:, hoi.hinge_qvel] = wrap_angle(h[nxt] - h[prev]) / dt[:, None]
    return qvel


class SurfaceQuery:
    """Nearest object surface point for query points, via a KD-tree on the template-frame sample.

    Args:
        points_m: (P, 3) surface points in the object frame (scaled).
    """

    def __init__(self, points_m: np.ndarray):
        self.points_m = np.asarray(points_m, np.float64)
        self.tree = cKDTree(self.points_m)

    def vectors(self, query_world: np.ndarray, obj_pos: np.ndarray, obj_rot: np.ndarray) -> np.ndarray:
        """Vectors (N, Q, 3) from each query point (N, Q, 3) to its nearest surface point (world frame)."""
        local = (query_world - obj_pos[:, None, :]) @ obj_rot  # row vectors: R^T (q - t)
        _, idx = self.tree.query(local.reshape(-1, 3))
        near = self.points_m[idx].reshape(local.shape)
        return (near - local) @ np.swapaxes(obj_rot, 1, 2)


def hand_columns(joints: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Positions within ``joints`` of the left-hand and right-hand joints."""
    joints = list(joints)
    return (
        np.array([i for i, j in enumerate(joints) if j in LEFT_HAND], np.int64),
        np.array([i for i, j in enumerate(joints) if j in RIGHT_HAND], np.int64),
    )


def hand_distances(d: np.ndarray, joints: tuple) -> np.ndarray:
    """Closest hand-joint distance to the object per hand: d (..., len(joints), 3) -> (..., 2) [m]."""
    left, right = hand_columns(joints)
    dist = np.linalg.norm(d, axis=-1)
    return np.stack([dist[..., left].min(-1), dist[..., right].min(-1)], -1)


def object_points_world(points_m: np.ndarray, obj_pos: np.ndarray, obj_rot: np.ndarray) -> np.ndarray:
    """Template-frame points (P, 3) posed by (N, 3), (N, 3, 3) -> (N, P, 3)."""
    return points_m @ np.swapaxes(obj_rot, 1, 2) + obj_pos[:, None, :]


def lowest_point_z(points_m: np.ndarray, obj_pos: np.ndarray, obj_rot: np.ndarray) -> np.ndarray:
    """Height (N,) [m] of the lowest of the template-frame points (P, 3) posed by (N, 3), (N, 3, 3)."""
    return object_points_world(points_m, obj_pos, obj_rot)[..., 2].min(-1)
