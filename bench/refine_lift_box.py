"""Target: on the bundled lift-and-place clip with default noise, the cpu preset reaches SR-F >= 0.8 in
20 minutes on 2 cores, and the refined output improves on the noisy input in ContRate-h, ContDist-h,
Pen, ObjFloat and ObjJerk. Prints those numbers and the time taken.

    .venv/bin/python bench/refine_lift_box.py [--minutes 20] [--seed 0] [--out out/bench_lift_box]
                                              [--kind lift_box] [--gt-input] [--ablation preset]

``--kind`` runs the same measurement on another synthetic kind (seed 0, default noise) and
``--gt-input`` refines the clean ground truth instead of its noisy copy (to separate learning from noise).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from refine_common import (  # noqa: E402
    IMPROVE_KEYS,
    add_run_arguments,
    bundled_clip,
    metric_table,
    timed_refine,
)

from repho_ros.data.io_repho import save_sequence  # noqa: E402
from repho_ros.metrics.report import HIGHER_IS_BETTER  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(ap)
    ap.add_argument("--out", default="out/bench_lift_box")
    ap.add_argument("--gt-input", action="store_true", help="refine the clean ground truth, not the noisy copy")
    ap.add_argument(
        "--ablation",
        default="preset",
        help="Table 3 row (repho_ros.train.config.ABLATIONS); preset = the cpu preset as it is",
    )
    args = ap.parse_args()
    gt, noisy = bundled_clip(args.kind, 0)
    if args.gt_input:
        noisy = gt
    refiner, refined, result, wall = timed_refine(
        noisy, args.minutes, args.seed, ablation=args.ablation, tag=args.ablation
    )
    os.makedirs(args.out, exist_ok=True)
    save_sequence(refined, os.path.join(args.out, "refined.npz"))
    refiner.curves.write_csv(os.path.join(args.out, "curves.csv"))
    refiner.curves.write_png(os.path.join(args.out, "curves.png"), title=f"{args.kind}, cpu preset, {args.ablation}")
    refiner.buffer.plot(os.path.join(args.out, "buffer.png"))
    table, values = metric_table(
        gt, {"GT input" if args.gt_input else "noisy input": noisy, "RePHO (refined)": refined}
    )
    print(table)
    print(
        f"\nwall {wall / 60:.1f} min, {refiner.samples} samples, SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}"
        f" (target >= 0.8: {'met' if result['SR-F'] >= 0.8 else 'NOT met'})"
    )
    a, b = values["GT input" if args.gt_input else "noisy input"], values["RePHO (refined)"]
    for k in IMPROVE_KEYS:
        if a[k] is None or b[k] is None:
            print(f"  {k}: undefined")
            continue
        better = b[k] > a[k] if k in HIGHER_IS_BETTER else b[k] < a[k]
        print(f"  {k}: {a[k]:.2f} -> {b[k]:.2f} ({'improved' if better else 'NOT improved'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
