"""RePHO refinement: PPO tracking policies with Traverse RSI, adaptive sampling, kinematic updates
and dual propagation (paper Sec. 3.3-3.5), on one sequence.

The loop, per iteration: one collection per trained direction (``direction_split`` may give a
direction that still fails more of them): collect ``num_steps_per_env`` steps in that direction's
environment with rsl_rl's PPO, update, then fold the finished episodes into the shared
:class:`~repho_ros.buffer.adaptive.AdaptiveBuffer`. Start frames (and, with kinematic updates, start
slots) come from the buffer; every state a rollout reports is scored against the ORIGINAL input
(``fidelity.py``). With updates as targets, every ``target_refresh_iterations`` the tracked reference
is rebuilt as the original input blended with the buffer's accepted segments, and both directions
track it (the backward one reversed). docs/METHOD.md describes the mechanism.

Parts: the learners (``policies.py``, one shared or one per direction), the refiner's own torch stream
(``rng.py``), the refined output (``output.py``), the checkpoint file (``checkpoint.py``).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import torch

from repho_ros.buffer.adaptive import AdaptiveBuffer
from repho_ros.buffer.records import RolloutRecord
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.train import schedule
from repho_ros.train.checkpoint import (
    read_checkpoint,
    refiner_state,
    resolve_policy_path,
    restore_refiner,
    write_checkpoint,
)
from repho_ros.train.config import FINAL_POLICIES, RefineConfig
from repho_ros.train.curves import LearningCurves
from repho_ros.train.fidelity import OriginalFidelity
from repho_ros.train.from_buffer import blended_target_states, same_overlay, start_sampler
from repho_ros.train.learner import collect_and_update, deterministic_policy
from repho_ros.train.output import assemble_refined, evaluation, restart_states, rollout_segments
from repho_ros.train.policies import Policies
from repho_ros.train.rest_trial import RestReadings
from repho_ros.train.rng import TorchRNG
from repho_ros.train.snapshot import ActorAverage, PolicySnapshot, choose_refined, take_snapshot, weights_loaded
from repho_ros.train.target_trial import TargetTrial


class Refiner:
    """Trains the tracking policies for one sequence and produces the refined sequence.

    Args:
        seq: the noisy kinematic reconstruction (world convention).
        cfg: refinement settings.
        env_cfg: environment settings (``repho_ros.sim.config.EnvConfig``); defaults if None.
        seed: seeds the environments, the buffer's sampling and torch.
        directions: directions this instance trains; defaults to the dual mode's. A ROS tracker node
            trains one direction and shares the buffer through the buffer node.
        buffer: an existing buffer to share; a new one by default.
        reference: the input as cleaned up (a forward ``sim.Reference`` of ``seq``'s frames); default
            ``Reference.from_sequence(seq)``. A window of a long sequence passes its frames of the whole
            sequence's reference (``batch/windowed.py``), whose clean-up saw the whole motion.
    """

    def __init__(
        self,
        seq: HOISequence,
        cfg: RefineConfig | None = None,
        env_cfg=None,
        seed: int = 0,
        directions: tuple[str, ...] | None = None,
        buffer: AdaptiveBuffer | None = None,
        reference=None,
    ):
        from repho_ros.sim import EnvConfig, Reference, TrackingEnv, build_model_for

        self.seq, self.cfg, self.seed = seq, cfg or RefineConfig(), int(seed)
        self.env_cfg = env_cfg or EnvConfig()
        if self.cfg.buffer.max_episode_steps != self.env_cfg.max_episode_steps:  # one source: the env's time-out
            self.cfg = dataclasses.replace(
                self.cfg, buffer=dataclasses.replace(self.cfg.buffer, max_episode_steps=self.env_cfg.max_episode_steps)
            )
        self.directions = tuple(directions or self.cfg.directions())
        schedule.check_split(self.cfg)
        if self.cfg.final_policy not in FINAL_POLICIES:
            raise ValueError(f"final_policy must be one of {FINAL_POLICIES}, got {self.cfg.final_policy!r}")
        torch.set_num_threads(max(1, self.cfg.torch_threads))
        # This refiner's own torch stream (network initialisation, then action sampling): two never interfere.
        self._torch_rng = TorchRNG(self.seed)
        with self._torch_rng.active():
            self.hoi_model = build_model_for(seq, self.env_cfg.sim)
            # the input as cleaned up
            self.input_reference = reference if reference is not None else Reference.from_sequence(seq, self.hoi_model)
            self.base_reference = self.input_reference  # the input as tracked and started from
            self.reference = self.base_reference
            self.buffer = buffer or AdaptiveBuffer(
                seq.num_frames,
                self.cfg.buffer,
                directions=self.cfg.directions(),
                anchor_qpos=self.input_reference.qpos,
                root_column=0,
                object_column=self.hoi_model.obj_qpos.start,
            )
            self.fidelity = (
                None
                if self.buffer.cfg.kinematic_updates == "off"
                else OriginalFidelity(self.hoi_model, self.input_reference, self.env_cfg.reward)
            )
            self.envs = {}
            for i, d in enumerate(self.directions):
                ref = self.reference if d == "forward" else self.reference.reversed()
                env = TrackingEnv(self.hoi_model, ref, self.env_cfg, self.cfg.num_envs, self.seed + 1000 * i, d)
                env.set_start_sampler(start_sampler(self.buffer, self.base_reference, d))
                self.envs[d] = env
            self.policies = Policies(self.envs, self.cfg.ppo, self.cfg.num_steps_per_env, self.cfg.dual == "shared")
        self._target_version = 0  # the buffer's target version the tracked reference was built from
        self.trial = (
            TargetTrial(self.cfg.target_trial_evaluations, self.cfg.target_trial_tolerance_frames, self._targets())
            if self.cfg.target_trial_evaluations > 0 and self.buffer.cfg.kinematic_updates == "init_target"
            else None
        )
        self.rest = RestReadings.build(self) if self.cfg.rest_trial and "forward" in self.envs else None
        self.obs = {d: None for d in self.directions}
        self.iteration, self.samples, self.elapsed_s = 0, 0, 0.0
        self.samples_by_direction = {d: 0 for d in self.directions}
        self.last_eval: dict = {}
        self.last_eval_average: dict = {}  # the same evaluation of the averaged actor
        self.average = (
            ActorAverage(self.cfg.average_decay) if self.cfg.average_decay > 0 and "forward" in self.envs else None
        )
        self.best: PolicySnapshot | None = None  # the best-evaluated forward policy (snapshot.py)
        self.best_revision = 0  # +1 whenever a strictly better ``best`` is taken (live results)
        self.tracked_streak = 0  # evaluations in a row that tracked the whole sequence (SR-B 1; early stop)
        self.curves = LearningCurves()
        self._reports: list[RolloutRecord] = []
        if self.cfg.init_policy:
            self.load(resolve_policy_path(self.cfg.init_policy), weights_only=True)
        self._reset_all_worlds()

    # ------------------------------------------------------------------ wiring
    def _reset_all_worlds(self) -> None:
        """Start every world afresh from the sampler (also at checkpoint boundaries, for exact resume)."""
        for d, env in self.envs.items():
            env.pop_finished_rollouts()
            frames, states = start_sampler(self.buffer, self.base_reference, d)(env.num_envs, env.rng)
            env.reset_to(np.arange(env.num_envs), frames, states)
            env.pop_finished_rollouts()
            self.obs[d] = env.get_observations()

    # ------------------------------------------------------------------ training
    @property
    def finished(self) -> bool:
        """True once the sample or time budget is spent, or the evaluations tracked the whole sequence
        ``stop_when_tracked_evaluations`` times in a row (:attr:`tracked_enough`)."""
        return schedule.budget_spent(self.cfg, self.samples, self.elapsed_s) or self.tracked_enough

    @property
    def tracked_enough(self) -> bool:
        """True once ``stop_when_tracked_evaluations`` (K > 0) evaluations in a row had SR-B 1 (the live or
        the averaged actor tracked the whole sequence): training is done before its budget."""
        k = self.cfg.stop_when_tracked_evaluations
        return k > 0 and self.tracked_streak >= k

    def iterate(self) -> dict:
        """One PPO iteration per trained direction; returns the iteration's statistics."""
        t0 = time.perf_counter()
        stats: dict = {"iteration": self.iteration + 1}
        lengths = []
        with self._torch_rng.active():
            for d in self.collection_schedule():
                lengths += self._collect(d, stats)
        if self.average is not None:
            self.average.update(self.policies.actor("forward"))
        self.iteration += 1
        if (
            self.buffer.cfg.kinematic_updates == "init_target"
            and self.iteration % self.cfg.target_refresh_iterations == 0
        ):
            self.refresh_reference()
        evaluated = bool(self.cfg.eval_interval_iterations) and self.iteration % self.cfg.eval_interval_iterations == 0
        if evaluated:
            self.last_eval = self.evaluate()
            self.buffer.set_focus_frame(self.last_eval["last_frame"] if self.last_eval["terminated"] else None)
            restore = None if self.trial is None else self.trial.judge(self.last_eval)
            if restore is not None:
                self.buffer.revert_targets(restore)
                self.refresh_reference(trial=False)
            if self.rest is not None:
                self.rest.judge(self, self.last_eval)
            self._consider_snapshot(self.last_eval)
            if self.average is not None:
                with self.average.loaded(self.policies.actor("forward")):
                    self.last_eval_average = self.evaluate()
                    self._consider_snapshot(self.last_eval_average, averaged=True)
            tracked = self.last_eval["SR-B"] >= 1 or (self.average is not None and self.last_eval_average["SR-B"] >= 1)
            self.tracked_streak = self.tracked_streak + 1 if tracked else 0
        dt = time.perf_counter() - t0
        self.elapsed_s += dt
        stats.update(
            {
                "samples": self.samples,
                "elapsed_s": self.elapsed_s,
                "samples_per_s": len(self.directions) * self.cfg.num_envs * self.cfg.num_steps_per_env / max(dt, 1e-9),
                "mean_rollout_len": float(np.mean(lengths)) if lengths else float("nan"),
                "coverage": self.buffer.coverage(),
                "eval_sr_f": self.last_eval.get("SR-F", float("nan")),
                "eval_sr_b": self.last_eval.get("SR-B", float("nan")),
                "eval_avg_sr_f": self.last_eval_average.get("SR-F", float("nan")),
                "eta_s": schedule.budget_eta_s(self.cfg, self.samples, self.elapsed_s),
                "evaluated": int(evaluated),
                "eval_last_frame": self.last_eval.get("last_frame", -1),
                "eval_failed_by": self.last_eval.get("failed_by", ""),
                "rest": "" if self.rest is None else self.rest.trial.describe(),
                "tracked_streak": self.tracked_streak,
                "early_stop": int(self.tracked_enough),
            }
        )
        self.curves.add(stats)
        return stats

    def _collect(self, d: str, stats: dict) -> list[int]:
        """One collection and PPO update in direction ``d``; the finished episodes go to the buffer. Adds the
        direction's figures to ``stats``; returns the finished episodes' lengths."""
        env = self.envs[d]
        alg, cfg, obs = self.policies.for_direction(d), self.cfg, self.obs[d]
        self.obs[d], st = collect_and_update(
            alg, env, obs, cfg.num_steps_per_env, cfg.update_threads, cfg.torch_threads
        )
        records = env.pop_finished_rollouts()
        if self.fidelity is not None:
            self.fidelity.annotate(records, self.buffer.fidelity_needed)
        self._reports.extend(records)
        self.buffer.report(records)
        for key in ("mean_reward", "action_std", "learning_rate", "collect_s", "learn_s"):
            stats[f"{d}/{key}"] = st[key]
        stats[f"{d}/episodes"] = stats.get(f"{d}/episodes", 0) + len(records)
        self.samples += env.num_envs * self.cfg.num_steps_per_env
        self.samples_by_direction[d] += env.num_envs * self.cfg.num_steps_per_env
        return [r.length for r in records]

    def collection_schedule(self) -> list[str]:
        """The directions this iteration collects for, one entry per collection (``schedule.py``)."""
        failure = schedule.direction_failure(self.buffer, self.directions)
        return schedule.collection_schedule(self.cfg, self.directions, failure, self.samples_by_direction)

    def run(self, progress=None, stop_event=None, checkpoint_path: str | os.PathLike | None = None) -> None:
        """Iterate until the budget is spent or ``stop_event`` is set.

        ``progress(stats)`` is called after every iteration. With ``checkpoint_path`` a checkpoint is
        written every ``checkpoint_interval_iterations`` and at the end. At those boundaries every world
        is restarted, so resuming from a periodic checkpoint reproduces the uninterrupted run exactly
        (fixed seed, sample budget, same thread count); a final off-boundary checkpoint resumes with
        one extra restart.
        """
        every = self.cfg.checkpoint_interval_iterations
        at_boundary = False
        while not self.finished and not (stop_event is not None and stop_event.is_set()):
            stats = self.iterate()
            if progress is not None:
                progress(stats)
            at_boundary = bool(every) and self.iteration % every == 0
            if at_boundary:
                if checkpoint_path is not None:
                    self.save(checkpoint_path)
                self._reset_all_worlds()
        if checkpoint_path is not None and not at_boundary:
            self.save(checkpoint_path)

    def _targets(self) -> dict:
        return self.buffer.targets.state_dict()

    def refresh_reference(self, trial: bool = True) -> bool:
        """Track the buffer's targets: if segments were accepted since the last rebuild, the reference becomes
        the input blended with them (``from_buffer.blended_target_states``), on trial when ``target_trial``
        is on (``trial`` False: a rebuild after a reverted change). Returns whether it was rebuilt."""
        version = self.buffer.target_version
        if version == self._target_version:
            return False
        self._target_version = version
        overlay = self.buffer.target_overlay()
        base = self.base_reference
        if overlay is None:
            self.set_reference(base)
        else:
            self.track_states(*blended_target_states(base.qpos, base.qvel, overlay, self.hoi_model, self.seq.fps))
        if self.trial is not None:
            (self.trial.rebuilt if trial else self.trial.reverted)(self._targets())
        return True

    def use_base(self, base, track: bool = True) -> None:
        """Start from ``base`` (the input, or its other reading over some runs, ``rest_trial.py``) and, with
        ``track``, track it with the accepted segments blended in."""
        self.base_reference = base
        for d, env in self.envs.items():
            env.set_start_sampler(start_sampler(self.buffer, base, d))
        if track:
            self._target_version = -1
            self.refresh_reference(trial=False)

    def set_reference(self, reference) -> None:
        """Track ``reference`` (forward time) in every direction."""
        self.reference = reference
        for d, env in self.envs.items():
            env.set_reference(reference if d == "forward" else reference.reversed())

    def track_states(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Track the states qpos (T, nq), qvel (T, nv) (forward time) with the input's grip offsets."""
        from repho_ros.sim import Reference

        self.set_reference(Reference.from_qpos(self.hoi_model, qpos, qvel, self.seq.fps, self.base_reference.grip))

    # ------------------------------------------------------------------ buffer exchange (ROS)
    def take_reports(self) -> list[RolloutRecord]:
        """Rollout records finished since the last call (already folded into the local buffer)."""
        out, self._reports = self._reports, []
        return out

    def apply_buffer_state(self, state: dict) -> None:
        """Adopt a shared buffer's state (from the buffer node); the next refresh tracks its targets. A state
        that does not fit this buffer (other frame count, slot count or layout) leaves the buffer as it was
        and raises InputError."""
        before = self.buffer.target_overlay()
        backup = self.buffer.state_dict()
        try:
            self.buffer.load_state_dict(state)
        except (ValueError, KeyError) as exc:
            self.buffer.load_state_dict(backup)
            raise InputError("buffer state", f"does not fit this tracker's buffer: {exc}") from None
        if not same_overlay(before, self.buffer.target_overlay()):
            self._target_version = -1  # other targets than the ones tracked: rebuild at the next refresh

    # ------------------------------------------------------------------ output
    def evaluate(self, direction: str | None = None) -> dict:
        """Deterministic rollout of ``direction``'s policy (default: forward if trained here, else the first
        trained direction) from its first frame (``output.evaluation``: SR-B, SR-F, frames, failed_by ...)."""
        direction = direction or ("forward" if "forward" in self.envs else self.directions[0])
        policy = deterministic_policy(self.policies.for_direction(direction))
        return evaluation(self.envs[direction], policy, self.seq.num_frames, self.seq.fps)

    def _consider_snapshot(self, evaluation: dict, averaged: bool = False) -> None:
        """Keep the forward actor (as loaded now; ``averaged``: the averaged weights) if this evaluation of it
        is the best so far (``final_policy = best``)."""
        if self.cfg.final_policy != "best" or "forward" not in self.envs:
            return
        if self.best is None or self.best.not_better_than(evaluation):
            improved = self.best is None or self.best.beaten_by(evaluation)
            alg = self.policies.for_direction("forward")
            self.best = take_snapshot(alg, self.iteration, self.samples, evaluation, self.reference, averaged)
            self.best_revision += int(improved)

    def refine_sequence(self) -> tuple[HOISequence, dict]:
        """Roll the forward policy out deterministically; returns the refined sequence and SR-B/SR-F.

        With ``final_policy = best`` the best-evaluated snapshot is rolled out too (tracking the reference
        of its time) and the output with the higher SR-F is returned; ``result["policy"]`` (and the
        sequence's ``meta["policy"]``) names the one used: ``last``, ``best@<iteration>`` or, for averaged
        weights (``average_decay``), ``best-avg@<iteration>``.
        """
        if "forward" not in self.envs:
            raise RuntimeError("refine_sequence needs the forward policy")
        candidates = [("last", *self._refined_by_forward_policy())]
        snap = self.best
        if self.cfg.final_policy == "best" and snap is not None and (snap.iteration != self.iteration or snap.averaged):
            current = self.reference
            same = np.array_equal(snap.reference_qpos, current.qpos)
            try:
                if not same:
                    self.track_states(snap.reference_qpos, snap.reference_qvel)
                with weights_loaded(self.policies.actor("forward"), snap.actor_state):
                    candidates.append((snap.name, *self._refined_by_forward_policy()))
            finally:
                if not same:
                    self.set_reference(current)
        name, seq, result = choose_refined(candidates)
        result["policy"] = name
        seq.meta["policy"] = name
        return seq, result

    def _refined_by_forward_policy(self) -> tuple[HOISequence, dict]:
        """``output.py``'s refined sequence and result from the forward actor as loaded now, tracking the
        current reference."""
        restart_qpos, restart_qvel = restart_states(self.reference, self.buffer)
        rollout = rollout_segments(
            self.envs["forward"],
            deterministic_policy(self.policies.for_direction("forward")),
            self.input_reference.qpos,
            restart_qpos,
            restart_qvel,
            invalid_tail_steps=self.cfg.invalid_tail_steps,
            restart_after_failure=self.cfg.restart_after_failure,
        )
        return assemble_refined(self.seq, self.hoi_model, rollout, iteration=self.iteration, samples=self.samples)

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Everything an exact resume needs, as one ``torch.save``-able dict (``checkpoint.refiner_state``)."""
        return refiner_state(self)

    def load_state_dict(self, state: dict, weights_only: bool = False) -> None:
        """Restore :meth:`state_dict`'s output (``weights_only``: just the policies' networks) and restart every
        world (``checkpoint.restore_refiner``). Raises InputError (source ``checkpoint``) when it does not fit."""
        restore_refiner(self, state, weights_only)

    def save(self, path: str | os.PathLike) -> Path:
        """Write :meth:`state_dict` to the checkpoint file ``path`` atomically; returns the path."""
        return write_checkpoint(path, self.state_dict())

    def load(self, path: str | os.PathLike, weights_only: bool = False) -> None:
        """:meth:`load_state_dict` from a checkpoint file :meth:`save` wrote; InputErrors name ``path``."""
        state = read_checkpoint(path)
        try:
            self.load_state_dict(state, weights_only)
        except InputError as exc:
            raise InputError(path, exc.problem, exc.key) from None
