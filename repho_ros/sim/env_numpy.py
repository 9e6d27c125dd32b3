"""The plain-numpy path of :class:`repho_ros.sim.env.TrackingEnv`'s per-world work (``kernels=False``).

These are the references the compiled kernels (``targets.py``, ``outcome.py``, ``observations.py``)
are tested against; each takes the environment for its tables and config.
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import wrap_angle
from repho_ros.sim import rewards, termination
from repho_ros.sim.hinges import exp_map
from repho_ros.sim.kinematics import object_points_world
from repho_ros.sim.observations import ObsState, encode_d, goal_size, observation, physical_size


def targets(env, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """PD targets (N, nu) [rad] of actions (N, nu) at reference rows (N,) (not clipped)."""
    hm = env.hoi.hinge_map
    delta = exp_map(actions.reshape(actions.shape[0], -1, 3) * env.cfg.action_scale)
    if not env.cfg.residual_actions:
        return hm.matrices_to_hinges(delta)
    euler = hm.matrices_to_hinges(env._r_local[rows] @ delta)
    return env._r_hinge[rows] + wrap_angle(euler - env._r_euler[rows])


def reward(env, s, prev, rows: np.ndarray) -> tuple[np.ndarray, dict]:
    """Total reward (N,) and each term (N,) of sensed ``s`` after ``prev`` at reference rows (N,)."""
    r, c, k = env._ref, env.cfg.reward, env._key
    fps = env.hoi.cfg.control_hz
    kp, kr, kv, kw = (a[rows] for a in env._r_key)
    terms = {
        "body": rewards.body_reward(
            s.body_pos[:, k], kp, s.body_rot[:, k], kr, s.body_linvel[:, k], kv, s.body_angvel[:, k], kw, c
        ),
        "object": rewards.object_reward(
            s.obj_pos,
            r.obj_pos[rows],
            s.obj_rot,
            r.obj_rot[rows],
            s.obj_linvel,
            r.obj_linvel[rows],
            s.obj_angvel,
            r.obj_angvel[rows],
            c,
        ),
        "contact": rewards.contact_reward(s.c, r.c[rows], s.hand_dist, r.hand_dist[rows], c),
        "interaction": rewards.interaction_reward(s.d, env._r_d[rows], c, env._r_w_ref[rows]),
        "energy": rewards.energy_reward(
            (env.worlds.qvel[:, env.hoi.hinge_qvel] - env._prev_hinge_qvel) * fps,
            (s.obj_linvel - prev.obj_linvel) * fps,
            (s.obj_angvel - prev.obj_angvel) * fps,
            s.force_sum_n,
            c,
        ),
    }
    total = terms["body"] * terms["object"] * terms["contact"] * terms["interaction"] * terms["energy"]
    terms["total"] = total
    return total, terms


def outcome(env, s, prev, rows: np.ndarray):
    """``(reward (N,), {term: mean}, {rule: fraction of worlds}, failed (N,) bool)``; updates the
    environment's contact-loss counters."""
    rew, terms = reward(env, s, prev, rows)
    env._lost = termination.update_contact_loss(env._lost, s.c, env._ref.c[rows])
    flags = termination.evaluate(
        env.cfg.termination,
        s.body_pos[:, 0, 2],
        s.body_pos[:, env._key],
        env._r_key[0][rows],
        object_points_world(env._term_pts, s.obj_pos, s.obj_rot),
        env._r_obj_pts[rows],
        s.d,
        env._r_d[rows],
        env._lost,
        env.cfg.reward.interaction_min_sq_m2,
        tuple(a[rows] for a in env._r_d_terms),
    )
    env.last_rule_flags = np.stack([flags[k] for k in termination.RULES], axis=1)
    failed = env.last_rule_flags.any(1)
    return rew, {k: float(v.mean()) for k, v in terms.items()}, {k: float(v.mean()) for k, v in flags.items()}, failed


def critic_array(env, num_extra: int) -> tuple[np.ndarray, int]:
    """Clipped critic observations (N, D + num_extra) float32 (the policy's D first) and D."""
    s, n = env._sensed, env.num_envs
    sim = ObsState(
        s.body_pos,
        s.body_rot,
        s.obj_pos,
        s.obj_rot,
        encode_d(s.d, env.cfg.d_encoding_decay),
        s.c,
        s.body_linvel,
        s.body_angvel,
        s.obj_linvel,
        s.obj_angvel,
    )
    tab = env._r_goal
    goals = []
    for k in env._offsets:
        rows = np.minimum(env.row + k, env.T - 1)
        goals.append(
            ObsState(
                tab.body_pos[rows],
                tab.body_rot[rows],
                tab.obj_pos[rows],
                tab.obj_rot[rows],
                tab.d_enc[rows],
                tab.c[rows],
            )
        )
    dim = physical_size(s.body_pos.shape[1]) + len(goals) * goal_size(s.body_pos.shape[1])
    crit = np.empty((n, dim + num_extra), np.float32)  # policy observation, then the extras
    with np.errstate(over="ignore"):  # float64 -> float32 on assignment; huge values are clipped below
        observation(sim, goals, crit)
        extra = crit[:, dim:]
        extra[:, 0:2] = s.hand_force_n / 100.0
        extra[:, 2] = s.force_sum_n / 100.0
        extra[:, 3] = s.obj_on_floor
        extra[:, 4] = env.episode_length_buf.numpy() / max(env.max_episode_length, 1)
        extra[:, 5] = (env.T - 1 - env.row) / max(env.T - 1, 1)
    clip = env.cfg.obs_clip
    if not np.isfinite(crit).all():
        np.nan_to_num(crit, copy=False, nan=0.0, posinf=clip, neginf=-clip)
    np.clip(crit, -clip, clip, out=crit)
    return crit, dim
