"""The paper's Table 3 on a suite of synthetic clips: every ablation row on every clip at one sample budget.

    .venv/bin/python bench/table3.py [--samples 300000] [--rows naive,...,full] [--suite default|hard]
                                     [--clips lift_box:0,...] [--seeds 0] [--preset cpu] [--parallel 2]
                                     [--out out/table3] [--set refine.direction_split=failing ...] [--refine-input gt]

Suites (``--suite``): ``default`` is five kinds at generator seed 0 (lift_box, carry_box, push_box,
sit_stool, turn_ball) with the default noise; ``hard`` is the 12 short kinds (``repho_ros.synth.KINDS``,
the first 12 of ``repho synth --list``), kind i at the held-out generator seed 1100 + i
(:data:`HARD_FIRST_SEED`; no pretraining corpus uses seeds 1000-1199), with the hard noise profile
(``NoiseConfig.hard()``: the default noise plus reconstruction failure events, docs/SYNTH.md). A clip's
noise seed is its generator seed. ``--clips KIND:SEED,...`` replaces the suite's clips and keeps its
noise. Rows:
``repho_ros.train.config.ABLATIONS``. Every cell (row x clip x training seed) gets ``--samples``
samples and runs as its own process with one physics thread and one torch thread; ``--parallel``
cells run side by side (2 = both cores). Resumable: a cell whose ``result.json`` exists is skipped,
and an unfinished cell continues from its checkpoint. Each cell writes ``refined.npz``,
``checkpoint.pt``, ``curves.csv/png``, ``buffer.png``, ``log.txt`` and ``result.json`` to
``--out/<row>/<kind>_<seed>/seed<S>/`` (``<kind>_<seed>_hard`` for the hard suite's noisy files,
``<kind>_<seed>_gt`` with ``--refine-input gt``, the same ground truth in both suites).

``--refine-input gt`` refines each clip's ground truth instead of its noisy file: what a row reaches
when the reconstruction has no error, so what is left below 1.00 there is the physics' and the policy's.

Printed and written (``--out/results.json``, ``results.csv``, ``sr_f_vs_samples.png``):
Table 3 (SR-B and SR-F of the refined output per row, the mean over clips and seeds, and per clip),
the Table 1 metrics per row pooled over the suite on each output's own valid frames (the noisy input
as a row too), and the samples each cell needed to reach eval SR-F ``--target`` (first periodic
evaluation, live or averaged actor, at or above it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
import warnings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from refine_common import bundled_clip, eval_values, held_curve, parse_overrides, samples_to_reach  # noqa: E402

from repho_ros.train.config import ABLATIONS, load_refine_config  # noqa: E402

ROWS = tuple(ABLATIONS)  # the paper's order: naive ... full
DEFAULT_CLIPS = "lift_box:0,carry_box:0,push_box:0,sit_stool:0,turn_ball:0"
#: The hard suite's first generator seed: kind ``KINDS[i]`` is generated (and noised) with seed 1100 + i.
HARD_FIRST_SEED = 1100
SUITES = ("default", "hard")


def suite_clips(suite: str) -> str:
    """The ``--clips`` text of a suite (:data:`SUITES`)."""
    from repho_ros.synth import KINDS

    return DEFAULT_CLIPS if suite == "default" else ",".join(f"{k}:{HARD_FIRST_SEED + i}" for i, k in enumerate(KINDS))


def suite_clip(kind: str, seed: int, suite: str):
    """(gt, noisy) of a clip of ``suite``: ``generate(kind, seed)`` and its noisy copy with the suite's noise
    profile, noise seed = ``seed``."""
    if suite == "default":
        return bundled_clip(kind, seed)
    from repho_ros.synth import NoiseConfig, apply_noise, generate

    gt = generate(kind, seed)
    return gt, apply_noise(gt, NoiseConfig.hard(), seed)


ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


def parse_clips(text: str) -> list[tuple[str, int]]:
    """``"lift_box:0,sit_stool:3"`` -> ``[("lift_box", 0), ("sit_stool", 3)]`` (seed 0 when omitted)."""
    from repho_ros.errors import InputError
    from repho_ros.synth import KINDS

    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        kind, _, seed = item.partition(":")
        if kind not in KINDS:
            raise InputError("--clips", f"unknown kind {kind!r}; known: {sorted(KINDS)}")
        try:
            out.append((kind, int(seed or 0)))
        except ValueError:
            raise InputError("--clips", f"noise seed of {item!r} is not an integer") from None
    return out


def clip_name(kind: str, seed: int) -> str:
    return f"{kind}_{seed}"


def cell_dir(
    out: str, row: str, kind: str, clip_seed: int, seed: int, refine_input: str = "noisy", suite: str = "default"
) -> str:
    """A cell's folder; a ground-truth cell's clip folder ends in ``_gt`` and a hard noisy file's in ``_hard``,
    so that no cell resumes, or is taken for, another input's cell in the same ``--out``."""
    clip = clip_name(kind, clip_seed) + ("_gt" if refine_input == "gt" else "_hard" if suite == "hard" else "")
    return os.path.join(out, row, clip, f"seed{seed}")


