"""Which clips a pretraining round trains on: drawn by how often they fail (PHC's hard-negative mining).

Every clip keeps a running failure rate ``f`` in [0, 1]: 1 before its first reading (an unseen clip is
as urgent as a failing one), then ``f <- (1 - a) f + a x`` for each reading ``x`` (``a`` =
``failure_decay``; the first reading replaces the 1). A round draws ``k`` distinct clips with probabilities

    p = (1 - u) * max(f, floor) / sum(max(f, floor)) + u / N

(``u`` = ``uniform_share``, ``N`` clips), so mastered clips are still seen now and then.
"""

from __future__ import annotations

import numpy as np


class FailureSampler:
    """Failure-weighted draws of clips.

    Args:
        num_clips: N.
        uniform_share: u, the share of the probability spread evenly, in [0, 1].
        floor: least failure weight.
        decay: a, the weight of the newest reading.
    """

    def __init__(self, num_clips: int, uniform_share: float = 0.2, floor: float = 0.05, decay: float = 0.5):
        self.num_clips = int(num_clips)
        self.uniform_share, self.floor, self.decay = float(uniform_share), float(floor), float(decay)
        self.failure = np.ones(self.num_clips)  # (N,) running failure rate
        self.readings = np.zeros(self.num_clips, np.int64)  # (N,) readings folded in
        self.draws = np.zeros(self.num_clips, np.int64)  # (N,) rounds each clip was drawn for

    def probabilities(self) -> np.ndarray:
        """(N,) draw probabilities, summing to 1."""
        w = np.maximum(self.failure, self.floor)
        return (1.0 - self.uniform_share) * w / w.sum() + self.uniform_share / self.num_clips

    def choose(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """``min(k, N)`` distinct clip indices, drawn with :meth:`probabilities`, in drawing order."""
        k = min(int(k), self.num_clips)
        picked = rng.choice(self.num_clips, size=k, replace=False, p=self.probabilities())
        np.add.at(self.draws, picked, 1)
        return picked

    def report(self, clip: int, failure: float) -> None:
        """Fold the reading ``failure`` in [0, 1] of clip ``clip`` into its running rate."""
        x = float(np.clip(failure, 0.0, 1.0))
        self.failure[clip] = x if self.readings[clip] == 0 else (1 - self.decay) * self.failure[clip] + self.decay * x
        self.readings[clip] += 1

    def state_dict(self) -> dict:
        return {"failure": self.failure.copy(), "readings": self.readings.copy(), "draws": self.draws.copy()}

    def load_state_dict(self, state: dict) -> None:
        if len(state["failure"]) != self.num_clips:
            raise ValueError(f"sampler state has {len(state['failure'])} clips, the corpus {self.num_clips}")
        self.failure = np.array(state["failure"], float)
        self.readings = np.array(state["readings"], np.int64)
        self.draws = np.array(state["draws"], np.int64)
