"""Which reading of a resting object is closer to the ground truth: the clean-up's, or where the hands pick it up?

For each synthetic clip (the generator's ground truth and its default noise), the two clean-ups of the noisy
input (``SimConfig.carry_rest_in_place`` off and on, ``train/rest_trial.py``'s runs where they differ by at
least ``--min-move`` m) and, per run, the largest move between them and each reading's mean horizontal
distance of the object from the ground truth's [cm].

    .venv/bin/python bench/experiments/rest_readings.py --clips carry_box:0,lift_box:7 [--min-move 0.05]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import numpy as np  # noqa: E402


def main() -> int:
    from refine_common import bundled_clip

    from repho_ros.sim import Reference, build_model_for
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.rest_trial import differing_runs, pick_up_reading

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", default="carry_box:0,lift_box:7", help="KIND:SEED,... (noise seed = clip seed)")
    ap.add_argument("--min-move", type=float, default=0.05, help="least move of a run [m]")
    ap.add_argument("--preset", default="cpu")
    args = ap.parse_args()
    _, env_cfg = load_refine_config(args.preset)
    print("| clip | frames | largest move [cm] | clean-up to GT [cm] | pick-up reading to GT [cm] | closer |")
    print("|---|---|---|---|---|---|")
    for spec in args.clips.split(","):
        kind, seed = spec.split(":")
        gt, noisy = bundled_clip(kind, int(seed))
        hoi = build_model_for(noisy, env_cfg.sim)
        first, other = Reference.from_sequence(noisy, hoi), pick_up_reading(noisy, hoi)
        o = hoi.obj_qpos.start
        a, b, g = first.qpos[:, o : o + 2], other.qpos[:, o : o + 2], gt.obj.trans_m[:, :2]
        for lo, hi in differing_runs(first.qpos, other.qpos, o, args.min_move):
            move = np.linalg.norm(a[lo:hi] - b[lo:hi], axis=1).max()
            da = np.linalg.norm(a[lo:hi] - g[lo:hi], axis=1).mean()
            db = np.linalg.norm(b[lo:hi] - g[lo:hi], axis=1).mean()
            closer = "pick-up" if db < da - 0.01 else "clean-up" if da < db - 0.01 else "level"
            print(
                f"| {spec} | {lo}-{hi - 1} | {100 * move:.1f} | {100 * da:.1f} | {100 * db:.1f} | {closer} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
