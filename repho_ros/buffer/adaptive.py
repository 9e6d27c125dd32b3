"""The adaptive buffer (paper Sec. 3.4-3.5): start-frame statistics, sampling and kinematic updates.

It knows frames, directions, rollout lengths, rewards and physical states; nothing about the
simulator. Frame indices are forward-time (see ``records.py``).

Sampling, per direction ``d`` with valid start frames ``S_d`` (frames with at least one step left):

* **Traverse RSI** (first ``traverse_passes`` passes): frames are drawn without replacement from
  shuffled permutations of ``S_d``, so after ``k`` passes every frame was a start exactly ``k`` times.
* **Adaptive**: with ``rho_t`` the EMA of the normalised rollout length from frame ``t``
  (``length / min(max_episode_steps, frames left)``, in [0, 1]),
  ``p_t = (1 - w) / |S_d| + w * rho_t^sharpness / sum(rho^sharpness)``, where the mixing weight ``w``
  ramps linearly from 0 to ``1 - floor`` over ``ramp_rollouts`` rollouts after the traverse phase.
  Every frame keeps at least ``floor / |S_d|``, so no frame starves.
  With ``adaptive_sampling=False`` sampling stays uniform (i.i.d.) after the traverse phase.

Kinematic updates: a state visited ``k`` steps into an episode of ``L`` steps scores
``score = min(1, (L - k) / min(max_episode_steps, frames left after it)) * mean(reward[k+1 : k+1+reward_window])``.
States closer than ``skip_first_steps`` to the start or ``skip_last_steps`` to a failure are not
used (they are the settling transient and the collapse). A frame's stored state is replaced only
by a strictly better score that also exceeds ``min_update_score``. Scores decay by
``score_decay`` per reported batch so a much-improved policy can refresh old states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.buffer.records import DIRECTIONS, RolloutRecord
from repho_ros.config import doc_field

UPDATE_MODES = ("off", "init", "init_target")


@dataclass
class BufferConfig:
    """Adaptive sampling and kinematic-update settings (Table 3 switches included)."""

    adaptive_sampling: bool = doc_field(True, "after Traverse RSI, favour frames with long rollouts (False: uniform)")
    traverse_passes: int = doc_field(2, "Traverse RSI passes: each frame is a start this many times first")
    floor: float = doc_field(0.1, "share of the start distribution kept uniform, so no frame starves")
    sharpness: float = doc_field(2.0, "exponent on the normalised rollout length in the adaptive weights")
    ramp_rollouts: int = doc_field(2000, "rollouts over which the adaptive weight ramps in after traversal")
    length_ema: float = doc_field(0.3, "EMA rate of the per-frame normalised rollout length")
    kinematic_updates: str = doc_field("init_target", "off | init (start states only) | init_target (also tracking targets)")
    min_update_score: float = doc_field(0.5, "a state must score above this to update a frame")
    max_update_root_offset_m: float = doc_field(0.0, "a state whose pelvis is farther than this from the input "
                                                "frame's is not stored (a correction of noise, not another motion) [m]; "
                                                "0 = no check (the default: 0.1 and 0.2 lowered lift_box's SR-F)")
    max_update_object_offset_m: float = doc_field(0.0, "the same for the object position [m]; 0 = no check")
    reward_window: int = doc_field(10, "steps of reward averaged into a state's score")
    skip_first_steps: int = doc_field(5, "states this close to the episode start are not stored")
    skip_last_steps: int = doc_field(10, "states this close to a failure are not stored")
    min_rollout_steps: int = doc_field(15, "episodes shorter than this update nothing")
    score_decay: float = doc_field(0.002, "relative decay of stored scores per reported batch")
    max_episode_steps: int = doc_field(300, "episode time-out used to normalise lengths [control steps]; a copy of "
                                       "EnvConfig.max_episode_steps (set there: load_refine_config and Refiner copy it)")


class AdaptiveBuffer:
    """Per-frame, per-direction rollout statistics, start sampling and updated kinematic frames.

    Args:
        num_frames: T, frames in the sequence.
        cfg: settings.
        directions: directions that sample from this buffer.
        anchor_qpos: optional (T, nq) input states; a state whose pelvis (xyz at qpos column
            ``root_column``) or object (``object_column``) is farther from its input frame's than
            ``cfg.max_update_root_offset_m`` / ``max_update_object_offset_m`` never updates it.
    """

    def __init__(self, num_frames: int, cfg: BufferConfig | None = None, directions: tuple[str, ...] = DIRECTIONS,
                 anchor_qpos: np.ndarray | None = None, root_column: int | None = None,
                 object_column: int | None = None):
        if num_frames < 2:
            raise ValueError(f"a buffer needs at least 2 frames, got {num_frames}")
        self.cfg = cfg or BufferConfig()
        if self.cfg.kinematic_updates not in UPDATE_MODES:
            raise ValueError(f"kinematic_updates must be one of {UPDATE_MODES}, got {self.cfg.kinematic_updates!r}")
        self.num_frames = int(num_frames)
        self.directions = tuple(directions)
        t = self.num_frames
        self.rho = {d: np.zeros(t) for d in self.directions}
        self.start_counts = {d: np.zeros(t, np.int64) for d in self.directions}
        self.report_counts = {d: np.zeros(t, np.int64) for d in self.directions}
        self.rollouts_after_traverse = {d: 0 for d in self.directions}
        self._queue = {d: np.zeros(0, np.int64) for d in self.directions}
        self._passes_drawn = {d: 0 for d in self.directions}
        self.score = np.zeros(t)
        self.updated = np.zeros(t, bool)
        self.update_source = np.full(t, -1, np.int8)  # direction index that wrote the state
        self.qpos: np.ndarray | None = None
        self.qvel: np.ndarray | None = None
        self.num_reports = 0
        self.anchor_qpos = None if anchor_qpos is None else np.asarray(anchor_qpos, np.float64)
        self.anchor_limits = tuple((int(c), lim) for c, lim in ((root_column, self.cfg.max_update_root_offset_m),
                                                                (object_column, self.cfg.max_update_object_offset_m))
                                   if c is not None and lim > 0)
        if self.anchor_qpos is not None and len(self.anchor_qpos) != t:
            raise ValueError(f"anchor_qpos has {len(self.anchor_qpos)} frames, the buffer {t}")

    # ------------------------------------------------------------------ sampling
    def start_frames(self, direction: str) -> np.ndarray:
        """Frames a rollout in ``direction`` may start from (at least one step left)."""
        return np.arange(0, self.num_frames - 1) if direction == "forward" else np.arange(1, self.num_frames)

    def frames_left(self, direction: str, frames: np.ndarray) -> np.ndarray:
        """Steps available after each frame in ``direction`` (clip end), capped by the time-out."""
        frames = np.asarray(frames)
        left = (self.num_frames - 1 - frames) if direction == "forward" else frames
        return np.minimum(left, self.cfg.max_episode_steps)

    def in_traverse(self, direction: str) -> bool:
        """True while Traverse RSI passes are still being drawn."""
        return self._passes_drawn[direction] < self.cfg.traverse_passes or len(self._queue[direction]) > 0

    def probabilities(self, direction: str) -> np.ndarray:
        """(T,) current start distribution for ``direction`` (0 on frames it cannot start from)."""
        frames = self.start_frames(direction)
        p = np.zeros(self.num_frames)
        uniform = np.full(len(frames), 1.0 / len(frames))
        if self.in_traverse(direction) or not self.cfg.adaptive_sampling:
            p[frames] = uniform
            return p
        w = self._adaptive_weight(direction)
        rho = np.clip(self.rho[direction][frames], 0.0, 1.0) ** self.cfg.sharpness
        adaptive = rho / rho.sum() if rho.sum() > 0 else uniform
        p[frames] = (1.0 - w) * uniform + w * adaptive
        return p

    def _adaptive_weight(self, direction: str) -> float:
        ramp = max(self.cfg.ramp_rollouts, 1)
        return (1.0 - self.cfg.floor) * min(1.0, self.rollouts_after_traverse[direction] / ramp)

    def sample_starts(self, direction: str, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` start frames (forward-time indices) for ``direction``."""
        out = np.empty(n, np.int64)
        filled = 0
        while filled < n and self.in_traverse(direction):
            if len(self._queue[direction]) == 0:
                self._queue[direction] = rng.permutation(self.start_frames(direction))
                self._passes_drawn[direction] += 1
            take = min(n - filled, len(self._queue[direction]))
            out[filled:filled + take] = self._queue[direction][:take]
            self._queue[direction] = self._queue[direction][take:]
            filled += take
        if filled < n:
            p = self.probabilities(direction)
            out[filled:] = rng.choice(self.num_frames, size=n - filled, p=p)
        np.add.at(self.start_counts[direction], out, 1)
        return out

    def initial_states(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Updated states to start from: ``(has (n,), qpos (n, nq), qvel (n, nv))``; None arrays if none."""
        frames = np.asarray(frames, np.int64)
        if self.cfg.kinematic_updates == "off" or self.qpos is None:
            return np.zeros(len(frames), bool), None, None
        return self.updated[frames].copy(), self.qpos[frames].copy(), self.qvel[frames].copy()

    # ------------------------------------------------------------------ reports
    def report(self, records: list[RolloutRecord]) -> int:
        """Fold finished episodes into the statistics; returns how many frames got a new state."""
        if self.cfg.score_decay > 0:
            self.score *= 1.0 - self.cfg.score_decay
        changed = 0
        for rec in records:
            d = rec.direction
            if d not in self.directions:
                raise ValueError(f"record direction {d!r} not served by this buffer {self.directions}")
            start = int(rec.start_frame)
            possible = max(int(self.frames_left(d, [start])[0]), 1)
            ratio = 1.0 if not rec.terminated else min(1.0, rec.length / possible)
            self.report_counts[d][start] += 1
            a = 1.0 if self.report_counts[d][start] == 1 else self.cfg.length_ema
            self.rho[d][start] = (1 - a) * self.rho[d][start] + a * ratio
            if not self.in_traverse(d):
                self.rollouts_after_traverse[d] += 1
            if self.cfg.kinematic_updates != "off":
                changed += self._update_states(rec)
        self.num_reports += 1
        return changed

    def state_scores(self, rec: RolloutRecord) -> np.ndarray:
        """(L+1,) score of each state of ``rec`` (-1 where it may not be used)."""
        cfg = self.cfg
        steps = rec.length
        scores = np.full(steps + 1, -1.0)
        if steps < cfg.min_rollout_steps:
            return scores
        k = np.arange(steps + 1)
        remaining = steps - k
        left = np.maximum(self.frames_left(rec.direction, rec.frames), 1)
        if rec.terminated:
            length_term = np.minimum(1.0, remaining / left)
        else:  # a time-out or the clip end: the rollout went on successfully
            length_term = np.ones(steps + 1)
        reward = np.asarray(rec.reward, float)
        csum = np.concatenate([[0.0], np.cumsum(reward)])
        hi = np.minimum(k + 1 + cfg.reward_window, steps + 1)
        lo = np.minimum(k + 1, steps + 1)
        count = hi - lo
        mean_r = np.where(count > 0, (csum[hi] - csum[lo]) / np.maximum(count, 1), reward[np.minimum(k, steps)])
        usable = k >= cfg.skip_first_steps
        if rec.terminated:
            usable &= remaining >= cfg.skip_last_steps
        scores[usable] = (length_term * mean_r)[usable]
        return scores

    def _update_states(self, rec: RolloutRecord) -> int:
        scores = self.state_scores(rec)
        if self.qpos is None:
            self.qpos = np.zeros((self.num_frames, rec.qpos.shape[1]))
            self.qvel = np.zeros((self.num_frames, rec.qvel.shape[1]))
        frames = np.asarray(rec.frames, np.int64)
        better = (scores > self.cfg.min_update_score) & (scores > self.score[frames]) & self._near_input(rec.qpos, frames)
        idx = np.nonzero(better)[0]
        if len(idx) == 0:
            return 0
        f = frames[idx]
        self.score[f] = scores[idx]
        self.qpos[f] = rec.qpos[idx]
        self.qvel[f] = rec.qvel[idx]
        self.updated[f] = True
        self.update_source[f] = DIRECTIONS.index(rec.direction)
        return int(len(idx))

    def _near_input(self, qpos: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """(L+1,) whether each state's pelvis and object positions (xyz from qpos columns ``root_column``
        and ``object_column``) are within their limits of the input frame's; all True without an anchor."""
        ok = np.ones(len(frames), bool)
        if self.anchor_qpos is None:
            return ok
        for c, limit in self.anchor_limits:
            ok &= np.linalg.norm(qpos[:, c:c + 3] - self.anchor_qpos[frames, c:c + 3], axis=1) <= limit
        return ok

    def updated_states(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]:
        """``(mask (T,), qpos (T, nq), qvel (T, nv), score (T,))`` of the updated kinematic frames."""
        return self.updated.copy(), None if self.qpos is None else self.qpos.copy(), \
            None if self.qvel is None else self.qvel.copy(), self.score.copy()

    def coverage(self) -> float:
        """Fraction of frames holding an updated state."""
        return float(self.updated.mean())

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, np.ndarray]:
        """All statistics and states as numpy arrays (npz- and message-friendly)."""
        out: dict[str, np.ndarray] = {
            "num_frames": np.array(self.num_frames), "num_reports": np.array(self.num_reports),
            "directions": np.array(",".join(self.directions)),
            "score": self.score, "updated": self.updated, "update_source": self.update_source,
        }
        for d in self.directions:
            out[f"{d}/rho"] = self.rho[d]
            out[f"{d}/start_counts"] = self.start_counts[d]
            out[f"{d}/report_counts"] = self.report_counts[d]
            out[f"{d}/queue"] = self._queue[d]
            out[f"{d}/progress"] = np.array([self._passes_drawn[d], self.rollouts_after_traverse[d]])
        if self.qpos is not None:
            out["qpos"], out["qvel"] = self.qpos, self.qvel
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state_dict` (the frame count must match)."""
        if int(state["num_frames"]) != self.num_frames:
            raise ValueError(f"buffer state has {int(state['num_frames'])} frames, expected {self.num_frames}")
        self.num_reports = int(state["num_reports"])
        self.score = np.array(state["score"], float)
        self.updated = np.array(state["updated"], bool)
        self.update_source = np.array(state["update_source"], np.int8)
        for d in self.directions:
            if f"{d}/rho" in state:
                self.rho[d] = np.array(state[f"{d}/rho"], float)
                self.start_counts[d] = np.array(state[f"{d}/start_counts"], np.int64)
                self.report_counts[d] = np.array(state[f"{d}/report_counts"], np.int64)
                self._queue[d] = np.array(state[f"{d}/queue"], np.int64)
                self._passes_drawn[d], self.rollouts_after_traverse[d] = (int(x) for x in state[f"{d}/progress"])
        self.qpos = np.array(state["qpos"], float) if "qpos" in state else None
        self.qvel = np.array(state["qvel"], float) if "qvel" in state else None

    def plot(self, path: str, fps: float = 30.0) -> str:
        """Write a PNG of start probabilities, rollout lengths and update coverage per frame."""
        from repho_ros.buffer.plotting import plot_buffer

        return plot_buffer(self, path, fps)
