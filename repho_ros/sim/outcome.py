"""Rewards and terminations of one control step: their inputs, the compiled kernel and its wrapper.

:func:`outcome_kernel` (numba, world by world, single-threaded) computes what
:mod:`repho_ros.sim.rewards` (the five reward terms and their product) and
:mod:`repho_ros.sim.termination` (the five rules, contact-loss counter included) compute with numpy,
which stay the reference it is tested against. Reference-side quantities are read from
:class:`OutcomeTables` at each world's row; :class:`OutcomeParams` packs the config and model
constants; :func:`compiled_outcome` is the one place that unpacks both for the kernel.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from repho_ros.sim.config import RewardConfig, TerminationConfig
from repho_ros.sim.termination import STEP_RULES

#: Columns of the kernel's reward-term output.
TERMS = ("body", "object", "contact", "interaction", "energy", "total")


class OutcomeParams:
    """RewardConfig, TerminationConfig and the model constants of the outcome, as the kernel reads them.

    reward_weights (15,): the RewardConfig coefficients lambda of exp(-lambda E), in the order body_pos,
    body_rot, body_vel, body_angvel, obj_pos, obj_rot, obj_vel, obj_angvel, interaction,
    interaction_min_sq_m2, contact, contact_dist, dof_energy, obj_energy, contact_energy (units as
    documented on RewardConfig). rules_enabled (5,) bool: the rules of :data:`STEP_RULES` switched on.
    rule_limits (6,): min_root_height_m, max_body_error_m, max_object_error_m, max_interaction_ratio,
    interaction_floor_m, max_contact_loss_steps. num_key_bodies: the key bodies lead the observed
    joints. hinge_qvel_start: first hinge column of qvel. control_hz: control rate [1/s].
    term_points_m (P, 3): object surface points (template frame) of the object-error rule [m].
    reward, termination: the two configs themselves (what the numpy reference reads).
    """

    def __init__(
        self,
        reward: RewardConfig,
        term: TerminationConfig,
        num_key_bodies: int,
        hinge_qvel_start: int,
        control_hz: float,
        term_points_m: np.ndarray,
    ):
        r = reward
        self.reward, self.termination = reward, term
        self.reward_weights = np.array(
            [
                r.body_pos,
                r.body_rot,
                r.body_vel,
                r.body_angvel,
                r.obj_pos,
                r.obj_rot,
                r.obj_vel,
                r.obj_angvel,
                r.interaction,
                r.interaction_min_sq_m2,
                r.contact,
                r.contact_dist,
                r.dof_energy,
                r.obj_energy,
                r.contact_energy,
            ],
            np.float64,
        )
        self.rules_enabled = np.array([bool(getattr(term, k)) for k in STEP_RULES])
        self.rule_limits = np.array(
            [
                term.min_root_height_m,
                term.max_body_error_m,
                term.max_object_error_m,
                term.max_interaction_ratio,
                term.interaction_floor_m,
                term.max_contact_loss_steps,
            ],
            np.float64,
        )
        self.num_key_bodies, self.hinge_qvel_start = int(num_key_bodies), int(hinge_qvel_start)
        self.control_hz, self.term_points_m = float(control_hz), term_points_m


class OutcomeTables(NamedTuple):
    """The reference side of the outcome (T rows; K key bodies, J observed joints, P term points).

    key_body_pos (T, K, 3) [m], key_body_rot (T, K, 3, 3), key_body_linvel (T, K, 3) [m/s],
    key_body_angvel (T, K, 3) [rad/s]; obj_pos (T, 3) [m], obj_rot (T, 3, 3), obj_linvel (T, 3) [m/s],
    obj_angvel (T, 3) [rad/s]; c (T, 2) hand contacts; hand_dist_m (T, 2); d_m (T, J, 3) joint to
    nearest object point; d_weights (T, J): normalised weights 1 / max(|d|^2, min_sq) of d_m;
    d_ratio_den_m (T,): ``sum_j d_weights |d_m|``; term_points_m (T, P, 3): the term points posed by
    the reference object [m]. Contiguous, for the kernel (built by
    :meth:`repho_ros.sim.tables.ReferenceTables.build`).
    """

    key_body_pos: np.ndarray
    key_body_rot: np.ndarray
    key_body_linvel: np.ndarray
    key_body_angvel: np.ndarray
    obj_pos: np.ndarray
    obj_rot: np.ndarray
    obj_linvel: np.ndarray
    obj_angvel: np.ndarray
    c: np.ndarray
    hand_dist_m: np.ndarray
    d_m: np.ndarray
    d_weights: np.ndarray
    d_ratio_den_m: np.ndarray
    term_points_m: np.ndarray


class Outcome(NamedTuple):
    """One step's outcome for N worlds: reward (N,), terms (N, len(TERMS)) (the reward's factors, then
    the reward), term_means {term: mean over worlds}, rule_fractions {rule: fraction of worlds that
    broke it}, rule_flags (N, len(STEP_RULES)) bool, failed (N,) bool (some rule broken)."""

    reward: np.ndarray
    terms: np.ndarray
    term_means: dict
    rule_fractions: dict
    rule_flags: np.ndarray
    failed: np.ndarray


def compiled_outcome(
    params: OutcomeParams,
    ref: OutcomeTables,
    rows: np.ndarray,
    now,
    prev,
    qvel: np.ndarray,
    prev_hinge_qvel: np.ndarray,
    lost: np.ndarray,
) -> Outcome:
    """Rewards and terminations of sensed ``now`` (a :class:`~repho_ros.sim.sensing.Sensed`) after
    ``prev`` at reference rows (N,), with the worlds' qvel (N, nv) and the previous step's hinge
    velocities (N, H); ``lost`` (N,) int64, the contact-loss counters, is updated in place."""
    n = rows.size
    terms, flags = np.empty((n, len(TERMS))), np.empty((n, len(STEP_RULES)), bool)
    p, s = params, now
    outcome_kernel(
        rows,
        p.num_key_bodies,
        s.body_pos,
        s.body_rot,
        s.body_linvel,
        s.body_angvel,
        ref.key_body_pos,
        ref.key_body_rot,
        ref.key_body_linvel,
        ref.key_body_angvel,
        s.obj_pos,
        s.obj_rot,
        s.obj_linvel,
        s.obj_angvel,
        ref.obj_pos,
        ref.obj_rot,
        ref.obj_linvel,
        ref.obj_angvel,
        s.c,
        ref.c,
        s.hand_dist,
        ref.hand_dist_m,
        s.d,
        ref.d_m,
        ref.d_weights,
        ref.d_ratio_den_m,
        qvel,
        p.hinge_qvel_start,
        prev_hinge_qvel,
        prev.obj_linvel,
        prev.obj_angvel,
        s.force_sum_n,
        p.control_hz,
        p.term_points_m,
        ref.term_points_m,
        lost,
        p.reward_weights,
        p.rules_enabled,
        p.rule_limits,
        terms,
        flags,
    )
    return Outcome(
        terms[:, -1],
        terms,
        dict(zip(TERMS, terms.mean(0).tolist())),
        dict(zip(STEP_RULES, flags.mean(0).tolist())),
        flags,
        flags.any(1),
    )


@njit(cache=True, inline="always")
def _sq3(ax, ay, az):
    return ax * ax + ay * ay + az * az


@njit(cache=True, inline="always")
def _angle(rot, rot_ref):
    """Geodesic angle [rad] between rotations (3, 3) (as :func:`repho_ros.sim.rewards.rotation_angle`)."""
    tr = 0.0
    for i in range(3):
        for j in range(3):
            tr += rot[i, j] * rot_ref[i, j]
    return np.arccos(min(max(0.5 * (tr - 1.0), -1.0), 1.0))


@njit(cache=True)
def outcome_kernel(
    rows,
    nkey,
    body_pos,
    body_rot,
    body_linvel,
    body_angvel,
    ref_key_pos,
    ref_key_rot,
    ref_key_linvel,
    ref_key_angvel,
    obj_pos,
    obj_rot,
    obj_linvel,
    obj_angvel,
    ref_obj_pos,
    ref_obj_rot,
    ref_obj_linvel,
    ref_obj_angvel,
    c,
    ref_c,
    hand_dist,
    ref_hand_dist,
    d,
    ref_d,
    ref_d_weights,
    ref_d_ratio_den,
    qvel,
    hinge_start,
    prev_hinge_qvel,
    prev_obj_linvel,
    prev_obj_angvel,
    force_sum_n,
    fps,
    term_pts,
    ref_term_pts,
    lost,
    reward_weights,
    rules_enabled,
    rule_limits,
    terms,
    flags,
):
    """Reward terms ``terms`` (N, 6) (:data:`TERMS`) and termination flags ``flags`` (N, 5) bool (:data:`STEP_RULES`).

    rows (N,): reference row of each world. Sim (N rows): body quantities (N, J, 3) / (N, J, 3, 3),
    the first ``nkey`` joints being the key bodies; object (N, 3) / (N, 3, 3); c, hand_dist (N, 2);
    d (N, J, 3) [m]; qvel (N, nv) with the hinges at ``hinge_start:`` (as many as prev_hinge_qvel
    (N, H) has); prev_obj_linvel / prev_obj_angvel (N, 3): the previous step's; force_sum_n (N,) [N].
    Reference tables (T rows, :class:`OutcomeTables`): ref_key_pos / ref_key_linvel / ref_key_angvel
    (T, nkey, 3), ref_key_rot (T, nkey, 3, 3), object (T, 3) / (T, 3, 3), ref_c, ref_hand_dist (T, 2),
    ref_d (T, J, 3), ref_d_weights (T, J) normalised weights of ref_d, ref_d_ratio_den (T,)
    ``sum_j ref_d_weights |ref_d|`` [m], ref_term_pts (T, P, 3) posed term_pts (P, 3) [m].
    reward_weights, rules_enabled, rule_limits: as in :class:`OutcomeParams`.
    lost (N,) int64: steps with a missing reference contact, updated in place. fps [1/s]: control rate.
    """
    nw, nj, nh = rows.size, d.shape[1], prev_hinge_qvel.shape[1]
    npt = term_pts.shape[0]
    # the coefficients lambda of exp(-lambda E), in OutcomeParams.reward_weights order (RewardConfig units)
    body_pos_err_weight, body_rot_err_weight = reward_weights[0], reward_weights[1]  # [1/m^2], [1/rad]
    body_linvel_err_weight, body_angvel_err_weight = reward_weights[2], reward_weights[3]  # [s^2/m^2], [s^2/rad^2]
    obj_pos_err_weight, obj_rot_err_weight = reward_weights[4], reward_weights[5]  # [1/m^2], [1/rad]
    obj_linvel_err_weight, obj_angvel_err_weight = reward_weights[6], reward_weights[7]  # [s^2/m^2], [s^2/rad^2]
    d_err_weight, d_min_sq_m2 = reward_weights[8], reward_weights[9]  # [1/m^2], [m^2]
    contact_miss_weight, contact_dist_err_weight = reward_weights[10], reward_weights[11]  # [1], [1/m]
    hinge_accel_err_weight, obj_accel_err_weight = reward_weights[12], reward_weights[13]  # [s^4/rad^2], [s^4/m^2]
    contact_force_err_weight = reward_weights[14]  # [1/N^2]
    for n in range(nw):
        t = rows[n]
        # r_h: key bodies
        e_pos = e_rot = e_vel = e_ang = e_dist = 0.0
        for b in range(nkey):
            e_pos += _sq3(
                body_pos[n, b, 0] - ref_key_pos[t, b, 0],
                body_pos[n, b, 1] - ref_key_pos[t, b, 1],
                body_pos[n, b, 2] - ref_key_pos[t, b, 2],
            )
            e_rot += _angle(body_rot[n, b], ref_key_rot[t, b])
            e_vel += _sq3(
                body_linvel[n, b, 0] - ref_key_linvel[t, b, 0],
                body_linvel[n, b, 1] - ref_key_linvel[t, b, 1],
                body_linvel[n, b, 2] - ref_key_linvel[t, b, 2],
            )
            e_ang += _sq3(
                body_angvel[n, b, 0] - ref_key_angvel[t, b, 0],
                body_angvel[n, b, 1] - ref_key_angvel[t, b, 1],
                body_angvel[n, b, 2] - ref_key_angvel[t, b, 2],
            )
        e = body_pos_err_weight * (e_pos / nkey) + body_rot_err_weight * (e_rot / nkey)
        if body_linvel_err_weight != 0.0:
            e = e + body_linvel_err_weight * (e_vel / nkey)
        if body_angvel_err_weight != 0.0:
            e = e + body_angvel_err_weight * (e_ang / nkey)
        r_body = np.exp(-e)
        # r_o: object
        e = (
            obj_pos_err_weight
            * _sq3(
                obj_pos[n, 0] - ref_obj_pos[t, 0], obj_pos[n, 1] - ref_obj_pos[t, 1], obj_pos[n, 2] - ref_obj_pos[t, 2]
            )
            + obj_rot_err_weight * _angle(obj_rot[n], ref_obj_rot[t])
            + obj_linvel_err_weight
            * _sq3(
                obj_linvel[n, 0] - ref_obj_linvel[t, 0],
                obj_linvel[n, 1] - ref_obj_linvel[t, 1],
                obj_linvel[n, 2] - ref_obj_linvel[t, 2],
            )
            + obj_angvel_err_weight
            * _sq3(
                obj_angvel[n, 0] - ref_obj_angvel[t, 0],
                obj_angvel[n, 1] - ref_obj_angvel[t, 1],
                obj_angvel[n, 2] - ref_obj_angvel[t, 2],
            )
        )
        r_obj = np.exp(-e)
        # r_c: hands with reference contact; contact-loss counter
        r_contact = 1.0
        missing = False
        for h in range(2):
            if ref_c[t, h] > 0.5:
                per = 0.5 * (1.0 + np.exp(-contact_miss_weight * (1.0 - c[n, h])))
                r_contact *= per * np.exp(-contact_dist_err_weight * max(0.0, hand_dist[n, h] - ref_hand_dist[t, h]))
                missing = missing or c[n, h] < 0.5
        lost[n] = lost[n] + 1 if missing else 0
        # r_d and the interaction ratio
        w_sum = w_err = ref_err = ratio_num = 0.0
        for j in range(nj):
            w_sum += 1.0 / max(_sq3(d[n, j, 0], d[n, j, 1], d[n, j, 2]), d_min_sq_m2)
        for j in range(nj):
            err = _sq3(d[n, j, 0] - ref_d[t, j, 0], d[n, j, 1] - ref_d[t, j, 1], d[n, j, 2] - ref_d[t, j, 2])
            w_err += (1.0 / max(_sq3(d[n, j, 0], d[n, j, 1], d[n, j, 2]), d_min_sq_m2) / w_sum) * err
            ref_err += ref_d_weights[t, j] * err
            ratio_num += ref_d_weights[t, j] * np.sqrt(err)
        r_inter = np.exp(-d_err_weight * (0.5 * (w_err + ref_err)))
        # r_e: hinge and object accelerations, contact force
        dof = 0.0
        for h in range(nh):
            a = (qvel[n, hinge_start + h] - prev_hinge_qvel[n, h]) * fps
            dof += a * a
        acc = _sq3(
            (obj_linvel[n, 0] - prev_obj_linvel[n, 0]) * fps,
            (obj_linvel[n, 1] - prev_obj_linvel[n, 1]) * fps,
            (obj_linvel[n, 2] - prev_obj_linvel[n, 2]) * fps,
        )
        angacc = _sq3(
            (obj_angvel[n, 0] - prev_obj_angvel[n, 0]) * fps,
            (obj_angvel[n, 1] - prev_obj_angvel[n, 1]) * fps,
            (obj_angvel[n, 2] - prev_obj_angvel[n, 2]) * fps,
        )
        r_energy = np.exp(
            -(
                hinge_accel_err_weight * (dof / nh)
                + obj_accel_err_weight * (acc + angacc)
                + contact_force_err_weight * force_sum_n[n] ** 2
            )
        )
        terms[n, 0], terms[n, 1], terms[n, 2], terms[n, 3], terms[n, 4] = r_body, r_obj, r_contact, r_inter, r_energy
        terms[n, 5] = r_body * r_obj * r_contact * r_inter * r_energy
        # terminations
        flags[n, 0] = rules_enabled[0] and body_pos[n, 0, 2] < rule_limits[0]
        if rules_enabled[1]:
            e_dist = 0.0
            for b in range(nkey):
                e_dist += np.sqrt(
                    _sq3(
                        body_pos[n, b, 0] - ref_key_pos[t, b, 0],
                        body_pos[n, b, 1] - ref_key_pos[t, b, 1],
                        body_pos[n, b, 2] - ref_key_pos[t, b, 2],
                    )
                )
            flags[n, 1] = e_dist / nkey > rule_limits[1]
        else:
            flags[n, 1] = False
        if rules_enabled[2]:
            e_dist = 0.0
            for p in range(npt):
                px, py, pz = term_pts[p, 0], term_pts[p, 1], term_pts[p, 2]
                x = px * obj_rot[n, 0, 0] + py * obj_rot[n, 0, 1] + pz * obj_rot[n, 0, 2] + obj_pos[n, 0]
                y = px * obj_rot[n, 1, 0] + py * obj_rot[n, 1, 1] + pz * obj_rot[n, 1, 2] + obj_pos[n, 1]
                z = px * obj_rot[n, 2, 0] + py * obj_rot[n, 2, 1] + pz * obj_rot[n, 2, 2] + obj_pos[n, 2]
                e_dist += np.sqrt(_sq3(x - ref_term_pts[t, p, 0], y - ref_term_pts[t, p, 1], z - ref_term_pts[t, p, 2]))
            flags[n, 2] = e_dist / npt > rule_limits[2]
        else:
            flags[n, 2] = False
        flags[n, 3] = rules_enabled[3] and ratio_num / max(ref_d_ratio_den[t], rule_limits[4]) > rule_limits[3]
        flags[n, 4] = rules_enabled[4] and lost[n] > rule_limits[5]
