"""Long sequences: windowed against whole-sequence refinement, against sequence length.

For each length (10 / 20 / 40 / 60 s by default) the noisy copy of a long synthetic clip (``--kind``, generator
``--seed``, noise seed = seed, as the corpus makes its noisy copies) is cut to its first L seconds (a clip shorter
than L is used whole; its true length is recorded) and refined twice with ``repho refine`` at the same total budget,
``--samples-per-s`` x L samples: in windows (``--window-s``, default the preset's, also below the automatic
threshold) and as one sequence (``--no-windows``). Every run is a subprocess whose whole process tree (the command,
its Ray instance and workers) is sampled for resident memory every 0.5 s. Per run the JSON has: the length, the
mode, samples, wall time, samples per wall-clock second, the peak resident memory of the tree [MB], SR-B, SR-F, the
valid-frame share, and the Table 1 metrics (``repho_ros.metrics.evaluate``) of the input and the output, each on its
own valid frames; windowed runs add each window's samples, wall time and peak memory.

``--address HOST:PORT`` runs the windowed refinements on that Ray cluster (e.g. two local workers started with ``ray
start --head --num-cpus 2``); without it each starts a local instance with ``--workers`` workers.

    python bench/long.py --kind long_carry_cycles --seed 1200 --lengths 10 20 40 60 --samples-per-s 2000 \\
        --out out/bench_long.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REPHO = [sys.executable, "-m", "repho_ros.cli.main"]
METRICS = ("CD-H", "CD-O", "ContRate-h", "ContDist-h", "Pen", "ObjFloat", "ObjJerk", "SR-B", "SR-F")


def tree_rss_bytes(root: int) -> int:
    """Summed resident memory [bytes] of process ``root`` and all its descendants (from /proc)."""
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    total, todo = 0, [root]
    while todo:
        pid = todo.pop()
        todo += kids.get(pid, [])
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def run_measured(cmd: list[str], log_path: Path, timeout_s: float) -> dict:
    """Run ``cmd`` (output to ``log_path``); its exit code, wall time [s] and the tree's peak RSS [MB]."""
    t0, peak = time.monotonic(), 0
    env = dict(os.environ, PYTHONPATH=str(REPO), RAY_USAGE_STATS_ENABLED="0")
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO)
        while proc.poll() is None:
            peak = max(peak, tree_rss_bytes(proc.pid))
            if time.monotonic() - t0 > timeout_s:
                proc.terminate()
            time.sleep(0.5)
    return {"rc": proc.returncode, "wall_s": time.monotonic() - t0, "peak_rss_mb": peak / 2**20}


def clip_files(kind: str, seed: int, length_s: float, folder: Path) -> tuple[Path, Path, float]:
    """The ground truth and noisy copy of ``kind`` / ``seed`` cut to its first ``length_s`` seconds, as project
    files in ``folder``; returns their paths and the true length [s]."""
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.synth import apply_noise, generate

    gt = generate(kind, seed)
    noisy = apply_noise(gt, None, seed)
    n = min(gt.num_frames, int(round(length_s * gt.fps)))
    gt, noisy = gt.slice(0, n), noisy.slice(0, n)
    gt.name, noisy.name = f"{gt.name}_{n}", f"{noisy.name}_{n}"
    folder.mkdir(parents=True, exist_ok=True)
    return save_sequence(gt, folder / "gt.npz"), save_sequence(noisy, folder / "noisy.npz"), n / gt.fps


def table1(gt_path: Path, pred_path: Path) -> dict:
    from repho_ros.data.io_repho import load_sequence
    from repho_ros.metrics import evaluate

    out = evaluate(load_sequence(gt_path), load_sequence(pred_path))
    return {k: (None if out[k] is None else float(out[k])) for k in METRICS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kind", default="long_carry_cycles")
    ap.add_argument("--seed", type=int, default=1200, help="generator seed (held-out long set: 1200-1299)")
    ap.add_argument("--lengths", type=float, nargs="+", default=[10.0, 20.0, 40.0, 60.0], help="[s]")
    ap.add_argument("--samples-per-s", type=int, default=20000, help="samples per second of motion, both modes")
    ap.add_argument("--modes", nargs="+", default=["windowed", "whole"], choices=["windowed", "whole"])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--window-s", type=float, default=None, help="window length (default: the preset's)")
    ap.add_argument("--workers", type=int, default=None, help="windows at once (default: CPUs)")
    ap.add_argument("--address", default=None, help="Ray cluster for the windowed runs")
    ap.add_argument("--timeout-min", type=float, default=15.0, help="longest run [min]")
    ap.add_argument("--work", default="out/bench_long", help="folder for clips and runs")
    ap.add_argument("--out", default="out/bench_long.json")
    args = ap.parse_args(argv)
    work = Path(args.work)
    from repho_ros.train.config import load_refine_config

    window_s = args.window_s or load_refine_config(args.preset)[0].windows.window_s
    rows = []
    for length in args.lengths:
        folder = work / f"{args.kind}_{args.seed}_{int(length)}s"
        gt_path, noisy_path, true_s = clip_files(args.kind, args.seed, length, folder)
        samples = int(round(args.samples_per_s * true_s))
        for mode in args.modes:
            pred = folder / f"{mode}.npz"
            cmd = REPHO + ["refine", str(noisy_path), "--out", str(pred), "--preset", args.preset]
            cmd += ["--samples", str(samples), "--quiet"]
            if mode == "whole":
                cmd += ["--no-windows"]
            else:
                cmd += ["--window-s", str(window_s)]  # also below the automatic threshold
                cmd += ["--workers", str(args.workers)] if args.workers else []
                cmd += ["--address", args.address] if args.address else []
            run = run_measured(cmd, folder / f"{mode}.log", 60.0 * args.timeout_min)
            row = {"kind": args.kind, "seed": args.seed, "length_s": true_s, "mode": mode, "samples": samples, **run}
            if run["rc"] == 0 and pred.is_file():
                from repho_ros.data.io_repho import load_sequence

                out = load_sequence(pred)
                row["samples_run"] = int(out.meta.get("samples", samples))  # whole PPO iterations per window
                row["samples_per_s"] = row["samples_run"] / run["wall_s"]
                row["valid_fraction"] = float(np.mean(out.valid))
                row["refined"] = table1(gt_path, pred)
                row["input"] = table1(gt_path, noisy_path)
                if mode == "windowed" and Path(str(pred)[:-4] + ".run", "windows.json").is_file():
                    info = json.loads(Path(str(pred)[:-4] + ".run", "windows.json").read_text())
                    row["plan"] = info["plan"]
                    row["windows"] = [
                        json.loads(p.read_text())["window"]
                        for p in sorted(Path(str(pred)[:-4] + ".run", "windows").glob("w*/done.json"))
                    ]
                    row["handovers"] = out.meta.get("handovers", [])
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k not in ("windows", "plan")}), flush=True)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.out).write_text(json.dumps({"args": vars(args), "runs": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
