"""Rollout collection of ``repho pretrain``: a :class:`Collector` steps a few clips' environments ("slots")
with a copy of the learner's actor and critic and hands back PPO transitions. The learner (on the driver)
puts the slots' transitions side by side into one rsl_rl storage and updates.

A collector runs in the driver's process (:class:`LocalPool`) or in Ray actors (:class:`RayPool`, one
collector per worker). Every slot has its own random streams, seeded from (run seed, round, slot): its
environment's start draws and its action sampling (a :class:`~repho_ros.train.rng.TorchRNG` each). So
the transitions, and the whole run, do not depend on how many collectors share the slots.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np
import torch

from repho_ros.train.rng import TorchRNG


def slot_seed(seed: int, round_index: int, slot: int) -> int:
    """The seed of slot ``slot``'s random streams in round ``round_index`` of a run seeded ``seed``."""
    return int(np.random.SeedSequence([int(seed), int(round_index), int(slot), 0x5107]).generate_state(1)[0])


@dataclass
class _Clip:
    """A built clip: its environment, model, reference and frame rate."""

    env: object
    hoi_model: object
    reference: object
    num_frames: int
    fps: float


class _Slot:
    """One clip in a round: its environment, start buffer, random streams and episode counts."""

    def __init__(self, index: int, clip: _Clip, buffer, seed: int):
        self.index, self.clip, self.buffer = index, clip, buffer
        self.torch_rng = TorchRNG(seed)
        self.episodes = self.failed = 0
        self.steps = 0


class Collector:
    """Steps the environments of its slots with the learner's actor and critic.

    Args:
        clips: the corpus (:class:`~repho_ros.train.corpus.ClipSpec` list); slots name clips by index.
        refine_cfg: the refine preset's ``RefineConfig`` (buffer settings, PPO gamma, torch threads).
        env_cfg: its ``EnvConfig``.
        worlds: worlds per slot.
        cache_size: clip environments kept built.
        physics_threads: physics threads of each environment (0 = all cores).
    """

    def __init__(self, clips, refine_cfg, env_cfg, worlds: int, cache_size: int = 48, physics_threads: int = 0):
        self.clips, self.cfg = list(clips), refine_cfg
        self.env_cfg = replace(env_cfg, num_threads=int(physics_threads))
        self.worlds, self.cache_size = int(worlds), max(1, int(cache_size))
        self._cache: OrderedDict[int, _Clip] = OrderedDict()
        self.slots: list[_Slot] = []
        self.obs: list = []
        self._models = None  # (actor, critic): rsl_rl MLPModels, built with the first clip's sizes
        torch.set_num_threads(max(1, refine_cfg.torch_threads))

    # ------------------------------------------------------------------ clips
    def _clip(self, index: int) -> _Clip:
        """Clip ``index`` built (model, reference, environment), from the cache when it is there."""
        if index in self._cache:
            self._cache.move_to_end(index)
            return self._cache[index]
        from repho_ros.sim import Reference, TrackingEnv, build_model_for

        seq = self.clips[index].load()
        hoi_model = build_model_for(seq, self.env_cfg.sim)
        reference = Reference.from_sequence(seq, hoi_model)
        env = TrackingEnv(hoi_model, reference, self.env_cfg, self.worlds, 0, "forward")
        clip = _Clip(env, hoi_model, reference, seq.num_frames, float(seq.fps))
        self._cache[index] = clip
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return clip

    def spec(self, index: int = 0) -> dict:
        """Observation sizes ``{group: D}`` and ``num_actions`` of the corpus (those of clip ``index``)."""
        env = self._clip(index).env
        return {"obs": {k: int(v.shape[-1]) for k, v in env.get_observations().items()}, "num_actions": env.num_actions}

    def _buffer(self, clip: _Clip, state: dict | None):
        from repho_ros.buffer.adaptive import AdaptiveBuffer

        buf = AdaptiveBuffer(
            clip.num_frames,
            self.cfg.buffer,
            directions=("forward",),
            anchor_qpos=clip.reference.qpos,
            root_column=0,
            object_column=clip.hoi_model.obj_qpos.start,
        )
        if state is not None:
            buf.load_state_dict(state)
        return buf

    def _models_for(self, weights: dict):
        """The actor and critic, built at the first call, with ``weights`` (``{"actor", "critic"}`` state dicts)."""
        if self._models is None:
            from types import SimpleNamespace

            from repho_ros.train.learner import build_ppo

            env = self.slots[0].clip.env
            shim = SimpleNamespace(
                num_envs=env.num_envs, num_actions=env.num_actions, get_observations=env.get_observations
            )
            alg = build_ppo(shim, self.cfg.ppo, 1)
            self._models = (alg.get_policy(), alg.critic)
        actor, critic = self._models
        actor.load_state_dict(weights["actor"])
        critic.load_state_dict(weights["critic"])
        return actor, critic

    # ------------------------------------------------------------------ rounds
    def start_round(self, slots: list[tuple[int, int, dict | None, int]]) -> None:
        """Begin a round: ``slots`` = ``(slot, clip index, buffer state or None, seed)`` per slot of this
        collector. Every world restarts from its clip's start sampling (the refiner's: Traverse RSI, then its
        buffer's distribution)."""
        from repho_ros.train.from_buffer import start_sampler

        self.slots, self.obs = [], []
        for index, clip_index, state, seed in slots:
            clip = self._clip(int(clip_index))
            slot = _Slot(int(index), clip, self._buffer(clip, state), seed)
            env = clip.env
            env.set_start_sampler(start_sampler(slot.buffer, clip.reference, "forward"))
            env.rng = np.random.default_rng(seed)
            env.pop_finished_rollouts()
            frames, starts = start_sampler(slot.buffer, clip.reference, "forward")(env.num_envs, env.rng)
            env.reset_to(np.arange(env.num_envs), frames, starts)
            env.pop_finished_rollouts()
            self.slots.append(slot)
            self.obs.append(env.get_observations())

    def collect(self, weights: dict, num_steps: int) -> list[dict]:
        """``num_steps`` steps of every slot with sampled actions; per slot (in slot order) the transitions
        ``{"slot", "obs": {group: (S, W, D)}, "actions" (S, W, A), "rewards" (S, W, 1) (time-outs bootstrapped
        with gamma * value), "dones" (S, W, 1) uint8, "values" (S, W, 1), "log_prob" (S, W, 1), "params": tuple
        of (S, W, A), "last_obs": {group: (W, D)}, "reward_sum": float}``."""
        actor, critic = self._models_for(weights)
        actor.train()
        critic.train()
        gamma = float(self.cfg.ppo.gamma)
        out = []
        with torch.inference_mode():
            for k, slot in enumerate(self.slots):
                env, obs = slot.clip.env, self.obs[k]
                rec = {key: [] for key in ("obs", "actions", "rewards", "dones", "values", "log_prob", "params")}
                for _ in range(num_steps):
                    with slot.torch_rng.active():
                        actions = actor(obs, stochastic_output=True)
                    log_prob = actor.get_output_log_prob(actions)
                    params = tuple(p.clone() for p in actor.output_distribution_params)
                    values = critic(obs)
                    nxt, rew, dones, extras = env.step(actions)
                    rew = rew + gamma * values.squeeze(1) * extras["time_outs"].to(values.dtype)
                    for key, val in (
                        ("obs", obs),
                        ("actions", actions),
                        ("rewards", rew.view(-1, 1)),
                        ("dones", dones.view(-1, 1).to(torch.uint8)),
                        ("values", values),
                        ("log_prob", log_prob.view(-1, 1)),
                        ("params", params),
                    ):
                        rec[key].append(val)
                    obs = nxt
                self.obs[k] = obs
                self._fold_episodes(slot, num_steps)
                out.append(
                    {
                        "slot": slot.index,
                        "obs": {g: torch.stack([o[g] for o in rec["obs"]]) for g in obs.keys()},
                        **{key: torch.stack(rec[key]) for key in ("actions", "rewards", "dones", "values", "log_prob")},
                        "params": tuple(torch.stack(p) for p in zip(*rec["params"])),
                        "last_obs": {g: obs[g].clone() for g in obs.keys()},
                        "reward_sum": float(torch.stack(rec["rewards"]).sum()),
                    }
                )
        return out

    def _fold_episodes(self, slot: _Slot, num_steps: int) -> None:
        records = slot.clip.env.pop_finished_rollouts()
        slot.buffer.report(records)
        slot.episodes += len(records)
        slot.failed += sum(bool(r.terminated) for r in records)
        slot.steps += num_steps * slot.clip.env.num_envs

    def end_round(self, weights: dict, evaluate: bool) -> list[dict]:
        """End the round; per slot ``{"slot", "buffer": state, "episodes", "failed", "eval": evaluation or
        None}`` (with ``evaluate``: a deterministic rollout of the actor from the clip's first frame,
        ``output.evaluation``'s SR-B, SR-F, frames, last_frame, failed_by)."""
        from repho_ros.train.output import evaluation

        actor, _ = self._models_for(weights)
        out = []
        for slot in self.slots:
            result = None
            if evaluate:
                actor.eval()

                def policy(obs, actor=actor):
                    with torch.inference_mode():
                        return actor(obs)

                result = evaluation(slot.clip.env, policy, slot.clip.num_frames, slot.clip.fps)
            out.append(
                {
                    "slot": slot.index,
                    "buffer": slot.buffer.state_dict(),
                    "episodes": slot.episodes,
                    "failed": slot.failed,
                    "eval": result,
                }
            )
        return out


