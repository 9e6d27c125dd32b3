"""N MuJoCo worlds of one HOI model stepped together on a thread pool (``mujoco.batch.Batch``).

The batch keeps one MjData per world (``persistent``) and runs the worlds on ``nthread`` threads
(MuJoCo releases the GIL); results are bit-identical for any thread count. After :meth:`step` the
position/velocity-dependent fields (xpos, xmat, cvel, subtree_com) describe the new state; the
contact-force sensors describe the last substep (as after ``mj_step``).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import batch as mjbatch
from numba import njit


class Worlds:
    """A batch of worlds with state read/write, stepping and instability detection.

    Args:
        hoi: the HOIModel.
        num_worlds: N.
        num_threads: physics threads (0 = all cores).
        max_abs_qvel: a world whose |qvel| exceeds this after a step is reported unstable.
    """

    def __init__(self, hoi, num_worlds: int, num_threads: int = 0, max_abs_qvel: float = 200.0):
        self.hoi = hoi
        self.n = int(num_worlds)
        nthread = int(num_threads) if num_threads > 0 else (os.cpu_count() or 1)
        self.batch = mjbatch.Batch(hoi.model, self.n, min(nthread, self.n), persistent=True)
        b = self.batch
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.warmstart, self.time = b.bind("qacc_warmstart"), b.bind("time")
        self.xpos, self.xmat, self.cvel = b.bind("xpos"), b.bind("xmat"), b.bind("cvel")
        self.subtree_com, self.sensordata, self.qacc = b.bind("subtree_com"), b.bind("sensordata"), b.bind("qacc")
        self.max_abs_qvel = float(max_abs_qvel)
        self._warn_count = self._warnings()

    @property
    def nthread(self) -> int:
        return int(self.batch.nthread)

    def _warnings(self) -> np.ndarray:
        return np.asarray(self.batch.warning)[:, :, 1].sum(axis=1).copy()

    def set_state(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray) -> None:
        """Put worlds ``ids`` (n,) into states qpos (n, nq), qvel (n, nv) with controls (n, nu); runs mj_forward."""
        ids = np.asarray(ids, np.int64)
        if ids.size == 0:
            return
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.ctrl[ids] = ctrl
        self.warmstart[ids] = 0.0
        self.time[ids] = 0.0
        try:
            self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_ACC.value)
        except mjbatch.SimulationError:
            pass  # reported by the next step's stability check
        self._warn_count[ids] = self._warnings()[ids]

    def step(self, ctrl: np.ndarray, nstep: int) -> np.ndarray:
        """Apply controls (N, nu) for ``nstep`` substeps in every world; return (N,) bool unstable flags.

        A world is unstable when MuJoCo raised or warned in it (e.g. it reset itself after a bad
        qacc), or its qpos/qvel/qacc is non-finite, or any |qvel| exceeds ``max_abs_qvel``.
        """
        self.ctrl[:] = ctrl
        bad = np.zeros(self.n, bool)
        try:
            self.batch.step(nstep=int(nstep), stage=mujoco.mjtStage.mjSTAGE_VEL.value)
        except mjbatch.SimulationError as exc:
            bad[np.asarray(exc.ids, np.int64)] = True
        warn = self._warnings()
        bad |= warn > self._warn_count
        self._warn_count = warn
        _flag_unstable(self.qpos, self.qvel, self.qacc, self.max_abs_qvel, bad)
        return bad

    def sensor(self, name: str) -> np.ndarray:
        """(N, dim) sensordata block of a named contact sensor of the model."""
        return self.sensordata[:, self.hoi.sensor[name]]


def unstable_numpy(qpos: np.ndarray, qvel: np.ndarray, qacc: np.ndarray, max_abs_qvel: float) -> np.ndarray:
    """(N,) bool: non-finite qpos (N, nq) or qacc (N, nv), or qvel (N, nv) non-finite or above max_abs_qvel."""
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(qpos).all(1) | ~np.isfinite(qvel).all(1) | ~np.isfinite(qacc).all(1)
        return bad | ~(np.abs(qvel) <= max_abs_qvel).all(1)


@njit(cache=True)
def _flag_unstable(qpos, qvel, qacc, max_abs_qvel, bad):
    """Set ``bad`` (N,) where :func:`unstable_numpy` is True (compiled; one pass over the live state)."""
    for n in range(qpos.shape[0]):
        ok = True
        for i in range(qpos.shape[1]):
            ok &= np.isfinite(qpos[n, i])
        for i in range(qvel.shape[1]):
            ok &= abs(qvel[n, i]) <= max_abs_qvel and np.isfinite(qacc[n, i])
        if not ok:
            bad[n] = True