# --------------------------------------------------------------------------- one cell (child process)
def run_cell(args) -> int:
    """Train one row on one clip; write the outputs and ``result.json`` into ``args.cell_dir``."""
    from refine_common import best_eval_sr_f

    from repho_ros.data.io_repho import save_sequence
    from repho_ros.fileio import atomic_write
    from repho_ros.metrics import compute_frame_metrics, totals_from_frames
    from repho_ros.train.progress import format_progress
    from repho_ros.train.refiner import Refiner

    kind, clip_seed = parse_clips(args.cell_clip)[0]
    d = args.cell_dir
    os.makedirs(d, exist_ok=True)
    gt, noisy = suite_clip(kind, clip_seed, args.suite)
    source = gt if args.refine_input == "gt" else noisy  # the sequence this cell refines
    over = {
        "refine": {
            "max_samples": args.samples,
            "max_seconds": 0.0,
            "torch_threads": 1,
            "update_threads": args.update_threads,
        },
        "env": {"num_threads": 1},
    }
    parse_overrides(args.set, over)  # --set: preset overrides of every row
    cfg, env_cfg = load_refine_config(args.preset, ablation=args.cell_row, overrides=over)
    refiner = Refiner(source, cfg, env_cfg, seed=args.cell_seed)
    ckpt = os.path.join(d, "checkpoint.pt")
    if os.path.exists(ckpt):
        refiner.load(ckpt)
        print(f"resumed at {refiner.samples} samples", flush=True)
    last = [0.0]
    tag = f"{args.cell_row} {clip_name(kind, clip_seed)} s{args.cell_seed}"

    def progress(stats):
        if stats["evaluated"] or time.perf_counter() - last[0] > 30:
            last[0] = time.perf_counter()
            print(f"[{tag}] " + format_progress(stats), flush=True)

    t0 = time.perf_counter()
    refiner.run(progress=progress, checkpoint_path=ckpt)
    refined, result = refiner.refine_sequence()
    save_sequence(refined, os.path.join(d, "refined.npz"))
    refiner.curves.write_csv(os.path.join(d, "curves.csv"))
    refiner.curves.write_png(os.path.join(d, "curves.png"), title=f"{tag}, {args.preset} preset")
    refiner.buffer.plot(os.path.join(d, "buffer.png"))
    totals = {"output": totals_from_frames(compute_frame_metrics(gt, refined))}
    if args.cell_row == args.input_row:  # the refined input's metrics once per clip
        totals["input"] = totals_from_frames(compute_frame_metrics(gt, source))
    curve = [(int(r["samples"]), max(eval_values(r))) for r in refiner.curves.rows if eval_values(r)]
    out = {
        "row": args.cell_row,
        "clip": clip_name(kind, clip_seed),
        "seed": args.cell_seed,
        "samples": refiner.samples,
        "wall_s": time.perf_counter() - t0,
        "SR-B": result["SR-B"],
        "SR-F": result["SR-F"],
        "IntKeep": totals["output"].result()["IntKeep"],
        "policy": result["policy"],
        "best_eval_sr_f": best_eval_sr_f(refiner.curves.rows),
        "coverage": refiner.buffer.coverage(),
        "segments": refiner.buffer.target_version,
        "samples_to_target": samples_to_reach(refiner.curves.rows, args.target),
        "target": args.target,
        "overrides": list(args.set),
        "refine_input": args.refine_input,
        "suite": args.suite,
        "method": {  # what the row and the overrides resolved to
            "dual": cfg.dual,
            "direction_split": cfg.direction_split,
            "forward_share": cfg.forward_share,
            "adaptive_sampling": cfg.buffer.adaptive_sampling,
            "kinematic_updates": cfg.buffer.kinematic_updates,
        },
        "eval_curve": curve,
        "totals": {k: dataclasses.asdict(v) for k, v in totals.items()},
    }
    atomic_write(os.path.join(d, "result.json"), json.dumps(out, indent=1) + "\n")
    print(f"[{tag}] done: SR-B {out['SR-B']:.0f} SR-F {out['SR-F']:.2f} in {out['wall_s'] / 60:.1f} min", flush=True)
    return 0


