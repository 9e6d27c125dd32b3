"""Per-world episode recording into :class:`repho_ros.buffer.records.RolloutRecord` (forward time)."""

from __future__ import annotations

from collections import deque

import numpy as np

from repho_ros.buffer.records import RolloutRecord


class EpisodeRecorder:
    """Preallocated per-world buffers of visited states; finished episodes become records.

    States are stored as given: forward-time frames, qpos and forward-time qvel.

    Args:
        num_worlds: N. max_len: most states per episode (reset state included).
        nq, nv: state sizes. direction: recorded on each record. max_pending_states: cap on the
            states held in finished records (the oldest records are dropped beyond it).
    """

    def __init__(self, num_worlds: int, max_len: int, nq: int, nv: int, direction: str, max_pending_states: int):
        self.direction = direction
        self.max_len = int(max_len)
        self.frames = np.zeros((num_worlds, self.max_len), np.int64)
        self.qpos = np.zeros((num_worlds, self.max_len, nq))
        self.qvel = np.zeros((num_worlds, self.max_len, nv))
        self.reward = np.zeros((num_worlds, self.max_len))
        self.length = np.zeros(num_worlds, np.int64)
        self.finished: deque[RolloutRecord] = deque()
        self.pending_states = 0
        self.max_pending_states = int(max_pending_states)
        self.dropped = 0

    def start(self, ids: np.ndarray, frames: np.ndarray, qpos: np.ndarray, qvel_fwd: np.ndarray) -> None:
        """Begin episodes of worlds ``ids`` at forward-time ``frames`` with their reset states."""
        self.frames[ids, 0] = frames
        self.qpos[ids, 0] = qpos
        self.qvel[ids, 0] = qvel_fwd
        self.reward[ids, 0] = 0.0
        self.length[ids] = 1

    def append(
        self, ids: np.ndarray, frames: np.ndarray, qpos: np.ndarray, qvel_fwd: np.ndarray, reward: np.ndarray
    ) -> None:
        """Add one state per world ``ids`` (full buffers keep their last slot overwritten)."""
        k = np.minimum(self.length[ids], self.max_len - 1)
        self.frames[ids, k] = frames
        self.qpos[ids, k] = qpos
        self.qvel[ids, k] = qvel_fwd
        self.reward[ids, k] = reward
        self.length[ids] = k + 1

    def finish(self, ids: np.ndarray, terminated: np.ndarray) -> None:
        """Turn the episodes of worlds ``ids`` into records (episodes with no step are dropped)."""
        for i, term in zip(np.asarray(ids, np.int64), np.asarray(terminated, bool)):
            n = int(self.length[i])
            self.length[i] = 0
            if n < 2:
                continue
            self.finished.append(
                RolloutRecord(
                    self.direction,
                    int(self.frames[i, 0]),
                    self.frames[i, :n].copy(),
                    self.qpos[i, :n].copy(),
                    self.qvel[i, :n].copy(),
                    self.reward[i, :n].copy(),
                    bool(term),
                )
            )
            self.pending_states += n
        while self.pending_states > self.max_pending_states and self.finished:
            old = self.finished.popleft()
            self.pending_states -= len(old.frames)
            self.dropped += 1

    def pop(self) -> list[RolloutRecord]:
        """All finished records since the last call."""
        out = list(self.finished)
        self.finished.clear()
        self.pending_states = 0
        return out
