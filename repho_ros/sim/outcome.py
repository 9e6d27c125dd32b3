"""Rewards and terminations of one control step, compiled world by world (numba, single-threaded).

:func:`outcome_kernel` computes what :mod:`repho_ros.sim.rewards` (the five reward terms and their
product) and :mod:`repho_ros.sim.termination` (the five rules, contact-loss counter included) compute
with numpy, which stay the reference it is tested against. Reference-side quantities are read from
the reference tables at each world's row. :class:`OutcomeParams` packs the config for the kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from repho_ros.sim.config import RewardConfig, TerminationConfig
from repho_ros.sim.termination import RULES

#: Columns of the kernel's reward-term output.
TERMS = ("body", "object", "contact", "interaction", "energy", "total")


class OutcomeParams:
    """RewardConfig and TerminationConfig as the kernel's arrays.

    reward (15,): body_pos, body_rot, body_vel, body_angvel, obj_pos, obj_rot, obj_vel, obj_angvel,
    interaction, interaction_min_sq_m2, contact, contact_dist, dof_energy, obj_energy, contact_energy.
    enabled (5,) bool: the rules of :data:`RULES` switched on. limits (6,): min_root_height_m,
    max_body_error_m, max_object_error_m, max_interaction_ratio, interaction_floor_m,
    max_contact_loss_steps.
    """

    def __init__(self, reward: RewardConfig, term: TerminationConfig):
        r = reward
        self.reward = np.array(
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
        self.enabled = np.array([bool(getattr(term, k)) for k in RULES])
        self.limits = np.array(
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
    r_pos,
    r_rot,
    r_linvel,
    r_angvel,
    obj_pos,
    obj_rot,
    obj_linvel,
    obj_angvel,
    r_obj_pos,
    r_obj_rot,
    r_obj_linvel,
    r_obj_angvel,
    c,
    r_c,
    hand_dist,
    r_hand_dist,
    d,
    r_d,
    r_w,
    r_den,
    qvel,
    hinge_start,
    prev_hinge_qvel,
    prev_obj_linvel,
    prev_obj_angvel,
    force_sum_n,
    fps,
    term_pts,
    r_term_pts,
    lost,
    reward,
    enabled,
    limits,
    terms,
    flags,
):
    """Reward terms ``terms`` (N, 6) (:data:`TERMS`) and termination flags ``flags`` (N, 5) bool (:data:`RULES`).

    rows (N,): reference row of each world. Sim (N rows): body quantities (N, J, 3) / (N, J, 3, 3),
    the first ``nkey`` joints being the key bodies; object (N, 3) / (N, 3, 3); c, hand_dist (N, 2);
    d (N, J, 3) [m]; qvel (N, nv) with the hinges at ``hinge_start:`` (as many as prev_hinge_qvel
    (N, H) has); prev_obj_linvel / prev_obj_angvel (N, 3): the previous step's; force_sum_n (N,) [N].
    Reference tables (T rows): r_pos / r_linvel / r_angvel (T, nkey, 3), r_rot (T, nkey, 3, 3),
    object (T, 3) / (T, 3, 3), r_c, r_hand_dist (T, 2), r_d (T, J, 3), r_w (T, J) normalised weights
    of r_d, r_den (T,) ``sum_j r_w |r_d|`` [m], r_term_pts (T, P, 3) posed term_pts (P, 3) [m].
    lost (N,) int64: steps with a missing reference contact, updated in place. fps [1/s]: control rate.
    """
    nw, nj, nh = rows.size, d.shape[1], prev_hinge_qvel.shape[1]
    npt = term_pts.shape[0]
    k_pos, k_rot, k_vel, k_angvel, k_opos = reward[0], reward[1], reward[2], reward[3], reward[4]
    k_orot, k_ovel, k_oangvel, k_inter, min_sq = reward[5], reward[6], reward[7], reward[8], reward[9]
    k_contact, k_cdist, k_dof, k_obj, k_force = reward[10], reward[11], reward[12], reward[13], reward[14]
    for n in range(nw):
        t = rows[n]
        # r_h: key bodies
        e_pos = e_rot = e_vel = e_ang = e_dist = 0.0
        for b in range(nkey):
            e_pos += _sq3(
                body_pos[n, b, 0] - r_pos[t, b, 0],
                body_pos[n, b, 1] - r_pos[t, b, 1],
                body_pos[n, b, 2] - r_pos[t, b, 2],
            )
            e_rot += _angle(body_rot[n, b], r_rot[t, b])
            e_vel += _sq3(
                body_linvel[n, b, 0] - r_linvel[t, b, 0],
                body_linvel[n, b, 1] - r_linvel[t, b, 1],
                body_linvel[n, b, 2] - r_linvel[t, b, 2],
            )
            e_ang += _sq3(
                body_angvel[n, b, 0] - r_angvel[t, b, 0],
                body_angvel[n, b, 1] - r_angvel[t, b, 1],
                body_angvel[n, b, 2] - r_angvel[t, b, 2],
            )
        e = k_pos * (e_pos / nkey) + k_rot * (e_rot / nkey)
        if k_vel != 0.0:
            e = e + k_vel * (e_vel / nkey)
        if k_angvel != 0.0:
            e = e + k_angvel * (e_ang / nkey)
        r_body = np.exp(-e)
        # r_o: object
        e = (
            k_opos
            * _sq3(obj_pos[n, 0] - r_obj_pos[t, 0], obj_pos[n, 1] - r_obj_pos[t, 1], obj_pos[n, 2] - r_obj_pos[t, 2])
            + k_orot * _angle(obj_rot[n], r_obj_rot[t])
            + k_ovel
            * _sq3(
                obj_linvel[n, 0] - r_obj_linvel[t, 0],
                obj_linvel[n, 1] - r_obj_linvel[t, 1],
                obj_linvel[n, 2] - r_obj_linvel[t, 2],
            )
            + k_oangvel
            * _sq3(
                obj_angvel[n, 0] - r_obj_angvel[t, 0],
                obj_angvel[n, 1] - r_obj_angvel[t, 1],
                obj_angvel[n, 2] - r_obj_angvel[t, 2],
            )
        )
        r_obj = np.exp(-e)
        # r_c: hands with reference contact; contact-loss counter
        r_contact = 1.0
        missing = False
        for h in range(2):
            if r_c[t, h] > 0.5:
                per = 0.5 * (1.0 + np.exp(-k_contact * (1.0 - c[n, h])))
                r_contact *= per * np.exp(-k_cdist * max(0.0, hand_dist[n, h] - r_hand_dist[t, h]))
                missing = missing or c[n, h] < 0.5
        lost[n] = lost[n] + 1 if missing else 0
        # r_d and the interaction ratio
        w_sum = w_err = ref_err = ratio_num = 0.0
        for j in range(nj):
            w_sum += 1.0 / max(_sq3(d[n, j, 0], d[n, j, 1], d[n, j, 2]), min_sq)
        for j in range(nj):
            err = _sq3(d[n, j, 0] - r_d[t, j, 0], d[n, j, 1] - r_d[t, j, 1], d[n, j, 2] - r_d[t, j, 2])
            w_err += (1.0 / max(_sq3(d[n, j, 0], d[n, j, 1], d[n, j, 2]), min_sq) / w_sum) * err
            ref_err += r_w[t, j] * err
            ratio_num += r_w[t, j] * np.sqrt(err)
        r_inter = np.exp(-k_inter * (0.5 * (w_err + ref_err)))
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
        r_energy = np.exp(-(k_dof * (dof / nh) + k_obj * (acc + angacc) + k_force * force_sum_n[n] ** 2))
        terms[n, 0], terms[n, 1], terms[n, 2], terms[n, 3], terms[n, 4] = r_body, r_obj, r_contact, r_inter, r_energy
        terms[n, 5] = r_body * r_obj * r_contact * r_inter * r_energy
        # terminations
        flags[n, 0] = enabled[0] and body_pos[n, 0, 2] < limits[0]
        if enabled[1]:
            e_dist = 0.0
            for b in range(nkey):
                e_dist += np.sqrt(
                    _sq3(
                        body_pos[n, b, 0] - r_pos[t, b, 0],
                        body_pos[n, b, 1] - r_pos[t, b, 1],
                        body_pos[n, b, 2] - r_pos[t, b, 2],
                    )
                )
            flags[n, 1] = e_dist / nkey > limits[1]
        else:
            flags[n, 1] = False
        if enabled[2]:
            e_dist = 0.0
            for p in range(npt):
                px, py, pz = term_pts[p, 0], term_pts[p, 1], term_pts[p, 2]
                x = px * obj_rot[n, 0, 0] + py * obj_rot[n, 0, 1] + pz * obj_rot[n, 0, 2] + obj_pos[n, 0]
                y = px * obj_rot[n, 1, 0] + py * obj_rot[n, 1, 1] + pz * obj_rot[n, 1, 2] + obj_pos[n, 1]
                z = px * obj_rot[n, 2, 0] + py * obj_rot[n, 2, 1] + pz * obj_rot[n, 2, 2] + obj_pos[n, 2]
                e_dist += np.sqrt(_sq3(x - r_term_pts[t, p, 0], y - r_term_pts[t, p, 1], z - r_term_pts[t, p, 2]))
            flags[n, 2] = e_dist / npt > limits[2]
        else:
            flags[n, 2] = False
        flags[n, 3] = enabled[3] and ratio_num / max(r_den[t], limits[4]) > limits[3]
        flags[n, 4] = enabled[4] and lost[n] > limits[5]