# --------------------------------------------------------------------------- the suite (parent process)
def run_cells(args, cells: list[tuple[str, str, int, int]]) -> None:
    """Run the unfinished cells, ``--parallel`` at a time, printing progress with an ETA."""
    todo = [
        c
        for c in cells
        if not os.path.exists(os.path.join(cell_dir(args.out, *c, args.refine_input, args.suite), "result.json"))
    ]
    print(
        f"{len(cells)} cells, {len(cells) - len(todo)} already done, {len(todo)} to run, {args.parallel} at a time",
        flush=True,
    )
    env = {**os.environ, **ONE_THREAD}
    running: list[tuple[subprocess.Popen, tuple, float]] = []
    finished, walls, t0 = 0, [], time.perf_counter()
    while todo or running:
        while todo and len(running) < args.parallel:
            c = todo.pop(0)
            d = cell_dir(args.out, *c, args.refine_input, args.suite)
            os.makedirs(d, exist_ok=True)
            cmd = [
                sys.executable,
                os.path.abspath(__file__),
                "--preset",
                args.preset,
                "--samples",
                str(args.samples),
                "--target",
                str(args.target),
                "--cell-row",
                c[0],
                "--cell-clip",
                f"{c[1]}:{c[2]}",
                "--cell-seed",
                str(c[3]),
                "--cell-dir",
                d,
                "--input-row",
                args.input_row,
                "--update-threads",
                "1" if args.parallel > 1 else "2",
                "--refine-input",
                args.refine_input,
                "--suite",
                args.suite,
            ]
            for item in args.set:
                cmd += ["--set", item]
            log = open(os.path.join(d, "log.txt"), "a")
            running.append(
                (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env), c, time.perf_counter())
            )
            log.close()
        time.sleep(2.0)
        for item in list(running):
            proc, c, started = item
            if proc.poll() is None:
                continue
            running.remove(item)
            finished += 1
            walls.append(time.perf_counter() - started)
            left = len(todo) + len(running)
            eta = sum(walls) / len(walls) * left / args.parallel
            state = "done" if proc.returncode == 0 else f"FAILED (exit {proc.returncode}, see log.txt)"
            print(
                f"cell {c[0]} / {clip_name(c[1], c[2])} / seed {c[3]}: {state} after {walls[-1] / 60:.1f} min | "
                f"{finished} finished, {left} left | ETA {eta / 60:.0f} min | "
                f"{(time.perf_counter() - t0) / 60:.1f} min so far",
                flush=True,
            )


def load_results(args, cells) -> list[dict]:
    out = []
    for c in cells:
        path = os.path.join(cell_dir(args.out, *c, args.refine_input, args.suite), "result.json")
        if os.path.exists(path):
            with open(path) as fh:
                out.append(json.load(fh))
    return out


def interaction_audit(results: list[dict]) -> list[str]:
    """One line per cell whose output counts as a success (SR-F >= 0.5) while it keeps the interaction on
    fewer than 95 % of its interaction frames (IntKeep), or whose ContRate-h is below its clip's input's."""
    from repho_ros.metrics import MetricTotals

    with_input = [c for c in results if "input" in c["totals"]]
    contrate_in = {c["clip"]: MetricTotals(**c["totals"]["input"]).result()["ContRate-h"] for c in with_input}
    out = []
    for c in results:
        got = MetricTotals(**c["totals"]["output"]).result()
        keep, rate, rate_in = got["IntKeep"], got["ContRate-h"], contrate_in.get(c["clip"])
        why = []
        if c["SR-F"] >= 0.5 and keep is not None and keep < 0.95:
            why.append(f"IntKeep {keep:.2f} at SR-F {c['SR-F']:.2f}")
        if rate is not None and rate_in is not None and rate < rate_in:
            why.append(f"ContRate-h {rate:.2f} < input {rate_in:.2f}")
        if why:
            out.append(f"{c['row']} / {c['clip']} / seed{c['seed']}: " + "; ".join(why))
    return out


