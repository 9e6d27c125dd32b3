"""Compare finished ``bench/table3.py`` cells of several runs (variants of the same rows, clips and seeds).

    .venv/bin/python bench/compare_cells.py --run baseline=out/t3_a --run variant=out/t3_b [--row naive]
                                            [--cells lift_box_7/seed0,lift_box_0/seed1 ...]
                                            [--plot docs/img/compare.png]

Each ``--run LABEL=DIR`` names a ``table3.py --out`` folder; ``--row`` picks the row folder inside it
(``DIR/<row>/<clip>/seed<S>/result.json``). A run may also be given several folders
(``LABEL=DIR1+DIR2``) when its cells were written by several commands, and its own row
(``LABEL=DIR#adaptive``). Only the cells every run has are
compared (or those of ``--cells``). Prints, per cell and run, the refined output's SR-F, the best periodic
evaluation and the samples to the evaluation target, then the means; ``--plot`` writes the mean
evaluation SR-F against samples, one line per run (the evaluations of each cell held until the next).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from refine_common import held_curve  # noqa: E402


def load_cells(folders: list[str], row: str) -> dict[str, dict]:
    """``{"<clip>/seed<S>": result.json contents}`` of the finished cells of ``row`` in ``folders``."""
    cells = {}
    for folder in folders:
        for path in sorted(glob.glob(os.path.join(folder, row, "*", "seed*", "result.json"))):
            clip_dir, seed_dir = path.split(os.sep)[-3:-1]
            with open(path) as fh:
                cells[f"{clip_dir}/{seed_dir}"] = json.load(fh)
    return cells


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True, help="LABEL=DIR[+DIR...][#ROW] (a table3.py --out)")
    ap.add_argument("--row", default="naive", help="the row folder inside each run")
    ap.add_argument("--cells", default=None, help="clip/seedS,... to compare (default: those all runs have)")
    ap.add_argument("--plot", default=None, help="PNG of the mean evaluation SR-F against samples")
    args = ap.parse_args(argv)
    runs = {}
    for item in args.run:
        label, _, spec = item.partition("=")
        dirs, _, row = spec.partition("#")
        runs[label] = load_cells(dirs.split("+"), row or args.row)
        if not runs[label]:
            print(f"compare_cells: {dirs}: no finished {row or args.row} cells", file=sys.stderr)
            return 2
    common = set.intersection(*(set(c) for c in runs.values()))
    names = args.cells.split(",") if args.cells else sorted(common)
    missing = [n for n in names if n not in common]
    if missing or not names:
        print(f"compare_cells: cells missing from some run: {missing or 'none in common'}", file=sys.stderr)
        return 2
    print("| cell | " + " | ".join(runs) + " |\n|---|" + "---|" * len(runs))
    for name in names:
        vals = []
        for cells in runs.values():
            r = cells[name]
            reach = r.get("samples_to_target")
            vals.append(
                f"{r['SR-F']:.2f} (best eval {r['best_eval_sr_f']:.2f}, "
                f"{'never' if reach is None else f'{reach / 1000:.0f}k'})"
            )
        print(f"| {name} | " + " | ".join(vals) + " |")
    means = [np.mean([cells[n]["SR-F"] for n in names]) for cells in runs.values()]
    print("| mean output SR-F | " + " | ".join(f"**{m:.3f}**" for m in means) + " |")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        top = max(r["samples"] for cells in runs.values() for r in cells.values())
        grid = np.linspace(0, top, 200)
        fig, ax = plt.subplots(figsize=(7, 4))
        for label, cells in runs.items():
            mean = np.mean([held_curve(cells[n].get("eval_curve") or [], grid, before=0.0) for n in names], axis=0)
            ax.plot(grid / 1000, mean, label=label)
        ax.set(xlabel="samples [k]", ylabel=f"mean evaluation SR-F ({len(names)} cells)", ylim=(0, 1.02))
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
