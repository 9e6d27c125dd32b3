"""Same budget, same seed: full RePHO vs naive training (uniform RSI, no updates, forward only).
Prints both SR-F values (refined output, and best periodic evaluation) and the samples each needed to
reach the naive run's final SR-F (first periodic evaluation at or above it).

    .venv/bin/python bench/refine_ablation.py [--minutes 20] [--rows naive,full] [--kind lift_box] [--samples N]

``--kind`` picks another synthetic kind (seed 0, default noise), e.g. one without a lifted object;
``--samples`` gives every row the same sample budget instead of the same wall time (fair on a shared CPU).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from refine_common import add_run_arguments, best_eval_sr_f, bundled_clip, samples_to_reach, timed_refine  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap)
    ap.add_argument("--rows", default="naive,full", help="ablation rows (repho_ros.train.config.ABLATIONS)")
    ap.add_argument("--samples", type=int, default=0, help="sample budget per row (0 = use --minutes)")
    args = ap.parse_args()
    _, noisy = bundled_clip(args.kind, 0)
    budget = f"{args.samples} samples" if args.samples else f"{args.minutes} min"
    print(f"clip: {args.kind} seed 0, default noise; {budget} per row", flush=True)
    runs = {}
    for row in args.rows.split(","):
        refiner, _, result, wall = timed_refine(noisy, args.minutes, args.seed, ablation=row, samples=args.samples,
                                                  tag=row)
        runs[row] = (refiner, result, wall)

    base_row = "naive" if "naive" in runs else next(iter(runs))
    base = runs[base_row][1]["SR-F"]
    print("\nSR-F (output): the refined output (restarts after failures); eval SR-F: periodic deterministic rollouts")
    print(f"from frame 0 without restarts. Samples to reach: first evaluation with eval SR-F >= the {base_row} run's")
    print(f"final output SR-F ({base:.2f}); evaluations have no restarts, so this is the stricter reading.\n")
    print("| ablation | SR-B | SR-F (output) | best eval SR-F | samples | wall [min] | samples to reach |")
    print("|---|---|---|---|---|---|---|")
    for row, (refiner, result, wall) in runs.items():
        need = samples_to_reach(refiner.curves.rows, base) if base > 0 else 0
        print(f"| {row} | {result['SR-B']:.0f} | {result['SR-F']:.2f} | {best_eval_sr_f(refiner.curves.rows):.2f} | {refiner.samples} | "
              f"{wall / 60:.1f} | {'never' if need is None else need} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
