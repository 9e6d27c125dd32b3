"""The tracking prior on held-out clips: zero-shot, fine-tuned from it, and trained from scratch, side by side.

    .venv/bin/python bench/prior.py [--prior repho_ros/models/prior.pt] [--modes zero_shot,finetune,scratch]
                                    [--kinds all] [--clip-seeds 1000] [--variants noisy,gt] [--train-seeds 0,1,2]
                                    [--finetune-samples 150000] [--scratch-samples 300000] [--parallel 2]
                                    [--out out/prior] [--write-manifest]

Held-out clips are generator seeds of ``repho_ros.train.corpus.HELDOUT_SEEDS`` (1000-1099), which no corpus
uses, of every kind, as their noisy file (``apply_noise(gt, None, seed)``, the default noise) and their ground
truth. Every cell (mode x clip x variant x training seed) refines the clip with the ``cpu`` preset:

- ``zero_shot``: the prior's policy only, no training (``repho refine --policy PRIOR``);
- ``finetune``: training from the prior for ``--finetune-samples`` (``refine.init_policy``);
- ``scratch``: training from scratch (``--init-policy none``) for ``--scratch-samples``.

The figure is the refined output's SR-F (and SR-B). Cells run as their own processes, ``--parallel`` at once,
with one physics and one torch thread; a cell whose ``result.json`` exists is skipped (resumable). Printed
and written (``--out/results.json``, ``--out/prior.png``): per mode and variant the mean SR-F per kind and
over the kinds, over the training seeds. ``--write-manifest`` puts these rows, each with this commit and
these settings, into the ``prior.json`` beside the prior (its ``held_out.table``; rows of other runs stay).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

MODES = ("zero_shot", "finetune", "scratch")
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


def run_cell(args) -> int:
    """One cell: refine one held-out clip in one mode; write ``result.json`` into ``args.cell_dir``."""
    from repho_ros.fileio import atomic_write
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.corpus import ClipSpec
    from repho_ros.train.refiner import Refiner

    kind, seed, variant = args.cell_clip.split(":")
    mode = args.cell_mode
    samples = {"zero_shot": 0, "finetune": args.finetune_samples, "scratch": args.scratch_samples}[mode]
    over = {
        "refine": {
            "max_samples": samples,
            "max_seconds": 0.0,
            "torch_threads": 1,
            "update_threads": 1,
            "init_policy": "" if mode == "scratch" else args.prior,
        },
        "env": {"num_threads": 1},
    }
    cfg, env_cfg = load_refine_config("cpu", overrides=over)
    seq = ClipSpec(kind, int(seed), variant).load()
    t0 = time.perf_counter()
    refiner = Refiner(seq, cfg, env_cfg, seed=args.cell_seed)
    if mode != "zero_shot":
        refiner.run()
    _, result = refiner.refine_sequence()
    out = {
        "mode": mode,
        "kind": kind,
        "clip_seed": int(seed),
        "variant": variant,
        "seed": args.cell_seed,
        "samples": refiner.samples,
        "early_stop": bool(refiner.tracked_enough),
        "wall_s": time.perf_counter() - t0,
        "SR-B": result["SR-B"],
        "SR-F": result["SR-F"],
        "policy": result.get("policy", ""),
    }
    os.makedirs(args.cell_dir, exist_ok=True)
    atomic_write(os.path.join(args.cell_dir, "result.json"), json.dumps(out, indent=1) + "\n")
    print(json.dumps(out), flush=True)
    return 0


def cell_dir(out: str, mode: str, kind: str, clip_seed: int, variant: str, seed: int) -> str:
    return os.path.join(out, mode, f"{kind}_{clip_seed}_{variant}", f"seed{seed}")


def run_cells(args, cells) -> None:
    todo = [c for c in cells if not os.path.exists(os.path.join(cell_dir(args.out, *c), "result.json"))]
    print(f"{len(cells)} cells, {len(cells) - len(todo)} done, {len(todo)} to run", flush=True)
    running: list = []
    env = {**os.environ, **ONE_THREAD}
    while todo or running:
        while todo and len(running) < args.parallel:
            c = todo.pop(0)
            d = cell_dir(args.out, *c)
            os.makedirs(d, exist_ok=True)
            cmd = [sys.executable, __file__, "--cell-mode", c[0], "--cell-clip", f"{c[1]}:{c[2]}:{c[3]}"]
            cmd += ["--cell-seed", str(c[4]), "--cell-dir", d, "--prior", args.prior]
            cmd += ["--finetune-samples", str(args.finetune_samples), "--scratch-samples", str(args.scratch_samples)]
            log = open(os.path.join(d, "log.txt"), "w")
            running.append((subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env), c, log))
        time.sleep(1.0)
        for p, c, log in list(running):
            if p.poll() is not None:
                running.remove((p, c, log))
                log.close()
                print(f"cell {'/'.join(map(str, c))}: exit {p.returncode}", flush=True)


def summarise(args, cells) -> dict:
    import numpy as np

    results = []
    for c in cells:
        path = os.path.join(cell_dir(args.out, *c), "result.json")
        if os.path.exists(path):
            with open(path) as fh:
                results.append(json.load(fh))
    table: dict = {}
    for mode in args.modes:
        for variant in args.variants:
            got = [r for r in results if r["mode"] == mode and r["variant"] == variant]
            if not got:
                continue
            per_kind = {
                k: float(np.mean([r["SR-F"] for r in got if r["kind"] == k])) for k in sorted({r["kind"] for r in got})
            }
            table[f"{mode}/{variant}"] = {
                "mean_sr_f": float(np.mean(list(per_kind.values()))),
                "mean_sr_b": float(np.mean([r["SR-B"] for r in got])),
                "per_kind_sr_f": per_kind,
                "cells": len(got),
                "mean_samples": float(np.mean([r["samples"] for r in got])),
            }
    print("\nheld-out output SR-F (mean over training seeds; kinds' mean):")
    for key, row in table.items():
        kinds = " ".join(f"{k} {v:.2f}" for k, v in row["per_kind_sr_f"].items())
        print(
            f"  {key:18s} mean {row['mean_sr_f']:.3f} ({row['cells']} cells, "
            f"{row['mean_samples']:.0f} samples) | {kinds}"
        )
    return {"table": table, "cells": results}


def plot(path: str, table: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    kinds = sorted({k for row in table.values() for k in row["per_kind_sr_f"]})
    fig, ax = plt.subplots(figsize=(max(8, len(kinds)), 4.5))
    width = 0.8 / max(1, len(table))
    for i, (key, row) in enumerate(table.items()):
        ys = [row["per_kind_sr_f"].get(k, np.nan) for k in kinds] + [row["mean_sr_f"]]
        ax.bar(np.arange(len(kinds) + 1) + i * width, ys, width, label=key)
    ax.set_xticks(np.arange(len(kinds) + 1) + 0.4 - width / 2)
    ax.set_xticklabels(kinds + ["mean"], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("output SR-F (held-out clips)")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--prior", default="prior", help="the prior checkpoint ('prior' = the shipped one)")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--kinds", default="all", help="synthetic kinds, comma-separated, or all")
    ap.add_argument("--clip-seeds", default="1000", help="held-out generator seeds (1000-1099), comma-separated")
    ap.add_argument("--variants", default="noisy,gt")
    ap.add_argument("--train-seeds", default="0,1,2")
    ap.add_argument("--finetune-samples", type=int, default=150_000)
    ap.add_argument("--scratch-samples", type=int, default=300_000)
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--out", default="out/prior")
    ap.add_argument("--write-manifest", action="store_true", help="put the figures into the prior's prior.json")
    ap.add_argument("--cell-mode", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--cell-clip", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--cell-seed", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--cell-dir", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.cell_mode:
        return run_cell(args)
    from repho_ros.synth import KINDS
    from repho_ros.train.corpus import HELDOUT_SEEDS

    args.modes = [m for m in args.modes.split(",") if m]
    args.variants = [v for v in args.variants.split(",") if v]
    kinds = list(KINDS) if args.kinds == "all" else [k for k in args.kinds.split(",") if k]
    clip_seeds = [int(s) for s in args.clip_seeds.split(",") if s]
    if any(s not in HELDOUT_SEEDS for s in clip_seeds):
        ap.error(f"held-out clip seeds are {HELDOUT_SEEDS.start}-{HELDOUT_SEEDS.stop - 1}")
    train_seeds = [int(s) for s in args.train_seeds.split(",") if s]
    cells = [
        (m, k, cs, v, s)
        for m in args.modes
        for k in kinds
        for cs in clip_seeds
        for v in args.variants
        for s in (train_seeds[:1] if m == "zero_shot" else train_seeds)  # zero-shot is deterministic
    ]
    os.makedirs(args.out, exist_ok=True)
    run_cells(args, cells)
    summary = summarise(args, cells)
    from repho_ros.cli.pretrain import code_commit
    from repho_ros.fileio import atomic_write
    from repho_ros.train.checkpoint import resolve_policy_path

    prior = resolve_policy_path(args.prior)
    summary["prior"] = str(prior)
    summary["commit"] = code_commit()
    summary["settings"] = {
        "clip_seeds": clip_seeds,
        "train_seeds": train_seeds,
        "finetune_samples": args.finetune_samples,
        "scratch_samples": args.scratch_samples,
        "command": " ".join(sys.argv),
    }
    atomic_write(os.path.join(args.out, "results.json"), json.dumps(summary, indent=1) + "\n")
    plot(os.path.join(args.out, "prior.png"), summary["table"])
    print(f"wrote {args.out}/results.json and prior.png")
    if args.write_manifest:
        manifest = prior.with_name("prior.json") if prior.name == "prior.pt" else prior.parent / "prior.json"
        data = json.loads(manifest.read_text()) if manifest.is_file() else {}
        held = data.get("held_out") or {}  # runs with other modes or kinds add their rows
        held.setdefault("table", {}).update(
            {
                k: {**row, "commit": summary["commit"], "settings": summary["settings"]}
                for k, row in summary["table"].items()
            }
        )
        data["held_out"] = held
        atomic_write(manifest, json.dumps(data, indent=2) + "\n")
        print(f"wrote the held-out figures into {manifest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
