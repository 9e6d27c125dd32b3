"""Reward terms r = r_h * r_o * r_c * r_d * r_e, each exp(-lambda * E) (paper Sec. 3.3, InterMimic's costs).

Pure functions of numpy arrays with a leading world dimension (N,); coefficients from
:class:`repho_ros.sim.config.RewardConfig`. Body quantities are over the key bodies the caller
passes (B of them).
"""

from __future__ import annotations

import numpy as np

from repho_ros.sim.config import RewardConfig


def rotation_angle(rot: np.ndarray, rot_ref: np.ndarray) -> np.ndarray:
    """Geodesic angle [rad] between rotation matrices (..., 3, 3) -> (...)."""
    cos = 0.5 * (np.einsum("...ij,...ij->...", rot, rot_ref) - 1.0)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _sq(a: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, a)


def body_reward(pos, pos_ref, rot, rot_ref, linvel, linvel_ref, angvel, angvel_ref, cfg: RewardConfig) -> np.ndarray:
    """r_h: positions (N, B, 3) [m], rotations (N, B, 3, 3), velocities (N, B, 3) vs references -> (N,)."""
    e = cfg.body_pos * _sq(pos - pos_ref).mean(-1) + cfg.body_rot * rotation_angle(rot, rot_ref).mean(-1)
    if cfg.body_vel:
        e = e + cfg.body_vel * _sq(linvel - linvel_ref).mean(-1)
    if cfg.body_angvel:
        e = e + cfg.body_angvel * _sq(angvel - angvel_ref).mean(-1)
    return np.exp(-e)


def object_reward(pos, pos_ref, rot, rot_ref, linvel, linvel_ref, angvel, angvel_ref, cfg: RewardConfig) -> np.ndarray:
    """r_o: object position (N, 3), rotation (N, 3, 3), velocities (N, 3) vs references -> (N,)."""
    e = (
        cfg.obj_pos * _sq(pos - pos_ref)
        + cfg.obj_rot * rotation_angle(rot, rot_ref)
        + cfg.obj_vel * _sq(linvel - linvel_ref)
        + cfg.obj_angvel * _sq(angvel - angvel_ref)
    )
    return np.exp(-e)


def interaction_weights(d: np.ndarray, min_sq_m2: float) -> np.ndarray:
    """Weights (N, J) = 1 / max(|d|^2, min_sq_m2), normalised to sum 1 over the joints."""
    w = 1.0 / np.maximum(_sq(d), min_sq_m2)
    return w / w.sum(-1, keepdims=True)


def interaction_reward(
    d: np.ndarray, d_ref: np.ndarray, cfg: RewardConfig, w_ref: np.ndarray | None = None
) -> np.ndarray:
    """r_d: joint-to-object vectors d (N, J, 3) vs d_ref -> (N,).

    E = 0.5 * (sum_j w_j(d) e_j + sum_j w_j(d_ref) e_j) with e_j = |d_j - d_ref_j|^2: joints close to
    the object (in the simulation or the reference) dominate. ``w_ref``: the reference weights
    ``interaction_weights(d_ref, cfg.interaction_min_sq_m2)`` (N, J) if already known (they depend on
    the reference alone).
    """
    err = _sq(d - d_ref)
    if w_ref is None:
        w_ref = interaction_weights(d_ref, cfg.interaction_min_sq_m2)
    e = 0.5 * ((interaction_weights(d, cfg.interaction_min_sq_m2) * err).sum(-1) + (w_ref * err).sum(-1))
    return np.exp(-cfg.interaction * e)


def contact_reward(
    c: np.ndarray, c_ref: np.ndarray, hand_dist: np.ndarray, hand_dist_ref: np.ndarray, cfg: RewardConfig
) -> np.ndarray:
    """r_c: hand contacts c (N, 2) in {0, 1} vs c_ref, hand-object distances (N, 2) [m] -> (N,).

    A hand with reference contact contributes ``0.5 * (1 + exp(-contact * (1 - c)))`` times
    ``exp(-contact_dist * max(0, dist - dist_ref))``; a hand without reference contact contributes 1.
    """
    per = 0.5 * (1.0 + np.exp(-cfg.contact * (1.0 - c)))
    per = per * np.exp(-cfg.contact_dist * np.maximum(0.0, hand_dist - hand_dist_ref))
    return np.where(c_ref > 0.5, per, 1.0).prod(-1)


def energy_reward(
    dof_acc: np.ndarray, obj_acc: np.ndarray, obj_angacc: np.ndarray, contact_force_n: np.ndarray, cfg: RewardConfig
) -> np.ndarray:
    """r_e: hinge accelerations (N, H) [rad/s^2], object accelerations (N, 3) [m/s^2, rad/s^2], summed
    human-object contact force norms (N,) [N] -> (N,)."""
    e = (
        cfg.dof_energy * np.mean(dof_acc**2, -1)
        + cfg.obj_energy * (_sq(obj_acc) + _sq(obj_angacc))
        + cfg.contact_energy * contact_force_n**2
    )
    return np.exp(-e)
