"""Control steps/s of TrackingEnv (physics + observation + reward + resets) vs raw physics.

For each preset and world count it times, in one run on the same model and world count:
  raw: ``mujoco.batch.Batch.step`` (``substeps`` mj_steps per control step) of the same worlds and
       thread count, controls fixed at the reference pose;
  env: ``TrackingEnv.step`` with zero actions (residual = reference pose), observations and rewards.
and prints both with their ratio (target >= 0.8), the median of the per-block ratios, and the
environment's own cost per world and control step. ``--python-only`` instead times the environment's
own work alone: ``TrackingEnv.step`` with the physics call skipped (worlds frozen at their reset
states; resets still happen at the clip end), as main-thread CPU time (``time.thread_time``, median
per step). Other load on a shared machine still moves it by 10-20 %: compare runs made back to back.
``--numpy`` runs the environment's plain-numpy path (``TrackingEnv(kernels=False)``) instead of its
compiled kernels (for before/after comparisons).
Usage:
  python bench/env_throughput.py [--envs 64,256] [--steps 30] [--blocks 8] [--threads 0] [--presets full,body]
  python bench/env_throughput.py --python-only [--envs 64,128] [--presets body,full] [--numpy]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from mujoco import batch as mjbatch  # noqa: E402

from repho_ros.sim import EnvConfig, Reference, SimConfig, TrackingEnv, build_model_for  # noqa: E402
from test.fixtures import standing_box_sequence  # noqa: E402


class _Raw:
    """The same worlds without the environment: Batch.step of substeps with fixed controls."""

    def __init__(self, hoi, ref, n: int, threads: int):
        self.b = mjbatch.Batch(hoi.model, n, min(n, threads or (os.cpu_count() or 1)), persistent=True)
        self.b.bind("qpos")[:] = ref.qpos[0]
        self.b.bind("ctrl")[:] = ref.qpos[0, hoi.hinge_qpos]
        self.b.forward()
        self.nstep, self.n = hoi.substeps, n

    def run(self, steps: int) -> float:
        stage = mujoco.mjtStage.mjSTAGE_VEL.value
        t0 = time.perf_counter()
        for _ in range(steps):
            self.b.step(nstep=self.nstep, stage=stage)
        return self.n * steps / (time.perf_counter() - t0)


class _Env:
    def __init__(self, hoi, ref, n: int, threads: int, kernels: bool = True):
        self.env = TrackingEnv(hoi, ref, EnvConfig(num_threads=threads), n, seed=0, kernels=kernels)
        self.a = torch.zeros(n, self.env.num_actions)
        self.n = n

    def run(self, steps: int) -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            self.env.step(self.a)
        rate = self.n * steps / (time.perf_counter() - t0)
        self.env.pop_finished_rollouts()
        return rate


def measure(
    hoi, ref, n: int, steps: int, threads: int, blocks: int, kernels: bool = True
) -> tuple[float, float, float]:
    """Best raw and env rates over ``blocks`` interleaved blocks, and the median per-block ratio.

    Interleaving and taking the best block keep other load on the machine out of the ratio.
    """
    raw, env = _Raw(hoi, ref, n, threads), _Env(hoi, ref, n, threads, kernels)
    raw.run(3)
    env.run(3)
    r, e = [], []
    for _ in range(blocks):
        r.append(raw.run(steps))
        e.append(env.run(steps))
    return max(r), max(e), float(np.median(np.array(e) / np.array(r)))


def python_only(hoi, ref, n: int, threads: int, steps: int = 300, kernels: bool = True) -> float:
    """Median main-thread CPU time [us] per world and control step of TrackingEnv.step without physics."""
    env = _Env(hoi, ref, n, threads, kernels)
    env.run(3)
    env.env.worlds.batch.step = lambda nstep, stage: None  # physics skipped; everything else runs
    times = []
    for i in range(steps):
        t0 = time.thread_time()
        env.env.step(env.a)
        times.append(time.thread_time() - t0)
        if i % 50 == 49:
            env.env.pop_finished_rollouts()
    return 1e6 * float(np.median(times)) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", default="64", help="comma-separated world counts")
    ap.add_argument("--steps", type=int, default=30, help="control steps per block")
    ap.add_argument("--blocks", type=int, default=8, help="interleaved raw/env blocks")
    ap.add_argument("--threads", type=int, default=0, help="physics threads (0 = all cores)")
    ap.add_argument("--presets", default="full,body")
    ap.add_argument("--frames", type=int, default=120, help="reference length (standing fixture)")
    ap.add_argument("--python-only", action="store_true", help="time the environment's own work (no physics)")
    ap.add_argument("--numpy", action="store_true", help="the environment's plain-numpy path (kernels=False)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    seq = standing_box_sequence(args.frames)
    threads = args.threads or os.cpu_count()
    if args.python_only:
        print(f"{'preset':<6} {'worlds':>6} {'env CPU us/world-step (no physics)':>35}")
        for n in (int(x) for x in args.envs.split(",")):
            for preset in args.presets.split(","):
                hoi = build_model_for(seq, SimConfig(preset=preset))
                ref = Reference.from_sequence(seq, hoi)
                us = python_only(hoi, ref, n, args.threads, kernels=not args.numpy)
                print(f"{preset:<6} {n:>6d} {us:>35.1f}", flush=True)
        return
    print(
        f"cores={os.cpu_count()} physics_threads={threads} steps/block={args.steps} blocks={args.blocks} "
        f"(control steps/s = worlds x control steps per second; 1 control step = 4 x mj_step)"
    )
    print(
        f"{'preset':<6} {'actuators':>9} {'worlds':>6} {'raw steps/s':>12} {'env steps/s':>12} {'ratio':>6} "
        f"{'median':>7} {'env us/world':>12}"
    )
    for n in (int(x) for x in args.envs.split(",")):
        for preset in args.presets.split(","):
            hoi = build_model_for(seq, SimConfig(preset=preset))
            ref = Reference.from_sequence(seq, hoi)
            raw, env, med = measure(hoi, ref, n, args.steps, args.threads, args.blocks, not args.numpy)
            print(
                f"{preset:<6} {hoi.nu:>9d} {n:>6d} {raw:>12.0f} {env:>12.0f} {env / raw:>6.2f} {med:>7.2f} "
                f"{1e6 * (1 / env - 1 / raw):>12.1f}",
                flush=True,
            )


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
