"""Learning curves: SR-F / mean rollout length against samples and wall time, as CSV and PNG."""

from __future__ import annotations

import csv
import math
import os


class LearningCurves:
    """Rows of per-iteration statistics (dicts of numbers)."""

    def __init__(self) -> None:
        self.rows: list[dict] = []

    def add(self, stats: dict) -> None:
        self.rows.append({k: v for k, v in stats.items() if isinstance(v, (int, float))})

    def write_csv(self, path: str | os.PathLike) -> str:
        keys = sorted(
            {k for r in self.rows for k in r}, key=lambda k: (k not in ("iteration", "samples", "elapsed_s"), k)
        )
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys)
            writer.writeheader()
            writer.writerows(self.rows)
        return str(path)

    def write_png(self, path: str | os.PathLike, title: str = "") -> str:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        samples = [r.get("samples", 0) for r in self.rows]
        minutes = [r.get("elapsed_s", 0) / 60 for r in self.rows]
        for ax, x, xlabel in ((axes[0], samples, "samples"), (axes[1], minutes, "wall time [min]")):
            for key, color, label in (
                ("eval_sr_f", "C0", "SR-F (deterministic eval)"),
                ("eval_avg_sr_f", "C2", "SR-F of the averaged actor"),
            ):
                ev = [
                    (xi, r[key])
                    for xi, r in zip(x, self.rows)
                    if r.get("evaluated", 1) and not math.isnan(r.get(key, math.nan))
                ]
                if ev:
                    ax.plot(*zip(*ev), ".-", color=color, label=label, markersize=3, linewidth=0.8)
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel(xlabel)
            ax.set_ylabel("SR-F")
            ax2 = ax.twinx()
            ln = [
                (xi, r["mean_rollout_len"])
                for xi, r in zip(x, self.rows)
                if not math.isnan(r.get("mean_rollout_len", math.nan))
            ]
            if ln:
                ax2.plot(*zip(*ln), color="C1", alpha=0.7, label="mean episode length")
            ax2.set_ylabel("mean episode length [steps]")
            ax.grid(alpha=0.3)
            ax.legend(loc="upper left", fontsize=8)
            ax2.legend(loc="lower right", fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        fig.savefig(path, dpi=90)
        plt.close(fig)
        return str(path)
