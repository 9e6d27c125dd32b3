"""Tracking targets updated by whole segments of single rollouts, scored against the original input.

The tracked target of frame ``t`` is ``blend(original[t], overlay[t], weight[t])`` (``blend.py``):
``weight`` 0 is the original input frame, 1 a simulated state. Only :meth:`TrackingTargets.propose`
changes it, and only with a contiguous segment of ONE rollout that ran to its end without a
termination (a time-out or the clip end; ``AdaptiveBuffer.completed``), so every spliced frame is a
state the simulator really produced next to its neighbours. Backward rollouts report forward-time
frames and velocities, so a segment the backward policy recovered becomes a forward target like any
other.

The rule: a segment must track the ORIGINAL input better than the current target does. Both are scored
by their fidelity to the original input frame (in [0, 1], ``train/fidelity.py``): a rollout state ``s``
at frame ``t`` by ``fidelity(s, original[t])`` (``RolloutRecord.fidelity``), the current target by
:attr:`TrackingTargets.fidelity` (1 for the original itself). A frame may be part of a segment only
where its state beats the current target by more than ``margin``; the segment is the run of such
frames with the largest total gain, accepted when it covers at least ``min_segment_frames`` frames.
How long rollouts survive on the current target does not enter: survival is low wherever the policy
has not learnt the motion yet, on a clean reference as on a bad one, so it cannot tell the two apart.
The original input scores 1, which no simulated state exceeds, so no segment replaces it: nothing in
these scores tells a clean input frame from a bad one, and a rule that cannot tell them apart leaves the
input alone. Where the current target lies away from the input (fidelity below 1: spliced by
:meth:`TrackingTargets.splice`, or loaded with a buffer state that has such targets), a segment closer
to the input by the margin moves it back. Targets cannot walk away from the input, not even by small
steps.

An accepted segment is spliced with :func:`~repho_ros.buffer.blend.ramp_weights`: over ``blend_frames``
frames at each inner end the target moves to the segment in equal steps, so pose, velocity and object
position stay continuous.
"""

from __future__ import annotations

import numpy as np

from repho_ros.buffer.blend import blend_qpos, blend_qvel, ramp_weights
from repho_ros.buffer.records import RolloutRecord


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
    """The overlay of spliced segments on the original input, with each frame's fidelity to the input.

    Attributes:
        weight: (T,) share of the overlay in the tracked target (0 = the original input frame).
        qpos: (T, nq), qvel: (T, nv) overlay states (None until the first segment).
        fidelity: (T,) fidelity of the current target to the original input, in [0, 1] (1 = the original).
        version: accepted segments so far.
        focus_frame: the frame where the latest evaluation failed (-1: none known, or it reached the end).
        locked: (T,) frames no segment may change (a change of them was reverted, :meth:`revert`).
    """

    def __init__(self, num_frames: int):
        t = int(num_frames)
        self.num_frames = t
        self.weight = np.zeros(t)
        self.qpos: np.ndarray | None = None
        self.qvel: np.ndarray | None = None
        self.fidelity = np.ones(t)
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

    def propose(
        self,
        rec: RolloutRecord,
        fidelity: np.ndarray,
        usable: np.ndarray,
        margin: float,
        min_frames: int,
        blend_frames: int,
    ) -> int:
        """Splice the best segment of ``rec`` where it tracks the input better than the current target;
        returns the frames spliced (0: rejected).

        Args:
            rec: a finished rollout (forward-time frames, qpos, qvel).
            fidelity: (L+1,) each state's fidelity to the original input, in [0, 1].
            usable: (L+1,) states that may be part of a segment.
            margin: fidelity by which a state must exceed the current target's at its frame [-].
            min_frames: shortest segment accepted [frames].
            blend_frames: frames over which each inner end of the segment is blended in.
        """
        if not usable.any():
            return 0
        frames = np.asarray(rec.frames, np.int64)
        gain = np.asarray(fidelity, float) - self.fidelity[frames] - margin
        gain = np.where(usable & (gain > 0), gain, -1e9)  # a frame that does not gain is never inside
        i, j, total = best_run(gain)
        if total <= 0 or j - i + 1 < max(min_frames, 1):
            return 0
        idx = np.arange(i, j + 1)
        idx = idx[np.argsort(frames[idx])]  # forward time (a backward rollout visits frames downwards)
        qpos, qvel = np.asarray(rec.qpos)[idx], np.asarray(rec.qvel)[idx]
        return self.splice(frames[idx], qpos, qvel, np.asarray(fidelity)[idx], blend_frames)

    def splice(
        self, frames: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, fidelity: np.ndarray, blend_frames: int
    ) -> int:
        """Blend the states ``qpos`` (n, nq), ``qvel`` (n, nv) with fidelities (n,) at the consecutive
        ascending ``frames`` (n,) into the targets, ramped in over ``blend_frames`` at each inner end; returns n.

        Exact for overlapping segments: the new target is ``lerp(old target, segment, ramp)``.
        """
        f = np.asarray(frames, np.int64)
        first, last = int(f[0]), int(f[-1])
        u = ramp_weights(first, last, self.num_frames, blend_frames)
        if self.qpos is None:
            self.qpos = np.zeros((self.num_frames, qpos.shape[1]))
            self.qvel = np.zeros((self.num_frames, qvel.shape[1]))
        w_old = self.weight[f]
        w_new = 1.0 - (1.0 - u) * (1.0 - w_old)
        alpha = u / w_new  # overlay' = lerp(overlay, segment, alpha) keeps blend(original, overlay', w_new) exact
        seg_q, seg_v = np.asarray(qpos, float), np.asarray(qvel, float)
        had = w_old > 0
        new_q = np.where(had[:, None], blend_qpos(self.qpos[f], seg_q, alpha), seg_q)
        new_v = np.where(had[:, None], blend_qvel(self.qvel[f], seg_v, alpha), seg_v)
        self.qpos[f], self.qvel[f], self.weight[f] = new_q, new_v, w_new
        self.fidelity[f] = (1.0 - u) * self.fidelity[f] + u * np.asarray(fidelity, float)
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
            "targets/version": np.array(self.version),
            "targets/focus_frame": np.array(self.focus_frame),
            "targets/locked": self.locked.copy(),
        }
        if self.qpos is not None:
            out["targets/qpos"], out["targets/qvel"] = self.qpos.copy(), self.qvel.copy()
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` (keys it does not write, such as an older layout's survival, are ignored)."""
        self.weight = np.array(state["targets/weight"], float)
        self.fidelity = np.array(state["targets/fidelity"], float)
        self.version = int(state["targets/version"])
        self.focus_frame = int(state.get("targets/focus_frame", -1))
        self.locked = np.array(state.get("targets/locked", np.zeros(self.num_frames, bool)), bool)
        self.qpos = np.array(state["targets/qpos"], float) if "targets/qpos" in state else None
        self.qvel = np.array(state["targets/qvel"], float) if "targets/qvel" in state else None
