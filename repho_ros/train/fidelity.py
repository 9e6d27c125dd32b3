"""Fidelity of simulated states to the ORIGINAL input frames (the score of every kinematic update).

``fidelity = exp(-(body_pos * mean ||p - p_in||^2 + body_rot * mean angle(R, R_in)))
           * exp(-(obj_pos * ||p_o - p_o,in||^2 + obj_rot * angle(R_o, R_o,in)))``

over the key bodies, with the tracking reward's coefficients (``RewardConfig``: the r_h and r_o
pose terms without their velocity parts), against the input reference the refiner started from, never
against an updated one. 1 = the input frame itself.
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho_ros.body.skeleton import KEY_BODIES
from repho_ros.buffer.records import RolloutRecord
from repho_ros.sim.rewards import rotation_angle


class OriginalFidelity:
    """Scores states against a fixed (forward-time) input reference.

    Args:
        hoi: the HOIModel. original: the input :class:`~repho_ros.sim.reference.Reference` (forward).
        reward_cfg: ``RewardConfig`` whose pose coefficients weigh the errors.
    """

    def __init__(self, hoi, original, reward_cfg):
        key = list(KEY_BODIES)
        self._model, self._data = hoi.model, mujoco.MjData(hoi.model)
        self._key_ids = np.asarray(hoi.body_ids, np.int64)[key]
        self._obj_id = int(hoi.obj_body_id)
        self._ref = (original.body_pos[:, key], original.body_rot[:, key], original.obj_pos, original.obj_rot)
        self._c = (
            float(reward_cfg.body_pos),
            float(reward_cfg.body_rot),
            float(reward_cfg.obj_pos),
            float(reward_cfg.obj_rot),
        )

    def __call__(self, frames: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """(n,) fidelity in (0, 1] of states ``qpos`` (n, nq) at forward-time ``frames`` (n,)."""
        frames = np.asarray(frames, np.int64)
        n = len(frames)
        m, d = self._model, self._data
        xpos = np.empty((n, m.nbody, 3))
        xmat = np.empty((n, m.nbody, 9))
        for i in range(n):
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            xpos[i], xmat[i] = d.xpos, d.xmat
        pos, rot = xpos[:, self._key_ids], xmat[:, self._key_ids].reshape(n, -1, 3, 3)
        opos, orot = xpos[:, self._obj_id], xmat[:, self._obj_id].reshape(n, 3, 3)
        r_pos, r_rot, r_opos, r_orot = (a[frames] for a in self._ref)
        cp, cr, cop, cor = self._c
        e = (
            cp * ((pos - r_pos) ** 2).sum(-1).mean(-1)
            + cr * rotation_angle(rot, r_rot).mean(-1)
            + cop * ((opos - r_opos) ** 2).sum(-1)
            + cor * rotation_angle(orot, r_orot)
        )
        return np.exp(-e)

    def annotate(self, records: list[RolloutRecord], needed=None) -> None:
        """Set ``fidelity`` (L+1,) on every record, in one batched pass over all their states; with
        ``needed(rec) -> (L+1,) bool`` only those states are scored (the others get 0)."""
        if not records:
            return
        masks = [np.ones(len(r.frames), bool) if needed is None else np.asarray(needed(r), bool) for r in records]
        frames = np.concatenate([np.asarray(r.frames, np.int64)[m] for r, m in zip(records, masks)])
        qpos = np.concatenate([np.asarray(r.qpos, np.float64)[m] for r, m in zip(records, masks)])
        fid = self(frames, qpos) if len(frames) else np.zeros(0)
        pos = 0
        for r, m in zip(records, masks):
            n = int(m.sum())
            r.fidelity = np.zeros(len(r.frames))
            r.fidelity[m] = fid[pos : pos + n]
            pos += n