class LocalPool:
    """Collectors in the driver's process (one by default): ``map`` calls them one after the other."""

    def __init__(self, collectors: list[Collector]):
        self.collectors = list(collectors)

    def __len__(self) -> int:
        return len(self.collectors)

    def map(self, method: str, args_per_collector: list[tuple]) -> list:
        return [getattr(c, method)(*a) for c, a in zip(self.collectors, args_per_collector)]

    def call(self, index: int, method: str, *args):
        return getattr(self.collectors[index], method)(*args)

    def close(self) -> None:
        self.collectors = []


class RayPool:
    """One :class:`Collector` per Ray actor (``cpus`` CPUs each); ``map`` calls them all at once and waits.
    The weights travel once per call through the object store."""

    def __init__(self, workers: int, cpus: int, *collector_args):
        import ray

        actor_cls = ray.remote(num_cpus=cpus)(Collector)
        self.actors = [actor_cls.remote(*collector_args) for _ in range(int(workers))]

    def __len__(self) -> int:
        return len(self.actors)

    def map(self, method: str, args_per_collector: list[tuple]) -> list:
        import ray

        shared: dict[int, object] = {}
        calls = []
        for actor, args in zip(self.actors, args_per_collector):
            put = []
            for a in args:
                if isinstance(a, dict) and "actor" in a:  # the weights: one copy in the object store
                    a = shared.setdefault(id(a), ray.put(a))
                put.append(a)
            calls.append(getattr(actor, method).remote(*put))
        return ray.get(calls)

    def call(self, index: int, method: str, *args):
        import ray

        return ray.get(getattr(self.actors[index], method).remote(*args))

    def close(self) -> None:
        import ray

        for a in self.actors:
            ray.kill(a)
        self.actors = []
