"""Evaluation SR-F against samples (and against CPU seconds) for preset variants, at one sample budget.

Each variant is a name and a list of preset overrides; every variant trains on the same clip with the same
seed and budget, in its own process (``--parallel`` at a time, one physics thread each when more than one
runs). Prints, per variant, the samples and CPU seconds at which the periodic evaluation (live or averaged
actor) first reached each SR-F level, the best evaluation and the output SR-F, and writes
``--out/curves_<variant>.csv``, ``--out/results.json`` and ``--out/sr_f_vs_samples.png``.

    .venv/bin/python bench/sample_efficiency.py --samples 400000 --kind lift_box --clip-seed 0 --seed 0 \\
        --variant "old:refine.ppo.actor_hidden_dims=[512,256,128];refine.ppo.critic_hidden_dims=[512,256,128];refine.ppo.num_learning_epochs=5;refine.ppo.num_mini_batches=4" \\
        --variant "new:" [--parallel 2] [--out out/sample_efficiency]

A variant's overrides are ``KEY=VALUE`` items separated by ``;`` (VALUE is YAML), applied to ``--preset``.
CPU seconds are the training process's own (``time.process_time``): less moved by other load on the
machine than wall time, so variants run side by side can be compared by them too.
"""  # noqa: E501 - the example is a command line to copy whole

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, ".."))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

LEVELS = (0.3, 0.5, 0.8, 1.0)


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, _, rest = text.partition(":")
    return name.strip(), [item for item in rest.split(";") if item.strip()]


def run_variant(job: dict) -> dict:
    """Train one variant to the sample budget; returns its curve rows and result (runs in a subprocess)."""
    import torch
    from refine_common import bundled_clip, eval_values, parse_overrides

    from repho_ros.metrics import evaluate
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.progress import format_progress
    from repho_ros.train.refiner import Refiner

    torch.set_num_threads(1)
    over = parse_overrides(job["overrides"])
    over.setdefault("refine", {}).update(max_seconds=0.0, max_samples=job["samples"])
    if job["physics_threads"]:
        over.setdefault("env", {})["num_threads"] = job["physics_threads"]
    cfg, env_cfg = load_refine_config(job["preset"], ablation=job["ablation"], overrides=over)
    if job["physics_threads"] == 1:
        cfg.update_threads = 1
    gt, noisy = bundled_clip(job["kind"], job["clip_seed"])
    refiner = Refiner(noisy, cfg, env_cfg, seed=job["seed"])
    cpu0, wall0 = time.process_time(), time.perf_counter()
    rows = []

    def progress(stats):
        stats = dict(stats, cpu_s=time.process_time() - cpu0, wall_s=time.perf_counter() - wall0)
        rows.append({k: v for k, v in stats.items() if isinstance(v, (int, float, str))})
        if stats["evaluated"] and stats["iteration"] % 20 == 0:
            print(f"[{job['name']}] " + format_progress(stats) + f" | cpu {stats['cpu_s']:.0f} s", flush=True)

    refiner.run(progress=progress)
    refined, result = refiner.refine_sequence()
    metrics = {k: v for k, v in evaluate(gt, refined).items() if isinstance(v, (int, float)) or v is None}
    first = {}
    for level in LEVELS:
        hit = next((r for r in rows if any(v >= level - 1e-9 for v in eval_values(r))), None)
        first[str(level)] = (
            None if hit is None else {"samples": hit["samples"], "cpu_s": hit["cpu_s"], "wall_s": hit["wall_s"]}
        )
    best = max((v for r in rows for v in eval_values(r)), default=0.0)
    return {
        "name": job["name"],
        "overrides": job["overrides"],
        "rows": rows,
        "first": first,
        "best_eval": best,
        "output": {"SR-B": result["SR-B"], "SR-F": result["SR-F"], "policy": result["policy"]},
        "metrics": metrics,
        "samples": refiner.samples,
        "cpu_s": rows[-1]["cpu_s"] if rows else 0.0,
        "wall_s": time.perf_counter() - wall0,
    }


def plot(results: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from refine_common import eval_values

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for res in results:
        pts = [(r["samples"], r["cpu_s"], max(eval_values(r))) for r in res["rows"] if eval_values(r)]
        if not pts:
            continue
        s, c, v = zip(*pts)
        axes[0].plot([x / 1000 for x in s], v, label=res["name"], lw=1)
        axes[1].plot(c, v, label=res["name"], lw=1)
    axes[0].set_xlabel("samples [k]")
    axes[1].set_xlabel("training process CPU [s]")
    for ax in axes:
        ax.set_ylabel("evaluation SR-F (best of live / averaged actor)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variant", action="append", required=True, help="NAME:KEY=VALUE;KEY=VALUE...")
    ap.add_argument("--samples", type=int, default=400000)
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--ablation", default="preset")
    ap.add_argument("--kind", default="lift_box")
    ap.add_argument("--clip-seed", type=int, default=0, help="generator + noise seed of the clip")
    ap.add_argument("--seed", type=int, default=0, help="training seed")
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--out", default="out/sample_efficiency")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    jobs = []
    for text in args.variant:
        name, overrides = parse_variant(text)
        jobs.append(
            {
                "name": name,
                "overrides": overrides,
                "samples": args.samples,
                "preset": args.preset,
                "ablation": args.ablation,
                "kind": args.kind,
                "clip_seed": args.clip_seed,
                "seed": args.seed,
                "physics_threads": 1 if args.parallel > 1 else 0,
            }
        )
    with mp.get_context("spawn").Pool(max(1, args.parallel)) as pool:
        results = pool.map(run_variant, jobs, chunksize=1)
    title = f"{args.kind} (clip seed {args.clip_seed}), training seed {args.seed}, {args.samples // 1000}k samples"
    print(f"\n{title}")
    print(
        "| variant | "
        + " | ".join(f"first eval >= {lv} [k samples / CPU s]" for lv in LEVELS)
        + " | best eval | output SR-B / SR-F | CPU s | wall s |"
    )
    print("|---" * (len(LEVELS) + 5) + "|")
    for res in results:
        cells = [
            "never"
            if res["first"][str(lv)] is None
            else f"{res['first'][str(lv)]['samples'] / 1000:.0f}k / {res['first'][str(lv)]['cpu_s']:.0f}"
            for lv in LEVELS
        ]
        out = res["output"]
        print(
            f"| {res['name']} | " + " | ".join(cells) + f" | {res['best_eval']:.2f} | {out['SR-B']:.0f} / "
            f"{out['SR-F']:.2f} | {res['cpu_s']:.0f} | {res['wall_s']:.0f} |"
        )
        with open(os.path.join(args.out, f"curves_{res['name']}.csv"), "w") as fh:
            keys = sorted({k for r in res["rows"] for k in r})
            fh.write(",".join(keys) + "\n")
            for r in res["rows"]:
                fh.write(",".join(str(r.get(k, "")) for k in keys) + "\n")
    with open(os.path.join(args.out, "results.json"), "w") as fh:
        json.dump([{k: v for k, v in r.items() if k != "rows"} for r in results], fh, indent=1, default=str)
    plot(results, os.path.join(args.out, "sr_f_vs_samples.png"), title)
    print(f"wrote {args.out}/results.json, sr_f_vs_samples.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
