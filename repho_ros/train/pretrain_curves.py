"""The curves of a pretraining run: per-kind success against samples, as CSV and PNG."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np


def kind_success(kinds: list[str], sampler) -> dict[str, float]:
    """Per kind, the mean of ``1 - running failure rate`` over its clips with a reading (NaN before any):
    with round evaluations on, a running SR-F of the kind's clips from their first frames."""
    kinds_arr = np.asarray(kinds)
    out = {}
    for kind in sorted(set(kinds)):
        seen = (kinds_arr == kind) & (sampler.readings > 0)
        out[kind] = float(np.mean(1.0 - sampler.failure[seen])) if seen.any() else float("nan")
    return out


def _finite_mean(values: list[float]) -> float:
    v = np.asarray(values, float)
    return float(v[np.isfinite(v)].mean()) if np.isfinite(v).any() else math.nan


def write_curves(csv_path: Path, png_path: Path, rows: list[dict], kinds: list[str]) -> None:
    """``csv_path`` (every number of every round) and ``png_path`` (``success/<kind>`` against samples, one line
    per kind, and the mean)."""
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("round", "iteration", "samples"), k))
    with open(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    x = np.array([r["samples"] for r in rows], float) / 1e6
    for i, kind in enumerate(kinds):
        y = np.array([r.get(f"success/{kind}", math.nan) for r in rows], float)
        if np.isfinite(y).any():
            ax.plot(x, y, color=f"C{i % 10}", linestyle="-" if i < 10 else "--", linewidth=1, label=kind)
    if rows:
        mean = np.array([_finite_mean([r.get(f"success/{k}", math.nan) for k in kinds]) for r in rows])
        ax.plot(x, mean, "k-", linewidth=2, label="mean over kinds")
    ax.set_xlabel("samples [millions]")
    ax.set_ylabel("success (running 1 - failure rate of the clips drawn)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(png_path, dpi=90)
    plt.close(fig)
