"""The adaptive buffer (paper Sec. 3.4-3.5): start-frame statistics, sampling and kinematic updates.

It knows frames, directions, rollout lengths, rewards and physical states; nothing about the
simulator. Frame indices are forward-time (see ``records.py``).

Sampling, per direction ``d`` with valid start frames ``S_d`` (frames with at least one step left):

* **Traverse RSI** (first ``traverse_passes`` passes): frames are drawn without replacement from
  shuffled permutations of ``S_d``, so after ``k`` passes every frame was a start exactly ``k`` times.
* **Adaptive**: with ``rho_t`` the EMA of the normalised rollout length from frame ``t``
  (``length / min(max_episode_steps, frames left, reliability_horizon_steps)``, in [0, 1]; the horizon
  0 = none),
  ``p_t = (1 - w) / |S_d| + w * rho_t^sharpness / sum(rho^sharpness)`` (``favour: failing``: ``1 - rho_t``
  in place of ``rho_t``, a hard-frame curriculum), where the mixing weight ``w``
  ramps linearly from 0 to ``1 - floor`` over ``ramp_rollouts`` rollouts after the traverse phase.
  Every frame keeps at least ``floor / |S_d|``, so no frame starves.
  With ``adaptive_sampling=False`` sampling stays uniform (i.i.d.) after the traverse phase.

Kinematic updates (``kinematic_updates``; details in docs/METHOD.md) keep start states and tracking
targets apart, and score everything against the ORIGINAL input:

* a state visited ``k`` steps into an episode of ``L`` steps has the survival share
  ``survival = min(1, (L - k) / min(max_episode_steps, frames left after it))`` (1 when the episode
  was not terminated) and the fidelity ``RolloutRecord.fidelity`` to the original input frame;
* **start slots** (``init`` and ``init_target``, ``slots.py``): ``start_slots`` per frame, slot 0 the
  original input. A state scores ``survival * fidelity``; states closer than ``skip_first_steps`` to
  the start or ``skip_last_steps`` to a failure, and episodes shorter than ``min_rollout_steps``, store
  nothing. A score above ``min_update_score`` replaces the frame's lowest simulated slot if better;
  slot scores decay by ``score_decay`` per reported batch;
* **tracking targets** (``init_target`` only, ``targets.py``): replaced only by a contiguous segment
  of one completed rollout whose states are closer to the original input than the current target, by
  more than ``target_margin`` in fidelity at every frame of it, at least ``min_segment_frames`` long,
  blended in over ``blend_frames``. The original input has fidelity 1, so no segment replaces it.
"""

from __future__ import annotations

import numpy as np

from repho_ros.buffer.config import FAVOURED, UPDATE_MODES, BufferConfig
from repho_ros.buffer.records import DIRECTIONS, RolloutRecord
from repho_ros.buffer.slots import StartSlots
from repho_ros.buffer.targets import TrackingTargets

