"""RePHO refinement: PPO tracking policies with Traverse RSI, adaptive sampling, kinematic updates
and dual propagation (paper Sec. 3.3-3.5), on one sequence.

The loop, per iteration and per trained direction: collect ``num_steps_per_env`` steps in that
direction's environment with rsl_rl's PPO, update, then fold the finished episodes into the shared
:class:`~repho_ros.buffer.adaptive.AdaptiveBuffer`. Start frames (and, with kinematic updates, start
states) come from the buffer. With updates as targets, every ``target_refresh_iterations`` the
tracked reference is rebuilt from the original frames with the updated frames substituted, and both
directions track it (the backward one reversed).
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
from repho_ros.train.config import FINAL_POLICIES, RefineConfig
from repho_ros.train.curves import LearningCurves
from repho_ros.train.learner import build_ppo, collect_and_update, deterministic_policy
from repho_ros.train.output import assemble_refined
from repho_ros.train.snapshot import ActorAverage, PolicySnapshot, choose_refined, take_snapshot, weights_loaded

CHECKPOINT_FORMAT = "repho-refiner-1"


def resolve_policy_path(path: str) -> Path:
    """``RefineConfig.init_policy`` as a file: absolute, relative to the working directory, or relative to the
    package root (where ``models/`` lives). Raises InputError naming the path when it is none of these."""
    from repho_ros.config import CONFIG_DIR
    from repho_ros.errors import InputError

    for candidate in (Path(path), CONFIG_DIR.parent / path):
        if candidate.is_file():
            return candidate
    raise InputError(path, "pretrained policy not found (refine.init_policy; '' trains from scratch)")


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
    """

    def __init__(self, seq: HOISequence, cfg: RefineConfig | None = None, env_cfg=None, seed: int = 0,
                 directions: tuple[str, ...] | None = None, buffer: AdaptiveBuffer | None = None):
        from repho_ros.sim import EnvConfig, Reference, TrackingEnv, build_model_for

        self.seq, self.cfg, self.seed = seq, cfg or RefineConfig(), int(seed)
        self.env_cfg = env_cfg or EnvConfig()
        if self.cfg.buffer.max_episode_steps != self.env_cfg.max_episode_steps:  # one source: the env's time-out
            self.cfg = dataclasses.replace(self.cfg, buffer=dataclasses.replace(
                self.cfg.buffer, max_episode_steps=self.env_cfg.max_episode_steps))
        self.directions = tuple(directions or self.cfg.directions())
        torch.set_num_threads(max(1, self.cfg.torch_threads))
        saved_rng = torch.get_rng_state()
        torch.manual_seed(self.seed)  # network initialisation
        self.hoi_model = build_model_for(seq, self.env_cfg.sim)
        self.base_reference = Reference.from_sequence(seq, self.hoi_model)
        self.reference = self.base_reference
        self.buffer = buffer or AdaptiveBuffer(
            seq.num_frames, self.cfg.buffer, directions=self.cfg.directions(), anchor_qpos=self.base_reference.qpos,
            root_column=0, object_column=self.hoi_model.obj_qpos.start)
        self.envs = {}
        for i, d in enumerate(self.directions):
            ref = self.reference if d == "forward" else self.reference.reversed()
            env = TrackingEnv(self.hoi_model, ref, self.env_cfg, self.cfg.num_envs, self.seed + 1000 * i, d)
            env.set_start_sampler(self._make_sampler(d))
            self.envs[d] = env
        self.algs = self._build_algs()
        self.obs = {d: None for d in self.directions}
        self.iteration, self.samples, self.elapsed_s = 0, 0, 0.0
        self.last_eval: dict = {}
        self.last_eval_average: dict = {}  # the same evaluation of the averaged actor
        self.average = ActorAverage(self.cfg.average_decay) if self.cfg.average_decay > 0 and "forward" in self.envs \
            else None
        if self.cfg.final_policy not in FINAL_POLICIES:
            raise ValueError(f"final_policy must be one of {FINAL_POLICIES}, got {self.cfg.final_policy!r}")
        self.best: PolicySnapshot | None = None  # the best-evaluated forward policy (snapshot.py)
        self.best_revision = 0  # +1 whenever a strictly better ``best`` is taken (live results)
        self.curves = LearningCurves()
        self._reports: list[RolloutRecord] = []
        self._updates_since_refresh = 0
        # This refiner's own torch RNG stream (action sampling), so two refiners never interfere.
        self._torch_rng = torch.get_rng_state()
        torch.set_rng_state(saved_rng)
        if self.cfg.init_policy:
            self.load_state(resolve_policy_path(self.cfg.init_policy), weights_only=True)
        self._reset_all_worlds()

    # ------------------------------------------------------------------ wiring
    def _build_algs(self) -> dict:
        first = self.envs[self.directions[0]]
        if self.cfg.dual == "shared" and len(self.directions) > 1:
            alg = build_ppo(first, self.cfg.ppo, self.cfg.num_steps_per_env)
            return {d: alg for d in self.directions}
        return {d: build_ppo(self.envs[d], self.cfg.ppo, self.cfg.num_steps_per_env) for d in self.directions}

    def _policy_names(self) -> list[str]:
        return ["shared"] if self.cfg.dual == "shared" and len(self.directions) > 1 else list(self.directions)

    def _alg_by_name(self, name: str):
        return self.algs[self.directions[0]] if name == "shared" else self.algs[name]

    def _make_sampler(self, direction: str):
        def sample(n: int, rng: np.random.Generator):
            frames = self.buffer.sample_starts(direction, n, rng)
            qpos = self.reference.qpos[frames].copy()
            qvel = self.reference.qvel[frames].copy()
            has, upd_q, upd_v = self.buffer.initial_states(frames)
            if upd_q is not None and has.any():
                qpos[has], qvel[has] = upd_q[has], upd_v[has]
            return frames, (qpos, qvel)

        return sample

    def _reset_all_worlds(self) -> None:
        """Start every world afresh from the sampler (also at checkpoint boundaries, for exact resume)."""
        for d, env in self.envs.items():
            env.pop_finished_rollouts()
            frames, states = self._make_sampler(d)(env.num_envs, env.rng)
            env.reset_to(np.arange(env.num_envs), frames, states)
            env.pop_finished_rollouts()
            self.obs[d] = env.get_observations()

    # ------------------------------------------------------------------ training
    @property
    def finished(self) -> bool:
        """True once the sample or time budget is spent."""
        c = self.cfg
        return bool((c.max_samples and self.samples >= c.max_samples) or (c.max_seconds and self.elapsed_s >= c.max_seconds))

    def iterate(self) -> dict:
        """One PPO iteration per trained direction; returns the iteration's statistics."""
        t0 = time.perf_counter()
        stats: dict = {"iteration": self.iteration + 1}
        lengths = []
        outer_rng = torch.get_rng_state()
        torch.set_rng_state(self._torch_rng)
        for d in self.directions:
            env = self.envs[d]
            self.obs[d], st = collect_and_update(self.algs[d], env, self.obs[d], self.cfg.num_steps_per_env,
                                                 self.cfg.update_threads)
            records = env.pop_finished_rollouts()
            self._reports.extend(records)
            self._updates_since_refresh += self.buffer.report(records)
            lengths += [r.length for r in records]
            stats[f"{d}/mean_reward"] = st["mean_reward"]
            stats[f"{d}/action_std"] = st["action_std"]
            stats[f"{d}/learning_rate"] = st["learning_rate"]
            stats[f"{d}/collect_s"], stats[f"{d}/learn_s"] = st["collect_s"], st["learn_s"]
            stats[f"{d}/episodes"] = len(records)
            self.samples += env.num_envs * self.cfg.num_steps_per_env
        self._torch_rng = torch.get_rng_state()
        torch.set_rng_state(outer_rng)
        if self.average is not None:
            self.average.update(self.algs["forward"].get_policy())
        self.iteration += 1
        if self.buffer.cfg.kinematic_updates == "init_target" and self.iteration % self.cfg.target_refresh_iterations == 0:
            self.refresh_reference()
        evaluated = bool(self.cfg.eval_interval_iterations) and self.iteration % self.cfg.eval_interval_iterations == 0
        if evaluated:
            self.last_eval = self.evaluate()
            self._consider_snapshot(self.last_eval)
            if self.average is not None:
                with self.average.loaded(self.algs["forward"].get_policy()):
                    self.last_eval_average = self.evaluate()
                    self._consider_snapshot(self.last_eval_average, averaged=True)
        dt = time.perf_counter() - t0
        self.elapsed_s += dt
        stats.update({
            "samples": self.samples, "elapsed_s": self.elapsed_s,
            "samples_per_s": len(self.directions) * self.cfg.num_envs * self.cfg.num_steps_per_env / max(dt, 1e-9),
            "mean_rollout_len": float(np.mean(lengths)) if lengths else float("nan"),
            "coverage": self.buffer.coverage(), "eval_sr_f": self.last_eval.get("SR-F", float("nan")),
            "eval_sr_b": self.last_eval.get("SR-B", float("nan")),
            "eval_avg_sr_f": self.last_eval_average.get("SR-F", float("nan")), "eta_s": self._eta(), "evaluated": int(evaluated),
            "eval_last_frame": self.last_eval.get("last_frame", -1), "eval_failed_by": self.last_eval.get("failed_by", ""),
        })
        self.curves.add(stats)
        return stats

    def _eta(self) -> float:
        c = self.cfg
        rate = self.samples / max(self.elapsed_s, 1e-9)
        eta = []
        if c.max_samples:
            eta.append(max(c.max_samples - self.samples, 0) / max(rate, 1e-9))
        if c.max_seconds:
            eta.append(max(c.max_seconds - self.elapsed_s, 0.0))
        return float(min(eta)) if eta else float("nan")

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

    def refresh_reference(self) -> bool:
        """Track the updated frames: rebuild the reference if the buffer changed since the last refresh."""
        if self._updates_since_refresh == 0:
            return False
        from repho_ros.sim import Reference

        mask, qpos, qvel, _ = self.buffer.updated_states()
        new_q, new_v = self.base_reference.qpos.copy(), self.base_reference.qvel.copy()
        if qpos is not None:
            new_q[mask], new_v[mask] = qpos[mask], qvel[mask]
        self.set_reference(Reference.from_qpos(self.hoi_model, new_q, new_v, self.seq.fps, self.base_reference.grip))
        self._updates_since_refresh = 0
        return True

    def set_reference(self, reference) -> None:
        """Track ``reference`` (forward time) in every direction."""
        self.reference = reference
        for d, env in self.envs.items():
            env.set_reference(reference if d == "forward" else reference.reversed())

    # ------------------------------------------------------------------ buffer exchange (ROS)
    def take_reports(self) -> list[RolloutRecord]:
        """Rollout records finished since the last call (already folded into the local buffer)."""
        out, self._reports = self._reports, []
        return out

    def apply_buffer_state(self, state: dict) -> None:
        """Adopt a shared buffer's state (from the buffer node); the next refresh tracks its frames."""
        self.buffer.load_state_dict(state)
        if self.buffer.updated.any():
            self._updates_since_refresh += 1

    # ------------------------------------------------------------------ output
    def evaluate(self, direction: str | None = None) -> dict:
        """Deterministic rollout of ``direction``'s policy (default: forward if trained here, else the
        first trained direction) from its first frame: SR-B, SR-F, length, the last frame reached and
        the termination rules that ended it (``failed_by``, comma-separated; empty when it reached the end)."""
        from repho_ros.metrics import success_rates

        direction = direction or ("forward" if "forward" in self.envs else self.directions[0])
        env = self.envs[direction]
        policy = deterministic_policy(self.algs[direction])
        qpos, frames, terminated = env.evaluate_rollout(policy, start_frame=None)
        valid = np.zeros(self.seq.num_frames, bool)
        valid[np.asarray(frames, np.int64)] = True
        rates = success_rates(valid, self.seq.fps)
        return {"SR-B": float(rates["SR-B"]), "SR-F": float(rates["SR-F"]), "frames": int(len(frames)),
                "terminated": bool(terminated), "last_frame": int(frames[-1]),
                "failed_by": ",".join(env.last_eval_failure)}

    def _consider_snapshot(self, evaluation: dict, averaged: bool = False) -> None:
        """Keep the forward actor (as loaded now; ``averaged``: the averaged weights) if this evaluation of it
        is the best so far (``final_policy = best``)."""
        if self.cfg.final_policy != "best" or "forward" not in self.envs:
            return
        if self.best is None or self.best.not_better_than(evaluation):
            improved = self.best is None or (float(evaluation["SR-F"]), int(evaluation["frames"])) > (
                self.best.sr_f, self.best.frames)
            self.best = take_snapshot(self.algs["forward"], self.iteration, self.samples, evaluation, self.reference,
                                      averaged)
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
        env = self.envs["forward"]
        candidates = [("last", *assemble_refined(self, env, deterministic_policy(self.algs["forward"])))]
        snap = self.best
        if self.cfg.final_policy == "best" and snap is not None and (snap.iteration != self.iteration or snap.averaged):
            from repho_ros.sim import Reference

            current = self.reference
            same = np.array_equal(snap.reference_qpos, current.qpos)
            try:
                if not same:
                    self.set_reference(Reference.from_qpos(self.hoi_model, snap.reference_qpos, snap.reference_qvel,
                                                           self.seq.fps, self.base_reference.grip))
                with weights_loaded(self.algs["forward"].get_policy(), snap.actor_state):
                    candidates.append((snap.name,
                                       *assemble_refined(self, env, deterministic_policy(self.algs["forward"]))))
            finally:
                if not same:
                    self.set_reference(current)
        name, seq, result = choose_refined(candidates)
        result["policy"] = name
        seq.meta["policy"] = name
        return seq, result

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> Path:
        """Write policies, buffer, reference, RNG states and curves to ``path`` atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        mask, qpos, qvel, _ = self.buffer.updated_states()
        state = {
            "format": CHECKPOINT_FORMAT, "sequence": self.seq.name, "num_frames": self.seq.num_frames,
            "config": dataclasses.asdict(self.cfg), "env_config": dataclasses.asdict(self.env_cfg),
            "directions": self.directions, "iteration": self.iteration, "samples": self.samples,
            "elapsed_s": self.elapsed_s, "seed": self.seed,
            "policies": {n: self._alg_by_name(n).save() for n in self._policy_names()},
            "buffer": self.buffer.state_dict(), "torch_rng": self._torch_rng,
            "env_rng": {d: env.rng.bit_generator.state for d, env in self.envs.items()},
            "reference_qpos": self.reference.qpos, "reference_qvel": self.reference.qvel,
            "curves": self.curves.rows, "last_eval": self.last_eval, "last_eval_average": self.last_eval_average,
            "average": None if self.average is None else self.average.state,
            "best": None if self.best is None else self.best.to_dict(),
        }
        tmp = path.with_name(path.name + ".tmp")
        torch.save(state, tmp)
        os.replace(tmp, path)
        return path

    def load_state(self, path: str | os.PathLike, weights_only: bool = False) -> None:
        """Restore a checkpoint written by :meth:`save` (``weights_only``: just the policies)."""
        from repho_ros.errors import InputError
        from repho_ros.sim import Reference

        try:
            state = torch.load(path, weights_only=False, map_location="cpu")
        except Exception as exc:  # torch raises many types on a corrupt file
            raise InputError(path, f"cannot read checkpoint ({exc.__class__.__name__}: {exc})") from None
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise InputError(path, f"not a {CHECKPOINT_FORMAT} checkpoint")
        policies = state["policies"]
        for name in self._policy_names():
            src = policies.get(name) or policies.get("forward") or policies.get("shared") or next(iter(policies.values()))
            load_cfg = {"actor": True, "critic": True, "optimizer": not weights_only}
            try:
                self._alg_by_name(name).load(src, load_cfg, strict=True)
            except RuntimeError as exc:
                raise InputError(path, f"policy does not fit this sequence's model: {exc}") from None
        if weights_only:
            return
        if state["num_frames"] != self.seq.num_frames:
            raise InputError(path, f"checkpoint has {state['num_frames']} frames, sequence has {self.seq.num_frames}")
        self.iteration, self.samples, self.elapsed_s = state["iteration"], state["samples"], state["elapsed_s"]
        self.buffer.load_state_dict(state["buffer"])
        self._torch_rng = state["torch_rng"].clone()
        self.curves.rows = list(state["curves"])
        self.last_eval = dict(state["last_eval"])
        self.last_eval_average = dict(state.get("last_eval_average") or {})
        if self.average is not None and state.get("average") is not None:
            self.average.state = {k: v.clone() for k, v in state["average"].items()}
        self.best = PolicySnapshot.from_dict(state.get("best"))
        if not np.array_equal(state["reference_qpos"], self.reference.qpos):
            self.set_reference(Reference.from_qpos(self.hoi_model, state["reference_qpos"],
                                                   state["reference_qvel"], self.seq.fps, self.base_reference.grip))
        for d, env in self.envs.items():
            env.rng.bit_generator.state = state["env_rng"][d]
        self._reset_all_worlds()
