"""Samples per second of ``repho pretrain`` (in-process and on local Ray actors) against ``repho refine``.

    .venv/bin/python bench/pretrain_throughput.py [--rounds 3] [--repeats 2] [--workers 2] [--out out/pretrain_tp]

``repho refine`` (cpu preset, naive forward-only as the preset trains, 64 worlds x 32 steps) runs
``--rounds`` x 10 iterations on lift_box 100's noisy copy; ``repho pretrain`` (default preset: 8 clips x 8
worlds x 32 steps, the same 2048 samples per iteration) runs ``--rounds`` rounds of 20 iterations on a corpus
of exactly 8 lift_box clips (seeds 100-103, ground truth and noisy), so from the second round on every clip
is built already. Each command runs ``--repeats`` times, interleaved. Printed: the mean samples/s of each
(pretrain: rounds 2 on, each round's samples over its wall time, evaluations and clip draws included;
refine: samples over the training wall time of its curves).
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys

REPHO = os.path.join(os.path.dirname(sys.executable), "repho")


def _pretrain(out: str, rounds: int, workers: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [REPHO, "pretrain", "--out", out, "--kinds", "lift_box", "--seeds-per-kind", "4", "--quiet"]
    cmd += ["--samples", str(rounds * 20 * 2048), "--workers", str(workers), "--checkpoint-minutes", "1000"]
    env = dict(os.environ)
    subprocess.run(cmd, check=True, env=env)
    with open(os.path.join(out, "curves.csv")) as fh:
        rows = list(csv.DictReader(fh))
    rates = [float(r["samples_per_s"]) for r in rows[1:]]
    return sum(rates) / len(rates)


def _refine(out: str, rounds: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.train.corpus import ClipSpec

    src = os.path.join(out, "lift_box_100.npz")
    save_sequence(ClipSpec("lift_box", 100, "noisy").load(), src)
    cmd = [REPHO, "refine", src, "--out", os.path.join(out, "r.npz"), "--samples", str(rounds * 20 * 2048)]
    subprocess.run(cmd + ["--init-policy", "none", "--quiet"], check=True)
    with open(os.path.join(out, "r.run", "curves.csv")) as fh:
        rows = list(csv.DictReader(fh))
    return float(rows[-1]["samples"]) / float(rows[-1]["elapsed_s"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="out/pretrain_tp")
    args = ap.parse_args()
    got: dict[str, list[float]] = {"refine": [], "pretrain in-process": [], f"pretrain Ray x{args.workers}": []}
    for i in range(args.repeats):
        got["refine"].append(_refine(os.path.join(args.out, "refine"), args.rounds))
        got["pretrain in-process"].append(_pretrain(os.path.join(args.out, "local"), args.rounds, 0))
        got[f"pretrain Ray x{args.workers}"].append(_pretrain(os.path.join(args.out, "ray"), args.rounds, args.workers))
        print(f"repeat {i}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in got.items()), flush=True)
    base = sum(got["refine"]) / len(got["refine"])
    for k, v in got.items():
        m = sum(v) / len(v)
        print(f"{k:22s} {m:6.0f} samples/s ({100 * m / base:5.1f} % of refine)  runs: {[round(x) for x in v]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