def summarise(args, results: list[dict], rows: list[str], clips: list[str]) -> None:
    """Print and write Table 3, the pooled Table 1 metrics, samples to the target, the SR-F curves."""
    import numpy as np

    from repho_ros.fileio import atomic_write
    from repho_ros.metrics import MetricTotals
    from repho_ros.metrics.report import TABLE1_KEYS, csv_text, markdown_table

    def cells_of(row, clip=None):
        return [r for r in results if r["row"] == row and (clip is None or r["clip"] == clip)]

    def sr(cells):
        out = {k: float(np.mean([c[k] for c in cells])) if cells else None for k in ("SR-B", "SR-F")}
        kept = [c["IntKeep"] for c in cells if c.get("IntKeep") is not None]
        out["IntKeep"] = float(np.mean(kept)) if kept else None
        return out

    info = {r: {"sequences": len(cells_of(r))} for r in rows}
    table3 = [(r, sr(cells_of(r))) for r in rows]
    per_clip = [(f"{r} / {c}", sr(cells_of(r, c))) for c in clips for r in rows]
    pooled = {}
    for r in rows:
        tots = [MetricTotals(**c["totals"]["output"]) for c in cells_of(r)]
        if tots:
            pooled[r] = sum(tots[1:], tots[0])
    inputs = [MetricTotals(**c["totals"]["input"]) for c in results if "input" in c["totals"]]
    if inputs:
        label = "ground-truth input" if args.refine_input == "gt" else f"noisy input ({args.suite} suite)"
        pooled = {label: sum(inputs[1:], inputs[0]), **pooled}
    table1 = [(name, t.result()) for name, t in pooled.items()]
    reach = {}
    for r in rows:
        got = [c["samples_to_target"] for c in cells_of(r)]
        hit = [g for g in got if g is not None]
        reach[r] = {
            "reached": len(hit),
            "cells": len(got),
            "mean_samples": float(np.mean(hit)) if hit else None,
            "per_cell": {f"{c['clip']}/seed{c['seed']}": c["samples_to_target"] for c in cells_of(r)},
        }
    n_seeds = len({c["seed"] for c in results})
    print(
        f"\nTable 3 ({args.suite} suite): refined-output SR-B / SR-F, mean over {len(clips)} clips x {n_seeds} "
        f"training seed(s), "
        f"{args.samples} samples per cell\n"
    )
    print(markdown_table(table3, ("SR-B", "SR-F", "IntKeep")))
    print("\nper clip:\n")
    print(markdown_table(per_clip, ("SR-B", "SR-F", "IntKeep")))
    print("\nTable 1 metrics, pooled over the suite on each output's own valid frames:\n")
    print(markdown_table(table1, TABLE1_KEYS + ("SR-B", "SR-F", "IntKeep")))
    print(f"\nsamples to reach eval SR-F {args.target} (first evaluation at or above it):\n")
    print("| row | cells reaching it | mean samples (those that did) |\n|---|---:|---:|")
    for r, v in reach.items():
        mean = "-" if v["mean_samples"] is None else f"{v['mean_samples']:.0f}"
        print(f"| {r} | {v['reached']}/{v['cells']} | {mean} |")
    flagged = interaction_audit(results)
    print(
        f"\ninteraction audit: {len(flagged)} output(s) with SR-F >= 0.5 and IntKeep < 0.95, "
        "or ContRate-h below the input's"
    )
    for line in flagged:
        print(f"  {line}")
    tables = {
        "table3": [(n, v, info.get(n, {})) for n, v in table3],
        "table3_per_clip": [(n, v, {"sequences": len(cells_of(*n.split(" / ")))}) for n, v in per_clip],
        "table1_pooled": [
            (n, v, {"sequences": pooled[n].sequences, "evaluated_frames": pooled[n].evaluated_frames})
            for n, v in table1
        ],
    }
    atomic_write(os.path.join(args.out, "results.csv"), csv_text(tables))
    summary = {
        "samples_per_cell": args.samples,
        "suite": args.suite,
        "preset": args.preset,
        "rows": rows,
        "clips": clips,
        "table3": dict(table3),
        "table3_per_clip": dict(per_clip),
        "table1_pooled": dict(table1),
        "samples_to_target": reach,
        "target": args.target,
        "cells": results,
    }
    atomic_write(os.path.join(args.out, "results.json"), json.dumps(summary, indent=1) + "\n")
    plot_curves(os.path.join(args.out, "sr_f_vs_samples.png"), results, rows, args)
    print(f"\nwrote {args.out}/results.json, results.csv, sr_f_vs_samples.png", flush=True)


