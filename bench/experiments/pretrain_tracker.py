"""Pretrain a tracking policy on clean synthetic clips, to fine-tune on a noisy one (the paper starts
RePHO from a pretrained tracker, InterMimic's, trained on clean motion capture).

    .venv/bin/python bench/experiments/pretrain_tracker.py [--clips lift_box:2,lift_box:3] [--minutes 12]
                                               [--rounds 1] [--out models/tracker_body.pt]

Trains the cpu preset (both directions, kinematic updates as start states only) on the ground truth of
each clip in turn, ``--minutes`` in all split evenly over ``--rounds`` passes through the clips, each
stage starting from the previous stage's weights. The evaluation clip of the benchmarks (lift_box
seed 0) should not be among the clips. Writes a refiner checkpoint whose policies
``repho refine --init-policy`` (or ``refine.init_policy``) loads.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from repho_ros.synth import generate  # noqa: E402
from repho_ros.train.config import load_refine_config  # noqa: E402
from repho_ros.train.progress import format_progress  # noqa: E402
from repho_ros.train.refiner import Refiner  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", default="lift_box:2,lift_box:3", help="kind:seed, comma-separated")
    ap.add_argument("--minutes", type=float, default=12.0)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="models/tracker_body.pt")
    args = ap.parse_args()
    clips = [(c.split(":")[0], int(c.split(":")[1])) for c in args.clips.split(",")]
    stage_s = 60.0 * args.minutes / (len(clips) * args.rounds)
    t0 = time.perf_counter()
    for rnd in range(args.rounds):
        for i, (kind, seed) in enumerate(clips):
            cfg, env_cfg = load_refine_config(
                "cpu", ablation="dual_init_only", overrides={"refine": {"max_seconds": stage_s, "init_policy": ""}}
            )
            refiner = Refiner(generate(kind, seed), cfg, env_cfg, seed=args.seed + 100 * rnd + i)
            if rnd or i:
                refiner.load(args.out, weights_only=True)
            last = [0.0]

            def progress(stats, tag=f"{kind}:{seed} r{rnd}", last=last):
                if stats["evaluated"] or time.perf_counter() - last[0] > 30:
                    last[0] = time.perf_counter()
                    print(f"[{tag}] " + format_progress(stats), flush=True)

            refiner.run(progress=progress)
            refiner.save(args.out)
            print(
                f"stage {kind}:{seed} round {rnd}: eval SR-F {refiner.last_eval.get('SR-F', float('nan')):.2f}, "
                f"{refiner.samples} samples, total {(time.perf_counter() - t0) / 60:.1f} min -> {args.out}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
