"""Live refinement: one control step of the simulation per incoming kinematic frame (ROS-free core).

:class:`LiveTracker` is fed the frames of a reconstruction one at a time, as they arrive, and returns
the physically simulated frames. Per frame it cleans up the state and builds its reference row
causally (:class:`~repho_ros.sim.causal_reference.CausalReference`; what is kept and what is left out
of the offline clean-up is listed there) and steps one world of a :class:`~repho_ros.sim.TrackingEnv`
once with a policy (the prior's forward actor, any refiner checkpoint's, or a callable).

**Lookahead.** Stepping from frame ``s - 1`` to ``s`` observes the goal rows ``s - 1 + k`` for every
``k`` in ``EnvConfig.goal_offsets`` (``[1, 16]`` in every preset), so frame ``s`` can be simulated once
frame ``s + max(goal_offsets) - 1`` has arrived: the lookahead ``L`` is 15 frames, and at 30 fps the
output lags the input by ``L / fps`` = 0.5 s plus the compute time. Frame ``t`` is returned by the
:meth:`LiveTracker.push` of frame ``t + L`` (frame 0, the start state, too, so the lag is the same for
every frame); :meth:`LiveTracker.finish` returns the last ``L`` at the end of the stream, their far goals
repeating the last frame as the offline rollout's are clamped to it. A shorter ``lookahead_frames``
repeats the newest frame for the goals beyond it (less lag, goals the prior was not trained on).

**Recovery.** When a termination rule fires at frame ``s`` (``TrackingEnv.last_rule_flags``; or the
simulation goes unstable), the world is re-initialised at frame ``s`` from the cleaned kinematic
state and its central-difference velocity, and goes on from there: the stream never stops. The frames
since the last valid one are invalid: frame ``s`` itself (its output is the kinematic state) and, with
``invalid_tail_frames`` K > 0, the K frames before it, which the tracker then holds back K frames
longer (the collapse before a rule fires; offline refinement marks 10).

**Versus offline.** Started from the same states and given the same reference rows
(``causal_cleanup: false`` and ``Reference.from_qpos`` of the whole clip offline), the live frames equal
``TrackingEnv.evaluate_rollout``'s up to its first termination (``test/test_live.py``). A gap in the
frame indices ends the current segment (its pending frames are returned as at the end of the stream)
and starts a new one at the next frame.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from repho_ros.errors import InputError
from repho_ros.sim import termination
from repho_ros.sim.causal_reference import CausalReference
from repho_ros.train.live_config import LiveConfig

__all__ = ["LiveConfig", "LiveFrame", "LiveTracker", "policy_from_checkpoint"]


@dataclass
class LiveFrame:
    """One simulated frame: ``frame`` index, ``qpos`` (nq,) state, ``valid`` (no rule fired),
    ``failed_by`` (the rules that fired, comma-separated; ``unstable`` for a blow-up; empty if valid)."""

    frame: int
    qpos: np.ndarray
    valid: bool
    failed_by: str = ""


def policy_from_checkpoint(env, refine_cfg, path: str = "", seed: int = 0) -> Callable:
    """``obs -> actions`` (the actor's mean) for ``env``: the forward (or shared) actor of the refiner
    checkpoint ``path`` (``prior`` = the shipped prior; :func:`repho_ros.train.checkpoint.resolve_policy_path`),
    or with ``path`` empty the preset's networks randomly initialised from ``seed``. Raises InputError
    naming the file when it cannot be read or does not fit the model."""
    from repho_ros.train.checkpoint import read_checkpoint, resolve_policy_path
    from repho_ros.train.learner import deterministic_policy
    from repho_ros.train.policies import Policies
    from repho_ros.train.rng import TorchRNG

    with TorchRNG(seed).active():
        policies = Policies({"forward": env}, refine_cfg.ppo, refine_cfg.num_steps_per_env, False)
    if path:
        state = read_checkpoint(resolve_policy_path(path))
        policies.load_state_dict(state["policies"], weights_only=True)
    return deterministic_policy(policies.for_direction("forward"))


class LiveTracker:
    """Simulates a stream of kinematic frames (module doc).

    Args:
        hoi: the HOIModel of the stream's object (``build_model_for``).
        env_cfg: EnvConfig (goal offsets, termination rules); one world, one physics thread.
        mesh, scale: the object's template mesh and scale.
        fps: frame rate [Hz] (the model's control rate).
        policy: ``obs -> actions`` callable, or a checkpoint path for :func:`policy_from_checkpoint`
            ("" = randomly initialised networks of ``refine_cfg``).
        refine_cfg: RefineConfig whose PPO networks a checkpoint is loaded into.
        cfg: LiveConfig. seed: the random initialisation of an empty ``policy``.
    """

    def __init__(self, hoi, env_cfg, mesh, scale: float, fps: float, policy="", refine_cfg=None, cfg=None, seed=0):
        from repho_ros.sim import Reference, TrackingEnv

        self.hoi, self.cfg, self.fps = hoi, cfg or LiveConfig(), float(fps)
        env_cfg = copy.deepcopy(env_cfg)
        env_cfg.num_threads, env_cfg.record_rollouts = 1, False
        self.term = env_cfg.termination
        self.size = int(max(env_cfg.goal_offsets)) + 1  # reference rows one step reads
        auto = self.size - 2
        self.lookahead = auto if self.cfg.lookahead_frames < 0 else min(int(self.cfg.lookahead_frames), auto)
        self.margin = int(round(self.term.lift_margin_s * self.fps))
        self.ref = CausalReference(hoi, mesh, scale, fps, self.cfg.causal_cleanup)
        still = np.zeros((self.size, hoi.nq))
        still[:, 2], still[:, 3], still[:, hoi.obj_qpos.start + 3] = 1.0, 1.0, 1.0  # a placeholder until frames come
        still[:, hoi.obj_qpos.start] = 2.0
        self.env = TrackingEnv(hoi, Reference.from_qpos(hoi, still, None, fps), env_cfg, 1, int(seed), "forward")
        self.env.set_start_sampler(self._sample)
        if callable(policy):
            self.policy = policy
        else:
            if refine_cfg is None:
                raise InputError("LiveTracker", "a checkpoint policy needs the refine config", "refine_cfg")
            self.policy = policy_from_checkpoint(self.env, refine_cfg, policy, seed)
        self.next_frame: int | None = None  # the next frame to simulate
        self._start = (0, 0)  # (window row, frame) a reset starts from
        self._queue: deque[LiveFrame] = deque()
        self._follow_tol = float(self.term.object_follow_m)
        #: Seconds of each simulated frame's step (clean-up excluded), newest last.
        self.step_s: list[float] = []

    @classmethod
    def for_sequence(cls, template, refine_cfg, env_cfg, policy="", cfg=None, seed=0) -> LiveTracker:
        """A tracker for the object, scale and frame rate of ``template`` (an :class:`HOISequence`;
        only its object and fps are read)."""
        from repho_ros.sim import build_model_for

        hoi = build_model_for(template, env_cfg.sim)
        return cls(hoi, env_cfg, template.obj.mesh, template.obj.scale, template.fps, policy, refine_cfg, cfg, seed)

    # ------------------------------------------------------------------ the stream
    def push(self, frame: int, qpos: np.ndarray) -> list[LiveFrame]:
        """Add the kinematic state (nq,) of ``frame``; returns the frames simulated now (frame
        ``frame - L``, and more after a gap). Raises InputError for a frame not after the newest."""
        frame = int(frame)
        out: list[LiveFrame] = []
        last = self.ref.last
        if last is not None and frame <= last:
            raise InputError("frame", f"frame {frame} arrived after frame {last} (out of order)", "frame_index")
        if not np.all(np.isfinite(qpos)):
            raise InputError("frame", f"frame {frame} has non-finite values", "qpos")
        if last is not None and frame > last + 1:  # a gap: close the segment, start a new one here
            out += self.finish()
        if self.ref.last is None:
            self.next_frame = frame
        self.ref.add(frame, qpos)
        while self.next_frame + self.lookahead <= frame:
            out += self._emit(self._simulate(self.next_frame))
        return out

    def push_pose(self, frame: int, pose_aa, trans_m, obj_rot, obj_trans_m) -> list[LiveFrame]:
        """:meth:`push` of a frame given as SMPL-H ``pose_aa`` (52, 3), ``trans_m`` (3,) and the object's
        ``obj_rot`` (3, 3), ``obj_trans_m`` (3,) [m] (world frame)."""
        from types import SimpleNamespace as NS

        from repho_ros.sim.retarget import seq_to_qpos

        one = NS(
            human=NS(pose_aa=np.asarray(pose_aa)[None], trans_m=np.asarray(trans_m)[None]),
            obj=NS(rot=np.asarray(obj_rot)[None], trans_m=np.asarray(obj_trans_m)[None]),
        )
        return self.push(frame, seq_to_qpos(one, self.hoi)[0])

    def finish(self) -> list[LiveFrame]:
        """The end of the stream (or of a segment): simulate the frames still pending, their far goals
        repeating the last frame; the tracker then takes a new segment."""
        out: list[LiveFrame] = []
        while self.ref.last is not None and self.next_frame <= self.ref.last:
            out += self._emit(self._simulate(self.next_frame))
        while self._queue:
            out.append(self._queue.popleft())
        self.ref.restart()
        return out

    def to_pose(self, qpos: np.ndarray):
        """qpos (..., nq) -> (pose_aa (..., 52, 3), trans_m (..., 3), obj rot (..., 3, 3), obj trans_m (..., 3))."""
        from repho_ros.sim.retarget import qpos_to_pose

        return qpos_to_pose(qpos, self.hoi)

    # ------------------------------------------------------------------ internals
    def _sample(self, n: int, rng):
        """The environment's start sampler: the kinematic state of ``self._start = (window row, frame)``."""
        row, frame = self._start
        q, v = self.ref.state(frame)
        return np.full(n, row), (np.repeat(q[None], n, 0), np.repeat(v[None], n, 0))

    def _simulate(self, s: int) -> LiveFrame:
        env, t0 = self.env, time.perf_counter()
        self.next_frame = s + 1
        if s == self.ref.first:  # a segment starts: the kinematic state there
            self._start = (0, s)
            env.set_reference(self.ref.window(s, self.size))
            env.reset_to(np.zeros(1, np.int64), np.zeros(1, np.int64), self._sample(1, None)[1])
            self.step_s.append(time.perf_counter() - t0)
            return LiveFrame(s, env.worlds.qpos[0].copy(), True)
        env.row[:] = 0
        env.episode_length_buf.zero_()
        held = np.zeros(self.size, bool)
        held[1] = self._held_up(s)
        if s % 30 == 0:
            self._follow_tol = self._follow_tolerance()
        env.held_up, env.follow_tol_m = held, self._follow_tol
        env.set_reference(self.ref.window(s - 1, self.size))
        self._start = (1, s)  # a rule firing re-initialises the world here (row 1 = frame s)
        _, _, done, _ = env.step(self.policy(env.get_observations()))
        failed = bool(done[0])
        rules = [r for r, f in zip(termination.RULES, env.last_rule_flags[0]) if f] or ["unstable"]
        self.step_s.append(time.perf_counter() - t0)
        return LiveFrame(s, env.worlds.qpos[0].copy(), not failed, ",".join(rules) if failed else "")

    def _emit(self, frame: LiveFrame) -> list[LiveFrame]:
        k = max(0, int(self.cfg.invalid_tail_frames))
        if not frame.valid:
            for held_back in self._queue:  # the collapse before the rule fired
                held_back.valid = False
        self._queue.append(frame)
        out = []
        while len(self._queue) > k:
            out.append(self._queue.popleft())
        return out

    def _held_up(self, s: int) -> bool:
        """The ``object_kept`` rule's held-up test at frame ``s`` (``termination.held_up_frames``: every
        frame within ``lift_margin_s`` of it lifts the object); frames not seen count as not lifted."""
        clear = self.ref.clearance
        thr = self.term.lift_clearance_m
        return all(clear.get(f, -1.0) > thr for f in range(s - self.margin, s + self.margin + 1))

    def _follow_tolerance(self) -> float:
        """``termination.follow_tolerance_m`` over the frames seen (at most the reference's last 512)."""
        frames = sorted(self.ref.rows)
        held = np.array([self._held_up(f) for f in frames], bool)
        pos = np.concatenate([self.ref.rows[f].obj_pos for f in frames])
        return termination.follow_tolerance_m(pos, held, self.fps, self.term)
