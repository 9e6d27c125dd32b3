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

With ``EnvConfig.raw_goal_features=False`` the raw reference part of every goal is left out
(``obs_columns.py``): it equals the physical state plus the differences, so it adds input width, not
information. ``EnvConfig.rigid_fingertip_features`` leaves out the kinematic features (or all
features) of fingertips that the ``body`` preset welds to the hand: their state follows from the wrist's.

:func:`observation` is the plain-numpy version; :func:`observation_kernel` (compiled) computes the
same numbers world by world, reading the goals straight from the reference tables (``tables.py``)
and writing clipped float32; :func:`compiled_observations` is its one caller. The critic also sees
:data:`NUM_CRITIC_EXTRA` privileged features (:func:`critic_extras`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

#: Privileged critic features appended to the policy observation (see :func:`critic_extras`).
NUM_CRITIC_EXTRA = 6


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


class ObsParams(NamedTuple):
    """Observation settings: d_encoding_decay [1/m] (:func:`encode_d`); clip: every value is clipped to
    +- clip (NaN -> 0)."""

    d_encoding_decay: float
    clip: float


def critic_extras(sensed, episode_steps: np.ndarray, max_episode_steps: int, rows: np.ndarray, num_rows: int):
    """The critic's privileged features (N, NUM_CRITIC_EXTRA) float64 of N worlds: hand-object force
    norms (2) and their sum with the rest of the body (1) [N] / 100, object on the floor (1), the
    elapsed fraction of the episode (1) and the fraction of the reference left (1).

    sensed: a :class:`~repho_ros.sim.sensing.Sensed`; episode_steps (N,) int; rows (N,) reference rows
    of the ``num_rows`` (T).
    """
    extra = np.empty((rows.shape[0], NUM_CRITIC_EXTRA))
    extra[:, 0:2] = sensed.hand_force_n / 100.0
    extra[:, 2] = sensed.force_sum_n / 100.0
    extra[:, 3] = sensed.obj_on_floor
    extra[:, 4] = episode_steps / max(max_episode_steps, 1)
    extra[:, 5] = (num_rows - 1 - rows) / max(num_rows - 1, 1)
    return extra


def compiled_observations(
    params: ObsParams, goals: ObsState, sensed, goal_rows: np.ndarray, extra: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Clipped policy (N, D) and critic (N, D + E) observations, float32, of sensed worlds (a
    :class:`~repho_ros.sim.sensing.Sensed`, raw d) against the goal tables at goal_rows (G, N), with
    the critic's extra features (N, E) (compiled)."""
    s, n, j = sensed, goal_rows.shape[1], sensed.body_pos.shape[1]
    dim = physical_size(j) + goal_rows.shape[0] * goal_size(j)
    critic = np.empty((n, dim + extra.shape[1]), np.float32)  # policy observation, then the extras
    policy = np.empty((n, dim), np.float32)
    observation_kernel(
        s.body_pos,
        s.body_rot,
        s.obj_pos,
        s.obj_rot,
        s.d,
        s.c,
        s.body_linvel,
        s.body_angvel,
        s.obj_linvel,
        s.obj_angvel,
        float(params.d_encoding_decay),
        goals.body_pos,
        goals.body_rot,
        goals.obj_pos,
        goals.obj_rot,
        goals.d_enc,
        goals.c,
        goal_rows,
        extra,
        float(params.clip),
        critic,
        policy,
    )
    return policy, critic


def heading_cos_sin(root_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin (N,) of the heading of pelvis rotations (N, 3, 3).

    ``heading_inverse`` is [[c, s, 0], [-s, c, 0], [0, 0, 1]].
    """
    fx, fy = root_rot[:, 0, 2], root_rot[:, 1, 2]
    norm = np.maximum(np.hypot(fx, fy), 1e-9)
    return fx / norm, fy / norm


def heading_inverse(root_rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations taking world vectors into the heading frame of pelvis rotations (N, 3, 3)."""
    c, s = heading_cos_sin(root_rot)
    out = np.zeros((root_rot.shape[0], 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, s, -s, c, 1.0
    return out


def physical_size(num_joints: int) -> int:
    return 18 * num_joints + 18


def goal_difference_size(num_joints: int) -> int:
    """The leading part of a goal block that holds differences (12 J + 11); the raw reference follows."""
    return 12 * num_joints + 11


def goal_size(num_joints: int) -> int:
    """A goal block (21 J + 20): the differences, then the raw reference (9 J + 9)."""
    return goal_difference_size(num_joints) + 9 * num_joints + 9


def _put(out: np.ndarray, o: int, x: np.ndarray) -> int:
    """Write x (N, ...) flattened into columns ``o:`` of out (N, D); returns the next column."""
    size = int(np.prod(x.shape[1:]))
    out[:, o : o + size].reshape(x.shape)[...] = x
    return o + size


def _sub(out: np.ndarray, o: int, a: np.ndarray, b: np.ndarray) -> int:
    """Write ``a - b`` (N, ...) flattened into columns ``o:`` of out (N, D); returns the next column."""
    size = int(np.prod(a.shape[1:]))
    np.subtract(a, b, out=out[:, o : o + size].reshape(a.shape))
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
    v[:, j + 1 : 2 * j + 1] = sim.body_linvel
    v[:, 2 * j + 1 : sd - 2] = sim.body_angvel
    v[:, sd - 2] = sim.obj_linvel
    v[:, sd - 1] = sim.obj_angvel
    v[:, sd : sd + j] = sim.d_enc
    for k, g in enumerate(goals):
        o = sd + j + k * (2 * j + 1)
        np.subtract(g.body_pos, root, out=v[:, o : o + j])
        np.subtract(g.obj_pos, root[:, 0], out=v[:, o + j])
        v[:, o + j + 1 : o + 2 * j + 1] = g.d_enc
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
    o = _put(out, o, hv[:, j + 1 : sd - 2])  # linear and angular velocities
    o = _put(out, o, hv[:, j])
    o = _put(out, o, hcols[:, 0, j])
    o = _put(out, o, hv[:, sd - 2 : sd + j])  # object velocities, d_enc
    o = _put(out, o, sim.c)
    for k, g in enumerate(goals):
        gv = sd + j + k * (2 * j + 1)
        o = _put(out, o, diff[:, k, :j])
        o = _sub(out, o, hv[:, gv : gv + j], hv[:, :j])
        o = _put(out, o, diff[:, k, j])
        o = _sub(out, o, hv[:, gv + j], hv[:, j])
        o = _sub(out, o, hv[:, gv + j + 1 : gv + 2 * j + 1], hv[:, sd : sd + j])
        o = _sub(out, o, g.c, sim.c)
        o = _put(out, o, hcols[:, k + 1, :j])
        o = _put(out, o, hv[:, gv : gv + j])
        o = _put(out, o, hcols[:, k + 1, j])
        o = _put(out, o, hv[:, gv + j])
    assert o == physical_size(j) + ng * goal_size(j)
    return out


@njit(cache=True, inline="always")
def _w(row, k, v):
    """row[k] = v; returns k + 1."""
    row[k] = v
    return k + 1


@njit(cache=True, inline="always")
def _wvec(row, k, v):
    """row[k:k + v.size] = v; returns the next column."""
    for a in range(v.size):
        row[k + a] = v[a]
    return k + v.size


@njit(cache=True, inline="always")
def _heading(hc, hs, x, y, z, out):
    """out (3,) = heading_inverse @ (x, y, z) (the products in numpy's matmul order)."""
    out[0] = hc * x + hs * y + 0.0 * z
    out[1] = -hs * x + hc * y + 0.0 * z
    out[2] = 0.0 * x + 0.0 * y + 1.0 * z


@njit(cache=True, inline="always")
def _heading_cols(hc, hs, rot, out):
    """out (6,) = first two columns of heading_inverse @ rot (rot (3, >= 2)), row-major (3, 2)."""
    for c in range(2):
        x, y, z = rot[0, c], rot[1, c], rot[2, c]
        out[c] = hc * x + hs * y + 0.0 * z
        out[2 + c] = -hs * x + hc * y + 0.0 * z
        out[4 + c] = 0.0 * x + 0.0 * y + 1.0 * z


@njit(cache=True, inline="always")
def _rot_diff(rot, rot_ref2, out):
    """out (6,) = R^T R_ref for rot (3, 3) and the first two columns of R_ref (3, 2), row-major (3, 2)."""
    for r in range(3):
        for c in range(2):
            out[2 * r + c] = rot[0, r] * rot_ref2[0, c] + rot[1, r] * rot_ref2[1, c] + rot[2, r] * rot_ref2[2, c]


@njit(cache=True)
def observation_kernel(
    body_pos,
    body_rot,
    obj_pos,
    obj_rot,
    d,
    c,
    body_linvel,
    body_angvel,
    obj_linvel,
    obj_angvel,
    decay,
    g_body_pos,
    g_body_rot2,
    g_obj_pos,
    g_obj_rot2,
    g_d_enc,
    g_c,
    goal_rows,
    extra,
    clip,
    out,
    policy,
):
    """Observations of N worlds (the layout of :func:`observation`) written into ``out`` (N, >= D + E), float32,
    and their first ``policy.shape[1]`` columns also into ``policy`` (N, <= D + E) float32.

    Sim (N rows): body_pos (N, J, 3) [m], body_rot (N, J, 3, 3), obj_pos (N, 3), obj_rot (N, 3, 3),
    d (N, J, 3) raw joint-to-object vectors [m] (encoded here with ``decay`` [1/m], as
    :func:`encode_d`), c (N, 2), velocities (N, J, 3) / (N, 3). Goal tables (T rows): g_body_pos
    (T, J, 3), g_body_rot2 (T, J, 3, 2) first rotation columns, g_obj_pos (T, 3), g_obj_rot2 (T, 3, 2),
    g_d_enc (T, J, 3) encoded, g_c (T, 2); goal_rows (G, N): the table row of goal g for world n.
    extra (N, E) float64: written after the D observation columns. Every value is clipped to
    +-clip with NaN -> 0 (the environment's nan_to_num + clip).
    """
    nw, nj = body_pos.shape[0], body_pos.shape[1]
    ng = goal_rows.shape[0]
    rel = np.empty((nj + 1, 3))  # sim joints then object, relative to the pelvis, heading frame
    d_h = np.empty((nj, 3))  # sim encoded d, heading frame
    g_rel = np.empty((nj + 1, 3))
    v, cols = np.empty(3), np.empty(6)
    row = np.empty(out.shape[1])  # one world's values before clipping
    for n in range(nw):
        fx, fy = body_rot[n, 0, 0, 2], body_rot[n, 0, 1, 2]
        norm = max(np.hypot(fx, fy), 1e-9)
        hc, hs = fx / norm, fy / norm
        rx, ry, rz = body_pos[n, 0, 0], body_pos[n, 0, 1], body_pos[n, 0, 2]
        for j in range(nj):
            _heading(hc, hs, body_pos[n, j, 0] - rx, body_pos[n, j, 1] - ry, body_pos[n, j, 2] - rz, rel[j])
            dx, dy, dz = d[n, j, 0], d[n, j, 1], d[n, j, 2]
            dn = np.sqrt(dx * dx + dy * dy + dz * dz)
            f = np.exp(-decay * dn) / max(dn, 1e-9)
            _heading(hc, hs, dx * f, dy * f, dz * f, d_h[j])
        _heading(hc, hs, obj_pos[n, 0] - rx, obj_pos[n, 1] - ry, obj_pos[n, 2] - rz, rel[nj])
        k = _w(row, 0, rz)
        for j in range(nj):
            k = _wvec(row, k, rel[j])
        for j in range(nj):
            _heading_cols(hc, hs, body_rot[n, j], cols)
            k = _wvec(row, k, cols)
        for j in range(nj):
            _heading(hc, hs, body_linvel[n, j, 0], body_linvel[n, j, 1], body_linvel[n, j, 2], v)
            k = _wvec(row, k, v)
        for j in range(nj):
            _heading(hc, hs, body_angvel[n, j, 0], body_angvel[n, j, 1], body_angvel[n, j, 2], v)
            k = _wvec(row, k, v)
        k = _wvec(row, k, rel[nj])
        _heading_cols(hc, hs, obj_rot[n], cols)
        k = _wvec(row, k, cols)
        _heading(hc, hs, obj_linvel[n, 0], obj_linvel[n, 1], obj_linvel[n, 2], v)
        k = _wvec(row, k, v)
        _heading(hc, hs, obj_angvel[n, 0], obj_angvel[n, 1], obj_angvel[n, 2], v)
        k = _wvec(row, k, v)
        for j in range(nj):
            k = _wvec(row, k, d_h[j])
        k = _w(row, k, c[n, 0])
        k = _w(row, k, c[n, 1])
        for g in range(ng):
            t = goal_rows[g, n]
            for j in range(nj):
                _heading(hc, hs, g_body_pos[t, j, 0] - rx, g_body_pos[t, j, 1] - ry, g_body_pos[t, j, 2] - rz, g_rel[j])
            _heading(hc, hs, g_obj_pos[t, 0] - rx, g_obj_pos[t, 1] - ry, g_obj_pos[t, 2] - rz, g_rel[nj])
            for j in range(nj):
                _rot_diff(body_rot[n, j], g_body_rot2[t, j], cols)
                k = _wvec(row, k, cols)
            for j in range(nj):
                for a in range(3):
                    k = _w(row, k, g_rel[j, a] - rel[j, a])
            _rot_diff(obj_rot[n], g_obj_rot2[t], cols)
            k = _wvec(row, k, cols)
            for a in range(3):
                k = _w(row, k, g_rel[nj, a] - rel[nj, a])
            for j in range(nj):
                _heading(hc, hs, g_d_enc[t, j, 0], g_d_enc[t, j, 1], g_d_enc[t, j, 2], v)
                for a in range(3):
                    k = _w(row, k, v[a] - d_h[j, a])
            k = _w(row, k, g_c[t, 0] - c[n, 0])
            k = _w(row, k, g_c[t, 1] - c[n, 1])
            for j in range(nj):
                _heading_cols(hc, hs, g_body_rot2[t, j], cols)
                k = _wvec(row, k, cols)
            for j in range(nj):
                k = _wvec(row, k, g_rel[j])
            _heading_cols(hc, hs, g_obj_rot2[t], cols)
            k = _wvec(row, k, cols)
            k = _wvec(row, k, g_rel[nj])
        for e in range(extra.shape[1]):
            k = _w(row, k, extra[n, e])
        for e in range(k):
            x = row[e]
            out[n, e] = 0.0 if x != x else min(max(x, -clip), clip)
        for e in range(policy.shape[1]):
            policy[n, e] = out[n, e]