def plot_curves(path: str, results: list[dict], rows: list[str], args) -> None:
    """Eval SR-F against samples, the mean over a row's cells (each held at its last evaluation), a line per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grid = np.linspace(0, args.samples, 101)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        curves = [np.array(c["eval_curve"], float) for c in results if c["row"] == r and c["eval_curve"]]
        if not curves:
            continue
        held = [held_curve(cv, grid) for cv in curves]
        with warnings.catch_warnings():  # grid points before a row's first evaluation stay empty (NaN)
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(np.vstack(held), 0)
        ax.plot(grid, mean, label=f"{r} ({len(curves)} cells)")
    ax.axhline(args.target, color="grey", linestyle=":", linewidth=0.8)
    ax.set_xlabel("samples")
    ax.set_ylabel("eval SR-F (mean over clips and seeds)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=300_000, help="sample budget of every cell")
    ap.add_argument("--rows", default=",".join(ROWS), help="ablation rows (repho_ros.train.config.ABLATIONS)")
    ap.add_argument(
        "--suite",
        choices=SUITES,
        default="default",
        help="default: 5 kinds at seed 0, default noise; hard: the 12 kinds at held-out seeds 1100-1111, hard noise",
    )
    ap.add_argument("--clips", default=None, help="KIND:SEED,... in place of the suite's clips (its noise kept)")
    ap.add_argument("--seeds", default="0", help="training seeds, comma-separated")
    ap.add_argument("--preset", default="cpu", help="refine preset (config/refine.yaml) the rows are applied to")
    ap.add_argument("--parallel", type=int, default=2, help="cells run side by side (one physics thread each)")
    ap.add_argument("--target", type=float, default=0.8, help="eval SR-F whose first reaching is counted")
    ap.add_argument("--out", default="out/table3", help="folder of the cells and the results")
    ap.add_argument(
        "--refine-input",
        choices=("noisy", "gt"),
        default="noisy",
        help="what each cell refines: the noisy file, or its ground truth (no reconstruction error)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="preset override for every row, e.g. refine.direction_split=failing (VALUE is YAML)",
    )
    for name in ("--cell-row", "--cell-clip", "--cell-dir", "--input-row"):  # one cell (internal)
        ap.add_argument(name, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--cell-seed", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--update-threads", type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.cell_row:
        return run_cell(args)
    from repho_ros.errors import InputError

    try:
        rows = [r for r in args.rows.split(",") if r]
        unknown = [r for r in rows if r not in ABLATIONS]
        if unknown:
            raise InputError("--rows", f"unknown rows {unknown}; known: {list(ROWS)}")
        clips = parse_clips(args.clips or suite_clips(args.suite))
        seeds = [int(s) for s in args.seeds.split(",") if s]
        if args.samples <= 0 or args.parallel < 1:
            raise InputError("--samples/--parallel", "must be positive")
        for row in rows:  # a bad --set fails here once, not in every cell
            load_refine_config(args.preset, ablation=row, overrides=parse_overrides(args.set))
    except (InputError, ValueError) as exc:
        print(f"table3: error: {exc}", file=sys.stderr)
        return 2
    args.input_row = rows[0]
    cells = [(r, k, cs, s) for k, cs in clips for s in seeds for r in rows]
    run_cells(args, cells)
    results = load_results(args, cells)
    summarise(args, results, rows, [clip_name(k, cs) for k, cs in clips])
    return 0 if len(results) == len(cells) else 1


if __name__ == "__main__":
    sys.exit(main())
