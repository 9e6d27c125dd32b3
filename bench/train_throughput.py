"""Training-loop throughput against the environment's own: target training/environment >= 0.6 (cpu preset).

In one run, on the same preset, clip and world count:
  env:   ``TrackingEnv.step`` alone with random actions (N(0, init_std), the policy's initial spread),
         control steps/s, physics on the preset's thread count;
  train: ``Refiner.iterate`` (collection + PPO update + the periodic evaluations the preset asks for),
         samples/s over the timed iterations;
and the split of a training iteration into physics (``Batch.step``), environment Python (the rest of
``TrackingEnv.step``), policy inference (``PPO.act``), rollout storage (``process_env_step`` +
``compute_returns``), PPO update, evaluation and the rest. Prints both rates and their ratio.

    .venv/bin/python bench/train_throughput.py [--preset cpu] [--iterations 20] [--kind lift_box]
        [--set refine.ppo.num_learning_epochs=3 --set refine.ppo.actor_hidden_dims=[256,128] ...]

``--set KEY=VALUE`` overrides any preset field (VALUE is YAML) to measure a variant. The machine's other
load moves both rates; the ratio is measured back to back and is the steadier figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from refine_common import parse_overrides  # noqa: E402

from repho_ros.synth import apply_noise, generate  # noqa: E402
from repho_ros.train.config import load_refine_config  # noqa: E402
from repho_ros.train.refiner import Refiner  # noqa: E402


class Timers:
    """Wall seconds accumulated per named section by wrapping methods of objects in place."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.enabled = True

    def wrap(self, obj, method: str, name: str) -> None:
        inner = getattr(obj, method)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                if self.enabled:
                    self.seconds[name] += time.perf_counter() - t0

        setattr(obj, method, timed)


def env_rate(refiner: Refiner, steps: int, std: float) -> float:
    """Control steps/s of the forward environment alone with random actions (same worlds and threads)."""
    env = refiner.envs["forward"]
    gen = torch.Generator().manual_seed(0)
    shape = (env.num_envs, env.num_actions)
    for _ in range(3):
        env.step(torch.randn(shape, generator=gen) * std)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(torch.randn(shape, generator=gen) * std)
    rate = env.num_envs * steps / (time.perf_counter() - t0)
    env.pop_finished_rollouts()
    return rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--ablation", default="preset")
    ap.add_argument("--kind", default="lift_box")
    ap.add_argument("--blocks", type=int, default=6, help="interleaved training / environment blocks")
    ap.add_argument("--iterations-per-block", type=int, default=2, help="training iterations per block")
    ap.add_argument("--warmup", type=int, default=2, help="untimed iterations first (kernel compilation, caches)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="preset override (YAML value)")
    args = ap.parse_args()

    over = parse_overrides(args.set)
    over.setdefault("refine", {}).update(max_seconds=0.0, max_samples=0)
    cfg, env_cfg = load_refine_config(args.preset, ablation=args.ablation, overrides=over)
    gt = generate(args.kind, 0)
    refiner = Refiner(apply_noise(gt, None, 0), cfg, env_cfg, seed=args.seed)
    for _ in range(args.warmup):
        refiner.iterate()

    timers = Timers()
    for d, env in refiner.envs.items():
        timers.wrap(env.worlds.batch, "step", "physics")
        timers.wrap(env, "step", "env step")
        alg = refiner.policies.for_direction(d)
        timers.wrap(alg, "act", "policy inference")
        timers.wrap(alg, "process_env_step", "rollout storage")
        timers.wrap(alg, "compute_returns", "rollout storage")
        timers.wrap(alg, "update", "PPO update")
    timers.wrap(refiner, "evaluate", "evaluation")
    wall, samples, train_rates, env_rates = 0.0, 0, [], []
    for _ in range(args.blocks):
        timers.enabled = True
        t0, s0 = time.perf_counter(), refiner.samples
        for _ in range(args.iterations_per_block):
            refiner.iterate()
        dt = time.perf_counter() - t0
        wall, samples = wall + dt, samples + refiner.samples - s0
        train_rates.append((refiner.samples - s0) / dt)
        timers.enabled = False
        env_rates.append(env_rate(refiner, args.iterations_per_block * cfg.num_steps_per_env, cfg.ppo.init_std))
    iterations = args.blocks * args.iterations_per_block
    sec = dict(timers.seconds)
    env_python = sec.get("env step", 0.0) - sec.get("physics", 0.0)
    parts = {
        "physics": sec.get("physics", 0.0),
        "environment Python": env_python,
        "policy inference": sec.get("policy inference", 0.0),
        "rollout storage": sec.get("rollout storage", 0.0),
        "PPO update": sec.get("PPO update", 0.0),
    }
    parts["evaluation"] = sec.get("evaluation", 0.0)  # its rollouts run in a separate one-world environment
    parts["other"] = max(wall - sum(parts.values()), 0.0)
    obs_dim = int(refiner.envs["forward"].get_observations()["policy"].shape[-1])
    print(
        f"preset {args.preset} ({args.ablation}), {args.kind}, {cfg.num_envs} worlds x {cfg.num_steps_per_env} steps, "
        f"directions {','.join(refiner.directions)}, obs {obs_dim}, actor {cfg.ppo.actor_hidden_dims}, "
        f"critic {cfg.ppo.critic_hidden_dims}, epochs {cfg.ppo.num_learning_epochs} x {cfg.ppo.num_mini_batches} "
        f"mini-batches, overrides {args.set or 'none'}"
    )
    print(
        f"per iteration ({samples // iterations} samples), {iterations} iterations in {args.blocks} blocks, "
        f"wall {wall:.1f} s:"
    )
    for name, t in parts.items():
        print(f"  {name:<20} {t / iterations:7.3f} s  {100 * t / wall:5.1f} %")
    ratios = np.array(train_rates) / np.array(env_rates)
    print(
        f"environment alone: {max(env_rates):8.0f} control steps/s, best block (random actions, std {cfg.ppo.init_std})"
    )
    print(f"training loop:     {max(train_rates):8.0f} samples/s, best block ({samples / wall:.0f} overall)")
    ratio = float(np.median(ratios))
    print(
        f"training / environment: {ratio:.2f} median of {args.blocks} blocks "
        f"(best blocks {max(train_rates) / max(env_rates):.2f};"
        f" target >= 0.6: {'met' if ratio >= 0.6 else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
