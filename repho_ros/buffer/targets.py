"""Tracking targets updated by whole segments of single rollouts, scored against the original input.

The tracked target of frame ``t`` is ``blend(original[t], overlay[t], weight[t])`` (``blend.py``):
``weight`` 0 is the original input frame, 1 a simulated state. Only :meth:`TrackingTargets.propose`
changes it, and only with a contiguous segment of ONE rollout that ran to its end without a
termination (a time-out or the clip end; ``AdaptiveBuffer.completed``) or, with a survival horizon of
H steps (``BufferConfig.target_survival_horizon_steps``), of the states a rollout outlived by at least
H steps, so every spliced frame is a state the simulator really produced next to its neighbours, and
none is part of a collapse. Backward rollouts report forward-time frames and velocities, so a
segment the backward policy recovered becomes a forward target like any other.

Scores, all against the ORIGINAL input (never against the updated target, so the target cannot walk
away from the input by small steps):

* a rollout state ``s`` at frame ``t`` scores ``fidelity(s, original[t])`` (``RolloutRecord.fidelity``,
  in [0, 1]); it survived to the rollout's end (or H steps), so its survival term is 1;
* the current target of frame ``t`` scores ``target_fidelity[t] * survival[d, t]`` for a candidate of
  direction ``d``: its own fidelity to the original (1 for the original) times how much of the
  remaining horizon (the clip's end, or the next H steps) rollouts of direction ``d`` that tracked
  it through ``t`` survived (EMA per reported batch, :meth:`observe`). Per direction, because the
  horizon of a forward rollout lies after ``t`` and that of a backward one before it: a frame the
  forward policy tracks well keeps its target against forward segments even where backward rollouts
  still fail. With ``judge`` ``forward``, the forward direction's survival scores it against the
  segments of both directions.

A segment is the run of frames of one rollout (after its first ``skip_first_steps`` states) with the
largest total of ``candidate - current - margin``; it is accepted when that total is positive and
it covers at least ``min_segment_frames`` frames. So frames the original input already serves
(survival near 1) keep it, and a segment that is only slightly worse than the target (or only
slightly better, below the margin) changes nothing. The accepted segment is spliced with
:func:`~repho_ros.buffer.blend.ramp_weights`: over ``blend_frames`` frames at each inner end the target
moves to the segment in equal steps, so pose, velocity and object position stay continuous.
"""

from __future__ import annotations

import numpy as np

from repho_ros.buffer.blend import blend_qpos, blend_qvel, ramp_weights
from repho_ros.buffer.records import DIRECTIONS, RolloutRecord


def best_run(gain: np.ndarray) -> tuple[int, int, float]:
    """The contiguous run ``[i, j]`` of ``gain`` (n,) with the largest sum (Kadane): ``(i, j, sum)``."""
    best, best_i, best_j = -np.inf, 0, -1
    run, start = 0.0, 0
    for k, g in enumerate(gain):
        if run <= 0:
            run, start = g, k
        else:
            run += g
        if run > best:
            best, best_i, best_j = run, start, k
    return best_i, best_j, float(best)


