"""Shared pieces of the refinement benchmarks: the bundled clip, a timed run, the metric rows."""

from __future__ import annotations

import time

import numpy as np
import yaml

from repho_ros.metrics import evaluate
from repho_ros.metrics.report import TABLE1_KEYS, markdown_table
from repho_ros.synth import apply_noise, generate
from repho_ros.train.config import load_refine_config
from repho_ros.train.progress import format_progress
from repho_ros.train.refiner import Refiner

IMPROVE_KEYS = ("ContRate-h", "ContDist-h", "Pen", "ObjFloat", "ObjJerk")


def parse_overrides(items: list[str], into: dict | None = None) -> dict:
    """``["refine.ppo.init_std=0.1", ...]`` -> nested dict ``{"refine": {"ppo": {"init_std": 0.1}}}``
    (VALUE is YAML), written into ``into`` (default a new dict) at any depth and returned."""
    out: dict = {} if into is None else into
    for item in items:
        key, _, value = item.partition("=")
        node = out
        *parents, leaf = key.strip().split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    return out


def bundled_clip(kind: str = "lift_box", seed: int = 0):
    """(gt, noisy) of the synthetic clip with the default noise (what bags/lift_box.mcap holds)."""
    gt = generate(kind, seed)
    return gt, apply_noise(gt, None, seed)


def timed_refine(noisy, minutes: float, seed: int, ablation: str = "preset", samples: int = 0, tag: str = ""):
    """Train with the cpu preset; returns (refiner, refined sequence, result, wall seconds)."""
    over = {"refine": {"max_seconds": 60.0 * minutes if not samples else 0.0, "max_samples": samples}}
    cfg, env_cfg = load_refine_config("cpu", ablation=ablation, overrides=over)
    refiner = Refiner(noisy, cfg, env_cfg, seed=seed)
    t0 = time.perf_counter()
    last = [0.0]

    def progress(stats):
        if stats["evaluated"] or time.perf_counter() - last[0] > 30:
            last[0] = time.perf_counter()
            print(f"[{tag}] " + format_progress(stats), flush=True)

    refiner.run(progress=progress)
    refined, result = refiner.refine_sequence()
    return refiner, refined, result, time.perf_counter() - t0


def add_run_arguments(ap) -> None:
    """The options both refinement benches take: --minutes, --seed, --kind."""
    ap.add_argument("--minutes", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kind", default="lift_box", help="synthetic kind (repho_ros.synth.KINDS)")


def eval_values(row: dict) -> list[float]:
    """The SR-F values of one curves row's evaluations: the live actor's and, if averaged, the average's."""
    if not row.get("evaluated"):
        return []
    return [v for v in (row.get("eval_sr_f", np.nan), row.get("eval_avg_sr_f", np.nan)) if not np.isnan(v)]


def held_curve(curve, grid: np.ndarray, before: float = np.nan) -> np.ndarray:
    """A cell's ``eval_curve`` ([[samples, SR-F], ...], ascending samples) at each ``grid`` sample count,
    each evaluation held until the next; ``before`` where the grid lies before the first evaluation."""
    cv = np.array(curve, float).reshape(-1, 2)
    if len(cv) == 0:
        return np.full(len(grid), before)
    return np.where(grid < cv[0, 0], before, cv[np.maximum(np.searchsorted(cv[:, 0], grid, "right") - 1, 0), 1])


def best_eval_sr_f(curves_rows: list[dict]) -> float:
    """Highest SR-F of the periodic evaluations, live or averaged actor (0 if none)."""
    vals = [v for r in curves_rows for v in eval_values(r)]
    return max(vals) if vals else 0.0


def samples_to_reach(curves_rows: list[dict], target: float) -> int | None:
    """Samples at the first evaluation (live or averaged actor) with SR-F >= target (None if never)."""
    for row in curves_rows:
        if any(v >= target - 1e-9 for v in eval_values(row)):
            return int(row["samples"])
    return None


def metric_table(gt, rows: dict) -> tuple[str, dict]:
    """(Markdown of the Table 1 metrics, SR-B/SR-F and IntKeep, {name: metrics}) for {name: sequence}, each evaluated
    against ``gt`` on its own valid frames (the table layout of ``repho eval``: metrics/report.py)."""
    values = {name: evaluate(gt, seq) for name, seq in rows.items()}
    return markdown_table(list(values.items()), TABLE1_KEYS + ("SR-B", "SR-F", "IntKeep")), values
