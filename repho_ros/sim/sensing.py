"""What the environment reads from its worlds after a step or reset: kinematics, d_t, contacts."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from repho_ros.sim.kinematics import norm_last, state_from_fields


@dataclass
class Sensed:
    """Per-world quantities (leading dim N; J = observed joints).

    body_pos (N, J, 3), body_rot (N, J, 3, 3), body_linvel / body_angvel (N, J, 3) of the observed
    joints (the key bodies are the first 22; the pelvis is first), obj_pos (N, 3),
    obj_rot (N, 3, 3), obj_linvel / obj_angvel (N, 3): world frame. d (N, J, 3): observed joint to
    nearest object point [m]. hand_dist (N, 2) [m]. hand_force_n (N, 2): hand-object net force norms
    [N]. c (N, 2): ``hand_force_n > contact_force_n``. force_sum_n (N,): left + right + rest-of-body
    force norms [N]. obj_on_floor (N,): 1 when the object touches the floor.
    """

    body_pos: np.ndarray
    body_rot: np.ndarray
    body_linvel: np.ndarray
    body_angvel: np.ndarray
    obj_pos: np.ndarray
    obj_rot: np.ndarray
    obj_linvel: np.ndarray
    obj_angvel: np.ndarray
    d: np.ndarray
    hand_dist: np.ndarray
    hand_force_n: np.ndarray
    c: np.ndarray
    force_sum_n: np.ndarray
    obj_on_floor: np.ndarray

    def assign(self, ids: np.ndarray, other: "Sensed") -> None:
        """Overwrite worlds ``ids`` with ``other`` (whose rows are those worlds)."""
        for f in fields(self):
            getattr(self, f.name)[ids] = getattr(other, f.name)


def sense(env, ids: np.ndarray | None) -> Sensed:
    """Read worlds ``ids`` (None: all) of ``env.worlds`` into a :class:`Sensed`."""
    w, hoi = env.worlds, env.hoi
    sel = slice(None) if ids is None else ids
    st = state_from_fields(hoi, w.xpos[sel], w.xmat[sel], w.cvel[sel], w.subtree_com[sel], env._obs_j)
    d = env._query.vectors(st.body_pos, st.obj_pos, st.obj_rot)
    dist = norm_last(d)
    left, right = env._hands
    hand_dist = np.stack([dist[:, left].min(-1), dist[:, right].min(-1)], -1)
    sd = w.sensordata[sel]
    f_l, f_r, f_h = (sd[:, hoi.sensor[k]][:, 1:4] for k in ("lhand_obj", "rhand_obj", "human_obj"))
    hand_force = np.stack([norm_last(f_l), norm_last(f_r)], -1)
    force_sum = hand_force.sum(-1) + norm_last(f_h - f_l - f_r)
    floor = (sd[:, hoi.sensor["obj_floor"]][:, 0] > 0).astype(np.float64)
    return Sensed(st.body_pos, st.body_rot, st.body_linvel, st.body_angvel, st.obj_pos, st.obj_rot, st.obj_linvel,
                  st.obj_angvel, d, hand_dist, hand_force, (hand_force > env.cfg.contact_force_n).astype(np.float64),
                  force_sum, floor)
