"""Start-state slots (physical state initialisation): a few simulated states per frame to reset from.

Frame ``t`` has ``K`` slots. Slot 0 is the original input frame: it is not stored here (the caller
holds the input), its score is fixed at 1 and it is never replaced or decayed, so the original is
always among the starts. Slots ``1..K-1`` hold simulated states; a candidate state replaces the
lowest-scored of them when its score is above ``min_score`` and above that slot's score. A start at
frame ``t`` picks slot ``k`` with probability ``score[t, k] / sum(score[t])``. Stored scores decay
by a factor per reported batch, so a better policy's states can take their place later.

The slots never change what is tracked: tracking targets live in ``targets.py``.
"""

from __future__ import annotations

import numpy as np


class StartSlots:
    """``K`` start slots for each of ``T`` frames.

    Attributes:
        score: (T, K) slot scores in [0, 1]; column 0 (the original) is always 1, empty slots 0.
        qpos: (T, K-1, nq) and qvel: (T, K-1, nv) states of slots 1..K-1 (None until the first write).
    """

    def __init__(self, num_frames: int, num_slots: int):
        if num_slots < 1:
            raise ValueError(f"start_slots must be >= 1 (slot 0 is the original), got {num_slots}")
        self.num_frames, self.num_slots = int(num_frames), int(num_slots)
        self.score = np.zeros((self.num_frames, self.num_slots))
        self.score[:, 0] = 1.0
        self.qpos: np.ndarray | None = None
        self.qvel: np.ndarray | None = None

    def offer(
        self, frames: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, scores: np.ndarray, min_score: float
    ) -> int:
        """Offer states (n, nq), (n, nv) at distinct ``frames`` (n,) with ``scores`` (n,); returns how many
        were stored (each replaces its frame's lowest-scored simulated slot if it beats it)."""
        if self.num_slots < 2:
            return 0
        frames = np.asarray(frames, np.int64)
        if self.qpos is None:
            self.qpos = np.zeros((self.num_frames, self.num_slots - 1, qpos.shape[1]))
            self.qvel = np.zeros((self.num_frames, self.num_slots - 1, qvel.shape[1]))
        lowest = np.argmin(self.score[frames, 1:], axis=1)  # among the simulated slots
        current = self.score[frames, 1 + lowest]
        take = (scores > min_score) & (scores > current)
        if not take.any():
            return 0
        f, k = frames[take], lowest[take]
        self.score[f, 1 + k] = scores[take]
        self.qpos[f, k] = qpos[take]
        self.qvel[f, k] = qvel[take]
        return int(take.sum())

    def decay(self, rate: float) -> None:
        """Multiply the simulated slots' scores by ``1 - rate`` (the original's stays 1)."""
        if rate > 0:
            self.score[:, 1:] *= 1.0 - rate

    def sample(
        self, frames: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Pick a slot per frame (probability proportional to its score): ``(slot (n,), qpos (n, nq), qvel
        (n, nv))``; rows with slot 0 hold zeros (the caller uses the original), None arrays if nothing is stored."""
        frames = np.asarray(frames, np.int64)
        p = self.score[frames]
        cdf = np.cumsum(p, axis=1)
        u = rng.random(len(frames)) * cdf[:, -1]
        slot = np.minimum((cdf <= u[:, None]).sum(1), self.num_slots - 1)
        if self.qpos is None:
            return np.zeros(len(frames), np.int64), None, None
        k = np.maximum(slot - 1, 0)
        q, v = self.qpos[frames, k], self.qvel[frames, k]
        q[slot == 0], v[slot == 0] = 0.0, 0.0
        return slot, q, v

    def best(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The highest-scored simulated slot per frame: ``(has (n,), qpos (n, nq), qvel (n, nv))``."""
        frames = np.asarray(frames, np.int64)
        if self.qpos is None or self.num_slots < 2:
            return np.zeros(len(frames), bool), None, None
        k = np.argmax(self.score[frames, 1:], axis=1)
        has = self.score[frames, 1 + k] > 0
        return has, self.qpos[frames, k].copy(), self.qvel[frames, k].copy()

    def filled(self) -> np.ndarray:
        """(T,) True where some simulated slot holds a state."""
        return (self.score[:, 1:] > 0).any(1) if self.num_slots > 1 else np.zeros(self.num_frames, bool)

    def state_dict(self) -> dict[str, np.ndarray]:
        out = {"slots/score": self.score.copy()}
        if self.qpos is not None:
            out["slots/qpos"], out["slots/qvel"] = self.qpos.copy(), self.qvel.copy()
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        score = np.array(state["slots/score"], float)
        if score.shape != self.score.shape:
            raise ValueError(f"slot scores have shape {score.shape}, expected {self.score.shape}")
        self.score = score
        self.qpos = np.array(state["slots/qpos"], float) if "slots/qpos" in state else None
        self.qvel = np.array(state["slots/qvel"], float) if "slots/qvel" in state else None