__all__ = ["AdaptiveBuffer", "BufferConfig"]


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

    def __init__(
        self,
        num_frames: int,
        cfg: BufferConfig | None = None,
        directions: tuple[str, ...] = DIRECTIONS,
        anchor_qpos: np.ndarray | None = None,
        root_column: int | None = None,
        object_column: int | None = None,
    ):
        if num_frames < 2:
            raise ValueError(f"a buffer needs at least 2 frames, got {num_frames}")
        self.cfg = cfg or BufferConfig()
        if self.cfg.kinematic_updates not in UPDATE_MODES:
            raise ValueError(f"kinematic_updates must be one of {UPDATE_MODES}, got {self.cfg.kinematic_updates!r}")
        if self.cfg.favour not in FAVOURED:
            raise ValueError(f"favour must be one of {FAVOURED}, got {self.cfg.favour!r}")
        self.num_frames = int(num_frames)
        self.directions = tuple(directions)
        t = self.num_frames
        self.rho = {d: np.zeros(t) for d in self.directions}
        self.start_counts = {d: np.zeros(t, np.int64) for d in self.directions}
        self.report_counts = {d: np.zeros(t, np.int64) for d in self.directions}
        self.rollouts_after_traverse = {d: 0 for d in self.directions}
        self._queue = {d: np.zeros(0, np.int64) for d in self.directions}
        self._passes_drawn = {d: 0 for d in self.directions}
        self.slots = StartSlots(t, self.cfg.start_slots)
        self.targets = TrackingTargets(t)
        self.num_reports = 0
        self.anchor_qpos = None if anchor_qpos is None else np.asarray(anchor_qpos, np.float64)
        self.anchor_limits = tuple(
            (int(c), lim)
            for c, lim in (
                (root_column, self.cfg.max_update_root_offset_m),
                (object_column, self.cfg.max_update_object_offset_m),
            )
            if c is not None and lim > 0
        )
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
        rho = np.clip(self.rho[direction][frames], 0.0, 1.0)
        weight = (rho if self.cfg.favour == "reliable" else 1.0 - rho) ** self.cfg.sharpness
        adaptive = weight / weight.sum() if weight.sum() > 0 else uniform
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
            out[filled : filled + take] = self._queue[direction][:take]
            self._queue[direction] = self._queue[direction][take:]
            filled += take
        if filled < n:
            p = self.probabilities(direction)
            out[filled:] = rng.choice(self.num_frames, size=n - filled, p=p)
        np.add.at(self.start_counts[direction], out, 1)
        return out

    def start_states(
        self, frames: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """A start slot per frame (probability proportional to the slot scores): ``(simulated (n,), qpos
        (n, nq), qvel (n, nv))``; rows with ``simulated`` False start from the original input (slot 0).
        With updates off nothing is drawn from ``rng``."""
        frames = np.asarray(frames, np.int64)
        if self.cfg.kinematic_updates == "off" or self.slots.qpos is None:
            return np.zeros(len(frames), bool), None, None
        slot, qpos, qvel = self.slots.sample(frames, rng)
        return slot > 0, qpos, qvel

    def initial_states(self, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The best stored start state per frame: ``(has (n,), qpos (n, nq), qvel (n, nv))``; None arrays if none."""
        if self.cfg.kinematic_updates == "off":
            return np.zeros(len(np.asarray(frames)), bool), None, None
        return self.slots.best(frames)

    # ------------------------------------------------------------------ reports
    def report(self, records: list[RolloutRecord]) -> int:
        """Fold finished episodes into the statistics; returns how many slots and target frames changed."""
        self.slots.decay(self.cfg.score_decay)
        changed = 0
        for rec in records:
            d = rec.direction
            if d not in self.directions:
                raise ValueError(f"record direction {d!r} not served by this buffer {self.directions}")
            start = int(rec.start_frame)
            possible = int(self.frames_left(d, [start])[0])
            if self.cfg.reliability_horizon_steps > 0:
                possible = min(possible, self.cfg.reliability_horizon_steps)
            possible = max(possible, 1)
            ratio = 1.0 if not rec.terminated else min(1.0, rec.length / possible)
            self.report_counts[d][start] += 1
            a = 1.0 if self.report_counts[d][start] == 1 else self.cfg.length_ema
            self.rho[d][start] = (1 - a) * self.rho[d][start] + a * ratio
            if not self.in_traverse(d):
                self.rollouts_after_traverse[d] += 1
            if self.cfg.kinematic_updates == "off":
                continue
            survival, usable_slot, usable_seg = self._survival(rec)
            fidelity = self._fidelity(rec)
            scores = np.where(usable_slot, survival * fidelity, -1.0)
            changed += self.slots.offer(
                np.asarray(rec.frames, np.int64), rec.qpos, rec.qvel, scores, self.cfg.min_update_score
            )
            if self.cfg.kinematic_updates == "init_target":
                cfg = self.cfg
                changed += self.targets.propose(
                    rec, fidelity, usable_seg, cfg.target_margin, cfg.min_segment_frames, cfg.blend_frames
                )
        self.num_reports += 1
        return changed

    def completed(self, rec: RolloutRecord) -> bool:
        """True if ``rec`` ran to its end without a failure: the clip end in its direction or the time-out
        (``max_episode_steps``). An episode cut short otherwise (all worlds restart at a checkpoint) is
        neither a failure nor a completion: its last ``skip_last_steps`` states say nothing about survival."""
        if rec.terminated:
            return False
        end = self.num_frames - 1 if rec.direction == "forward" else 0
        return int(rec.frames[-1]) == end or rec.length >= self.cfg.max_episode_steps

    def _survival(self, rec: RolloutRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(survival, usable for a slot, usable in a segment)`` (each (L+1,); the masks bool) of ``rec``'s
        states. ``survival`` is the share of the steps left to the clip's end (capped by the time-out) that
        the episode survived. A segment state belongs to a completed episode, and its frame is open to
        segments (not locked, and in the evaluation's window ``target_window_frames``) with a current target
        that a state can beat (fidelity to the input below ``1 - target_margin``)."""
        cfg = self.cfg
        steps = rec.length
        k = np.arange(steps + 1)
        remaining = steps - k
        left = self.frames_left(rec.direction, rec.frames)
        survival = np.minimum(1.0, remaining / np.maximum(left, 1)) if rec.terminated else np.ones(steps + 1)
        near = self._near_input(np.asarray(rec.qpos), np.asarray(rec.frames, np.int64))
        settled = k >= cfg.skip_first_steps
        usable = near & settled & (steps >= cfg.min_rollout_steps)
        completed = self.completed(rec)
        slot = usable if completed else usable & (remaining >= cfg.skip_last_steps)
        frames = np.asarray(rec.frames, np.int64)
        beatable = self.targets.fidelity[frames] < 1.0 - cfg.target_margin
        segment = usable & completed & beatable & self.targets.open_frames(frames, cfg.target_window_frames)
        return survival, slot, segment

    def set_focus_frame(self, frame: int | None) -> None:
        """The frame where the latest evaluation failed (None: it reached the end); with a
        ``target_window_frames`` only segments near it may change the targets."""
        self.targets.focus_frame = -1 if frame is None else int(frame)

    def revert_targets(self, state: dict[str, np.ndarray]) -> int:
        """Return the tracking targets to an earlier ``targets.state_dict()`` and lock the frames that changed
        since (``TrackingTargets.revert``); returns how many were locked."""
        return self.targets.revert(state)

    def fidelity_needed(self, rec: RolloutRecord) -> np.ndarray:
        """(L+1,) states of ``rec`` whose fidelity can change a slot or a target (a function of the record, the
        settings and the focus frame, so the tracker may score only these): usable segment states, and usable
        slot states whose survival share alone exceeds ``min_update_score``; all False with updates off."""
        if self.cfg.kinematic_updates == "off":
            return np.zeros(rec.length + 1, bool)
        survival, slot, segment = self._survival(rec)
        need = slot & (survival > self.cfg.min_update_score)
        return need | segment if self.cfg.kinematic_updates == "init_target" else need

    def state_scores(self, rec: RolloutRecord) -> np.ndarray:
        """(L+1,) slot score (survival share x fidelity to the original) of each state of ``rec`` (-1 where
        it may not be used)."""
        survival, usable, _ = self._survival(rec)
        return np.where(usable, survival * self._fidelity(rec), -1.0)

    @staticmethod
    def _fidelity(rec: RolloutRecord) -> np.ndarray:
        return np.ones(rec.length + 1) if rec.fidelity is None else np.clip(np.asarray(rec.fidelity, float), 0.0, 1.0)

    def _near_input(self, qpos: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """(L+1,) whether each state's pelvis and object positions (xyz from qpos columns ``root_column``
        and ``object_column``) are within their limits of the input frame's; all True without an anchor."""
        ok = np.ones(len(frames), bool)
        if self.anchor_qpos is None:
            return ok
        for c, limit in self.anchor_limits:
            ok &= np.linalg.norm(qpos[:, c : c + 3] - self.anchor_qpos[frames, c : c + 3], axis=1) <= limit
        return ok

    @property
    def target_version(self) -> int:
        """Segments accepted into the tracking targets so far (a new value = rebuild the tracked reference)."""
        return self.targets.version

    def target_overlay(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(weight (T,), qpos (T, nq), qvel (T, nv))``: the tracked target is ``blend(original, overlay, weight)``
        (``repho_ros.buffer.blend``); None while the targets are the original input."""
        return self.targets.overlay() if self.cfg.kinematic_updates == "init_target" else None

    def coverage(self) -> float:
        """Fraction of frames whose tracking target is (partly) a simulated segment (``init_target``), or that
        hold a simulated start slot (``init``)."""
        if self.cfg.kinematic_updates == "init_target":
            return float((self.targets.weight > 0).mean())
        return float(self.slots.filled().mean())

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, np.ndarray]:
        """All statistics and states as numpy arrays (npz- and message-friendly)."""
        out: dict[str, np.ndarray] = {
            "num_frames": np.array(self.num_frames),
            "num_reports": np.array(self.num_reports),
            "directions": np.array(",".join(self.directions)),
            **self.slots.state_dict(),
            **self.targets.state_dict(),
        }
        for d in self.directions:
            out[f"{d}/rho"] = self.rho[d]
            out[f"{d}/start_counts"] = self.start_counts[d]
            out[f"{d}/report_counts"] = self.report_counts[d]
            out[f"{d}/queue"] = self._queue[d]
            out[f"{d}/progress"] = np.array([self._passes_drawn[d], self.rollouts_after_traverse[d]])
        return {k: np.array(v, copy=True) for k, v in out.items()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore from :meth:`state_dict` (the frame count must match)."""
        if int(state["num_frames"]) != self.num_frames:
            raise ValueError(f"buffer state has {int(state['num_frames'])} frames, expected {self.num_frames}")
        if "slots/score" not in state or "targets/weight" not in state:
            raise ValueError("buffer state has no start slots / tracking targets (an older layout); start afresh")
        self.num_reports = int(state["num_reports"])
        self.slots.load_state_dict(state)
        self.targets.load_state_dict(state)
        for d in self.directions:
            if f"{d}/rho" in state:
                self.rho[d] = np.array(state[f"{d}/rho"], float)
                self.start_counts[d] = np.array(state[f"{d}/start_counts"], np.int64)
                self.report_counts[d] = np.array(state[f"{d}/report_counts"], np.int64)
                self._queue[d] = np.array(state[f"{d}/queue"], np.int64)
                self._passes_drawn[d], self.rollouts_after_traverse[d] = (int(x) for x in state[f"{d}/progress"])

    def plot(self, path: str, fps: float = 30.0) -> str:
        """Write a PNG of start probabilities, rollout lengths and update coverage per frame."""
        from repho_ros.buffer.plotting import plot_buffer

        return plot_buffer(self, path, fps)
