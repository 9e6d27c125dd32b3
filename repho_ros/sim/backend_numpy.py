"""The plain-numpy backend of :class:`repho_ros.sim.env.TrackingEnv` (``kernels=False``).

The same interface as :class:`repho_ros.sim.backend.KernelBackend` (described in ``backend.py``),
computed with :mod:`repho_ros.sim.rewards`, :mod:`repho_ros.sim.termination`,
:func:`repho_ros.sim.observations.observation` and :func:`repho_ros.sim.sensing.sense_numpy`: the
references the compiled kernels are tested against.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from repho_ros.sim import rewards, termination
from repho_ros.sim.kinematics import object_points_world
from repho_ros.sim.observations import ObsState, encode_d, goal_size, observation, physical_size
from repho_ros.sim.outcome import TERMS, Outcome, OutcomeParams, OutcomeTables
from repho_ros.sim.sensing import Sensed, sense_numpy
from repho_ros.sim.targets import numpy_targets

if TYPE_CHECKING:
    from repho_ros.sim.tables import ReferenceTables, StepParams


class NumpyBackend:
    """Plain-numpy per-world work for model ``hoi`` with the constants ``params``."""

    def __init__(self, hoi, params: StepParams):
        self.hoi, self.params = hoi, params

    def targets(self, ref: ReferenceTables, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return numpy_targets(self.hoi.hinge_map, self.params.targets, ref.targets, rows, actions)

    def sense(self, worlds, ids: np.ndarray | None = None) -> Sensed:
        return sense_numpy(worlds, self.hoi, self.params.sense, ids)

    def sense_into(self, worlds, ids: np.ndarray, sensed: Sensed) -> None:
        sensed.assign(ids, sense_numpy(worlds, self.hoi, self.params.sense, ids))

    def outcome(self, ref: ReferenceTables, rows, now: Sensed, prev: Sensed, qvel, prev_hinge_qvel, lost) -> Outcome:
        hinge_qvel = qvel[:, self.hoi.hinge_qvel]
        return numpy_outcome(self.params.outcome, ref.outcome, rows, now, prev, hinge_qvel, prev_hinge_qvel, lost)

    def observations(self, ref: ReferenceTables, sensed: Sensed, goal_rows: np.ndarray, extra: np.ndarray):
        critic = numpy_critic(self.params.obs, ref.goals, sensed, goal_rows, extra)
        return critic[:, : critic.shape[1] - extra.shape[1]].copy(), critic


def numpy_reward(p: OutcomeParams, ref: OutcomeTables, rows, s: Sensed, prev: Sensed, hinge_qvel, prev_hinge_qvel):
    """Total reward (N,) and each term (N,) of sensed ``s`` after ``prev`` at reference rows (N,);
    hinge_qvel, prev_hinge_qvel (N, H) [rad/s]: the hinge velocities now and one step before."""
    c, k, fps = p.reward, slice(0, p.num_key_bodies), p.control_hz
    terms = {
        "body": rewards.body_reward(
            s.body_pos[:, k],
            ref.key_body_pos[rows],
            s.body_rot[:, k],
            ref.key_body_rot[rows],
            s.body_linvel[:, k],
            ref.key_body_linvel[rows],
            s.body_angvel[:, k],
            ref.key_body_angvel[rows],
            c,
        ),
        "object": rewards.object_reward(
            s.obj_pos,
            ref.obj_pos[rows],
            s.obj_rot,
            ref.obj_rot[rows],
            s.obj_linvel,
            ref.obj_linvel[rows],
            s.obj_angvel,
            ref.obj_angvel[rows],
            c,
        ),
        "contact": rewards.contact_reward(s.c, ref.c[rows], s.hand_dist, ref.hand_dist_m[rows], c),
        "interaction": rewards.interaction_reward(s.d, ref.d_m[rows], c, ref.d_weights[rows]),
        "energy": rewards.energy_reward(
            (hinge_qvel - prev_hinge_qvel) * fps,
            (s.obj_linvel - prev.obj_linvel) * fps,
            (s.obj_angvel - prev.obj_angvel) * fps,
            s.force_sum_n,
            c,
        ),
    }
    total = terms["body"] * terms["object"] * terms["contact"] * terms["interaction"] * terms["energy"]
    terms["total"] = total
    return total, terms


def numpy_outcome(
    p: OutcomeParams, ref: OutcomeTables, rows, s: Sensed, prev: Sensed, hinge_qvel, prev_hinge_qvel, lost
) -> Outcome:
    """What :func:`repho_ros.sim.outcome.compiled_outcome` computes, in plain numpy (hinge velocities
    (N, H) instead of qvel); ``lost`` (N,) is updated in place."""
    rew, terms = numpy_reward(p, ref, rows, s, prev, hinge_qvel, prev_hinge_qvel)
    lost[:] = termination.update_contact_loss(lost, s.c, ref.c[rows])
    flags = termination.evaluate(
        p.termination,
        s.body_pos[:, 0, 2],
        s.body_pos[:, : p.num_key_bodies],
        ref.key_body_pos[rows],
        object_points_world(p.term_points_m, s.obj_pos, s.obj_rot),
        ref.term_points_m[rows],
        s.d,
        ref.d_m[rows],
        lost,
        p.reward.interaction_min_sq_m2,
        (ref.d_weights[rows], ref.d_ratio_den_m[rows]),
    )
    rule_flags = np.stack([flags[k] for k in termination.STEP_RULES], axis=1)
    return Outcome(
        rew,
        np.stack([terms[k] for k in TERMS], axis=1),
        {k: float(v.mean()) for k, v in terms.items()},
        {k: float(v.mean()) for k, v in flags.items()},
        rule_flags,
        rule_flags.any(1),
    )


def numpy_critic(params, goals: ObsState, s: Sensed, goal_rows: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """Clipped critic observations (N, D + E) float32 (the policy's D first, then ``extra`` (N, E)) of
    sensed worlds against the goal tables at goal_rows (G, N); params: an ObsParams."""
    n = goal_rows.shape[1]
    sim = ObsState(
        s.body_pos,
        s.body_rot,
        s.obj_pos,
        s.obj_rot,
        encode_d(s.d, params.d_encoding_decay),
        s.c,
        s.body_linvel,
        s.body_angvel,
        s.obj_linvel,
        s.obj_angvel,
    )
    at = [
        ObsState(goals.body_pos[r], goals.body_rot[r], goals.obj_pos[r], goals.obj_rot[r], goals.d_enc[r], goals.c[r])
        for r in goal_rows
    ]
    dim = physical_size(s.body_pos.shape[1]) + len(at) * goal_size(s.body_pos.shape[1])
    crit = np.empty((n, dim + extra.shape[1]), np.float32)  # policy observation, then the extras
    with np.errstate(over="ignore"):  # float64 -> float32 on assignment; huge values are clipped below
        observation(sim, at, crit)
        crit[:, dim:] = extra
    clip = params.clip
    if not np.isfinite(crit).all():
        np.nan_to_num(crit, copy=False, nan=0.0, posinf=clip, neginf=-clip)
    np.clip(crit, -clip, clip, out=crit)
    return crit