class TrackingTargets:
    """The overlay of spliced segments on the original input, with its per-frame scores.

    Attributes:
        weight: (T,) share of the overlay in the tracked target (0 = the original input frame).
        qpos: (T, nq), qvel: (T, nv) overlay states (None until the first segment).
        fidelity: (T,) fidelity of the current target to the original input (1 = the original).
        survival: (2, T) per direction (``DIRECTIONS`` order), EMA of the share of the remaining horizon
            survived by rollouts through each frame.
        judge: the direction whose survival scores the current target against every segment (None: the
            segment's own direction).
        visits: (2, T) batches that observed each frame. version: accepted segments so far.
        focus_frame: the frame where the latest evaluation failed (-1: none known, or it reached the end).
        locked: (T,) frames no segment may change (a change of them was reverted, :meth:`revert`).
    """

    def __init__(self, num_frames: int, judge: str | None = None):
        t = int(num_frames)
        self.judge = judge
        self.num_frames = t
        self.weight = np.zeros(t)
        self.qpos: np.ndarray | None = None
        self.qvel: np.ndarray | None = None
        self.fidelity = np.ones(t)
        self.survival = np.ones((len(DIRECTIONS), t))
        self.visits = np.zeros((len(DIRECTIONS), t), np.int64)
        self.version = 0
        self.focus_frame = -1
        self.locked = np.zeros(t, bool)

    def open_frames(self, frames: np.ndarray, window_frames: int) -> np.ndarray:
        """(n,) whether each of ``frames`` (n,) is open to segments: not locked, and at most ``window_frames``
        from :attr:`focus_frame` (any distance for a window of 0; none while no failure frame is known)."""
        frames = np.asarray(frames, np.int64)
        open_ = ~self.locked[frames]
        if window_frames <= 0:
            return open_
        if self.focus_frame < 0:
            return np.zeros(len(frames), bool)
        return open_ & (np.abs(frames - self.focus_frame) <= window_frames)

    def scores(self, direction: str | None = None) -> np.ndarray:
        """(T,) score of the current target of each frame against the original input, for candidates of
        ``direction`` (None: with the mean survival of both directions)."""
        surv = self.survival.mean(0) if direction is None else self.survival[DIRECTIONS.index(direction)]
        return self.fidelity * surv

    def observe(self, frames: np.ndarray, survival: np.ndarray, ema: float, direction: str) -> None:
        """Fold one batch's survival shares (n,) of ``direction``'s rollouts at ``frames`` (n,) (repeats allowed)
        into that direction's EMA (the first batch that sees a frame sets it)."""
        frames = np.asarray(frames, np.int64)
        if frames.size == 0:
            return
        i = DIRECTIONS.index(direction)
        total = np.bincount(frames, weights=survival, minlength=self.num_frames)
        count = np.bincount(frames, minlength=self.num_frames)
        seen = count > 0
        mean = total[seen] / count[seen]
        a = np.where(self.visits[i, seen] == 0, 1.0, ema)
        self.survival[i, seen] = (1.0 - a) * self.survival[i, seen] + a * mean
        self.visits[i, seen] += 1

    def propose(
        self,
        rec: RolloutRecord,
        fidelity: np.ndarray,
        usable: np.ndarray,
        margin: float,
        min_frames: int,
        blend_frames: int,
    ) -> int:
        """Splice the best segment of ``rec`` if it beats the current target; returns the frames spliced.

        Args:
            rec: a finished rollout (forward-time frames, qpos, qvel).
            fidelity: (L+1,) each state's fidelity to the original input.
            usable: (L+1,) states that may be part of a segment.
            margin: per-frame score a segment must gain over the current target.
            min_frames: shortest segment accepted [frames].
            blend_frames: frames over which each inner end of the segment is blended in.
        """
        if not usable.any():
            return 0
        frames = np.asarray(rec.frames, np.int64)
        current = self.scores(self.judge or rec.direction)[frames]
        gain = np.where(usable, fidelity - current - margin, -np.inf)
        gain = np.where(np.isfinite(gain), gain, -1e9)  # never inside a segment
        i, j, total = best_run(gain)
        if total <= 0 or j - i + 1 < max(min_frames, 1):
            return 0
        idx = np.arange(i, j + 1)
        idx = idx[np.argsort(frames[idx])]  # forward time (a backward rollout visits frames downwards)
        f = frames[idx]
        first, last = int(f[0]), int(f[-1])
        u = ramp_weights(first, last, self.num_frames, blend_frames)
        if self.qpos is None:
            self.qpos = np.zeros((self.num_frames, rec.qpos.shape[1]))
            self.qvel = np.zeros((self.num_frames, rec.qvel.shape[1]))
        w_old = self.weight[f]
        w_new = 1.0 - (1.0 - u) * (1.0 - w_old)
        alpha = u / w_new  # overlay' = lerp(overlay, segment, alpha) keeps blend(original, overlay', w_new) exact
        seg_q, seg_v = np.asarray(rec.qpos, float)[idx], np.asarray(rec.qvel, float)[idx]
        had = w_old > 0
        new_q = np.where(had[:, None], blend_qpos(self.qpos[f], seg_q, alpha), seg_q)
        new_v = np.where(had[:, None], blend_qvel(self.qvel[f], seg_v, alpha), seg_v)
        self.qpos[f], self.qvel[f], self.weight[f] = new_q, new_v, w_new
        self.fidelity[f] = (1.0 - u) * self.fidelity[f] + u * fidelity[idx]
        self.survival[:, f] = (1.0 - u) * self.survival[:, f] + u * 1.0  # just survived; the EMA takes over
        self.version += 1
        return int(len(f))

    def revert(self, state: dict[str, np.ndarray]) -> int:
        """Return to an earlier :meth:`state_dict` ``state`` and lock every frame whose target differs from it;
        the version still counts up (the reference must be rebuilt). Returns how many frames were locked."""
        changed = (self.weight != state["targets/weight"]) | (self.fidelity != state["targets/fidelity"])
        version, focus, locked = self.version, self.focus_frame, self.locked | changed
        self.load_state_dict(state)
        self.version, self.focus_frame, self.locked = version + 1, focus, locked
        return int(changed.sum())

    def overlay(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(weight (T,), qpos (T, nq), qvel (T, nv))`` copies, None while nothing was spliced."""
        if self.qpos is None or not (self.weight > 0).any():
            return None
        return self.weight.copy(), self.qpos.copy(), self.qvel.copy()

    def state_dict(self) -> dict[str, np.ndarray]:
        out = {
            "targets/weight": self.weight.copy(),
            "targets/fidelity": self.fidelity.copy(),
            "targets/survival": self.survival.copy(),
            "targets/visits": self.visits.copy(),
            "targets/version": np.array(self.version),
            "targets/focus_frame": np.array(self.focus_frame),
            "targets/locked": self.locked.copy(),
        }
        if self.qpos is not None:
            out["targets/qpos"], out["targets/qvel"] = self.qpos.copy(), self.qvel.copy()
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.weight = np.array(state["targets/weight"], float)
        self.fidelity = np.array(state["targets/fidelity"], float)
        self.survival = np.array(state["targets/survival"], float)
        self.visits = np.array(state["targets/visits"], np.int64)
        self.version = int(state["targets/version"])
        self.focus_frame = int(state.get("targets/focus_frame", -1))
        self.locked = np.array(state.get("targets/locked", np.zeros(self.num_frames, bool)), bool)
        self.qpos = np.array(state["targets/qpos"], float) if "targets/qpos" in state else None
        self.qvel = np.array(state["targets/qvel"], float) if "targets/qvel" in state else None
