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
    n = np.sqrt((d * d).sum(-1, keepdims=True))  # = np.linalg.norm, without its call overhead
    return d * (np.exp(-decay * n) / np.maximum(n, 1e-9))


def heading_cos_sin(root_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin (N,) of the heading of pelvis rotations (N, 3, 3) (``heading_inverse`` is [[c, s, 0], [-s, c, 0], [0, 0, 1]])."""
    fx, fy = root_rot[:, 0, 2], root_rot[:, 1, 2]
    norm = np.maximum(np.hypot(fx, fy), 1e-9)
    return fx / norm, fy / norm


def heading_inverse(root_rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking world vectors into the heading frame of pelvis rotations (N, 3, 3)."""
    c, s = heading_cos_sin(root_rot)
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


def _put(out: np.ndarray, o: int, x: np.ndarray) -> int:
    """Write x (N, ...) flattened into columns ``o:`` of out (N, D); returns the next column."""
    size = int(np.prod(x.shape[1:]))
    out[:, o:o + size].reshape(x.shape)[...] = x
    return o + size


def _sub(out: np.ndarray, o: int, a: np.ndarray, b: np.ndarray) -> int:
    """Write ``a - b`` (N, ...) flattened into columns ``o:`` of out (N, D); returns the next column."""
    size = int(np.prod(a.shape[1:]))
    np.subtract(a, b, out=out[:, o:o + size].reshape(a.shape))
    return o + size


def observation(sim: ObsState, goals: list[ObsState], out: np.ndarray | None = None) -> np.ndarray:
    """Observation vectors (N, physical_size + len(goals) * goal_size).

    Goal rotations may be given as their first two columns (N, J, 3, 2) / (N, 3, 2): that is all the
    observation reads of them. ``out``: an optional (N, >= size) array (float64 or float32) whose
    first ``size`` columns receive the observation (computed in float64, cast on assignment); it is
    returned, else a new float64 array. All world-frame vectors, and all rotation columns, are
    turned into the heading frame by one batched matrix product each (this runs every control step
    for every world), laid out so that every output block is one contiguous copy.
    """
    n, j = sim.body_pos.shape[:2]
    ng = len(goals)
    if out is None:
        out = np.empty((n, physical_size(j) + ng * goal_size(j)))
    hinv = heading_inverse(sim.body_rot[:, 0])
    root = sim.body_pos[:, 0:1]
    # world vectors (N, K, 3): sim joints rel, obj rel, lin, ang, obj lin, obj ang, d_enc; per goal:
    # joints rel, obj rel, d_enc
    sd = 3 * j + 3  # where the sim d_enc starts
    v = np.empty((n, 4 * j + 3 + ng * (2 * j + 1), 3))
    np.subtract(sim.body_pos, root, out=v[:, :j])
    np.subtract(sim.obj_pos, root[:, 0], out=v[:, j])
    v[:, j + 1:2 * j + 1] = sim.body_linvel
    v[:, 2 * j + 1:sd - 2] = sim.body_angvel
    v[:, sd - 2] = sim.obj_linvel
    v[:, sd - 1] = sim.obj_angvel
    v[:, sd:sd + j] = sim.d_enc
    for k, g in enumerate(goals):
        o = sd + j + k * (2 * j + 1)
        np.subtract(g.body_pos, root, out=v[:, o:o + j])
        np.subtract(g.obj_pos, root[:, 0], out=v[:, o + j])
        v[:, o + j + 1:o + 2 * j + 1] = g.d_enc
    hv = v @ np.swapaxes(hinv, 1, 2)  # (N, K, 3) in the heading frame
    # rotation columns (N, 1 + ng, J + 1, 3, 2): sim then goals; joints then the object
    cols = np.empty((n, ng + 1, j + 1, 3, 2))
    cols[:, 0, :j] = sim.body_rot[..., :2]
    cols[:, 0, j] = sim.obj_rot[..., :2]
    for k, g in enumerate(goals):
        cols[:, k + 1, :j] = g.body_rot[..., :2]
        cols[:, k + 1, j] = g.obj_rot[..., :2]
    hcols = hinv[:, None, None] @ cols  # heading frame
    if ng:  # rotation differences R^T R_ref (first two columns), heading-free
        rot_t = np.swapaxes(np.concatenate([sim.body_rot, sim.obj_rot[:, None]], axis=1), -1, -2)
        diff = rot_t[:, None] @ cols[:, 1:]  # (N, ng, J + 1, 3, 2)
    out[:, 0] = sim.body_pos[:, 0, 2]
    o = _put(out, 1, hv[:, :j])
    o = _put(out, o, hcols[:, 0, :j])
    o = _put(out, o, hv[:, j + 1:sd - 2])  # linear and angular velocities
    o = _put(out, o, hv[:, j])
    o = _put(out, o, hcols[:, 0, j])
    o = _put(out, o, hv[:, sd - 2:sd + j])  # object velocities, d_enc
    o = _put(out, o, sim.c)
    for k, g in enumerate(goals):
        gv = sd + j + k * (2 * j + 1)
        o = _put(out, o, diff[:, k, :j])
        o = _sub(out, o, hv[:, gv:gv + j], hv[:, :j])
        o = _put(out, o, diff[:, k, j])
        o = _sub(out, o, hv[:, gv + j], hv[:, j])
        o = _sub(out, o, hv[:, gv + j + 1:gv + 2 * j + 1], hv[:, sd:sd + j])
        o = _sub(out, o, g.c, sim.c)
        o = _put(out, o, hcols[:, k + 1, :j])
        o = _put(out, o, hv[:, gv:gv + j])
        o = _put(out, o, hcols[:, k + 1, j])
        o = _put(out, o, hv[:, gv + j])
    assert o == physical_size(j) + ng * goal_size(j)
    return out
