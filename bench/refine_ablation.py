"""Same budget, same seed: full RePHO vs naive training (uniform RSI, no updates, forward only).
Prints both SR-F values (refined output, and best periodic evaluation), the samples each needed to
reach the naive run's final SR-F (first periodic evaluation at or above it), and the Table 1 metrics
of the noisy input and of every row's refined output. Each row's output, curves and buffer plot go to
``--out/<row>/``.

    .venv/bin/python bench/refine_ablation.py [--minutes 20] [--rows naive,full] [--kind lift_box] [--samples N]
                                            [--out out/bench_ablation]

``--kind`` picks another synthetic kind (seed 0, default noise), e.g. one without a lifted object;
``--samples`` gives every row the same sample budget instead of the same wall time (fair on a shared CPU).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from refine_common import (  # noqa: E402
    add_run_arguments,
    best_eval_sr_f,
    bundled_clip,
    metric_table,
    samples_to_reach,
    timed_refine,
)

from repho_ros.data.io_repho import save_sequence  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap)
    ap.add_argument("--rows", default="naive,full", help="ablation rows (repho_ros.train.config.ABLATIONS)")
    ap.add_argument("--samples", type=int, default=0, help="sample budget per row (0 = use --minutes)")
    ap.add_argument("--out", default="out/bench_ablation", help="folder for each row's outputs")
    args = ap.parse_args()
    gt, noisy = bundled_clip(args.kind, 0)
    budget = f"{args.samples} samples" if args.samples else f"{args.minutes} min"
    print(f"clip: {args.kind} seed 0, default noise; {budget} per row", flush=True)
    runs, outputs = {}, {}
    for row in args.rows.split(","):
        refiner, refined, result, wall = timed_refine(
            noisy, args.minutes, args.seed, ablation=row, samples=args.samples, tag=row
        )
        runs[row] = (refiner, result, wall)
        outputs[row] = refined
        row_dir = os.path.join(args.out, row)
        os.makedirs(row_dir, exist_ok=True)
        save_sequence(refined, os.path.join(row_dir, "refined.npz"))
        refiner.curves.write_csv(os.path.join(row_dir, "curves.csv"))
        refiner.curves.write_png(os.path.join(row_dir, "curves.png"), title=f"{args.kind}, cpu preset, {row}")
        refiner.buffer.plot(os.path.join(row_dir, "buffer.png"))

    base_row = "naive" if "naive" in runs else next(iter(runs))
    base = runs[base_row][1]["SR-F"]
    print("\nSR-F (output): the refined output (restarts after failures); eval SR-F: periodic deterministic rollouts")
    print("from frame 0 without restarts, of the live or (average_decay > 0) the averaged actor. Samples to reach:")
    print(f"first evaluation with eval SR-F >= the {base_row} run's final output SR-F ({base:.2f}); evaluations")
    print("have no restarts, so this is the stricter reading.\n")
    print("| ablation | SR-B | SR-F (output) | best eval SR-F | samples | wall [min] | samples to reach |")
    print("|---|---|---|---|---|---|---|")
    for row, (refiner, result, wall) in runs.items():
        need = samples_to_reach(refiner.curves.rows, base) if base > 0 else 0
        print(
            f"| {row} | {result['SR-B']:.0f} | {result['SR-F']:.2f} | {best_eval_sr_f(refiner.curves.rows):.2f} "
            f"| {refiner.samples} | "
            f"{wall / 60:.1f} | {'never' if need is None else need} |"
        )
    table, _ = metric_table(gt, {"noisy input": noisy, **outputs})
    print("\nTable 1 metrics of each refined output (on its own valid frames):\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
