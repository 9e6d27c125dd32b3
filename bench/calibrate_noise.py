"""Calibration table of the noise model: noisy-vs-GT metrics over the synthetic suite vs VisTracker's row.

    .venv/bin/python bench/calibrate_noise.py [--seeds 3] [--first-seed 0] [--kinds lift_box,...] [--profile hard]
                                              [--noise-config YAML] [--json OUT.json] [--check] [--fast]

For every kind of :data:`repho_ros.synth.KINDS` and seeds ``FIRST .. FIRST+N-1``: the ground truth
``generate(kind, seed)``, its noisy copy ``apply_noise(gt, cfg, default_rng([seed, 20260]))`` (the same
noise ``repho synth --kind K --seed S`` writes, so ``repho eval`` on ``repho synth`` output gives the same
numbers) and the paper's metrics of the noisy copy against the ground truth, pooled frame-weighted over
the suite exactly like ``repho eval`` (:class:`repho_ros.metrics.MetricTotals`). ObjJerk is also reported
on the GT hold segments only (``meta['hold_segments']``), where the calibration target applies.

Printed (Markdown): the target ranges, the paper's VisTracker row (BEHAVE, Table 1), the pooled noisy row,
one row per kind, the per-kind spread, and GT-vs-GT sanity rows (the ground truth evaluated against
itself: CD 0, ContRate 1, GT Pen < 1 cm, GT ObjFloat < 0.02). ``--check`` exits 1 when a pooled value is
outside its range or the ground truth fails a sanity bound. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict

import numpy as np

from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write
from repho_ros.metrics import MetricsConfig, MetricTotals, compute_frame_metrics, totals_from_frames
from repho_ros.metrics.report import format_value
from repho_ros.synth import KINDS, NoiseConfig, apply_noise, generate

#: The metric columns: Table 1's, plus ObjJerk restricted to the GT hold segments.
COLUMNS = ("CD-H", "CD-O", "ContRate-h", "ContDist-h", "ContDist-w", "Pen", "ObjFloat", "ObjJerk", "ObjJerk-held")
#: Calibration targets, around VisTracker's BEHAVE row: (low, high), None = unbounded.
#: ObjJerk's target is on held segments.
TARGETS = {
    "CD-H": (4.0, 7.0),
    "CD-O": (7.0, 12.0),
    "ContRate-h": (0.40, 0.60),
    "ContDist-h": (6.0, 10.0),
    "ContDist-w": (6.0, 10.0),
    "Pen": (3.0, 7.0),
    "ObjFloat": (0.25, 0.50),
    "ObjJerk-held": (300.0, None),
}
#: VisTracker on BEHAVE, the paper's Table 1.
PAPER_VISTRACKER = {
    "CD-H": 5.39,
    "CD-O": 8.73,
    "ContRate-h": 0.52,
    "ContDist-h": 7.78,
    "ContDist-w": 7.23,
    "Pen": 6.64,
    "ObjFloat": 0.30,
    "ObjJerk": 524.9,
}
#: Bounds the ground truth itself must meet (GT evaluated against itself).
GT_BOUNDS = {
    "CD-H": (None, 1e-6),
    "CD-O": (None, 1e-6),
    "ContRate-h": (1.0, None),
    "Pen": (None, 1.0),
    "ObjFloat": (None, 0.02),
}
#: Seed salt of the noise, as in ``repho synth``.
NOISE_SALT = 20260


def hold_mask(seq) -> np.ndarray:
    """(T,) bool: frames inside the GT hold segments."""
    mask = np.zeros(seq.num_frames, bool)
    for start, stop in seq.meta.get("hold_segments", []):
        mask[int(start) : int(stop)] = True
    return mask


def _result(own: MetricTotals, held: MetricTotals) -> dict:
    out = own.result()
    out["ObjJerk-held"] = held.result()["ObjJerk"]
    out["frames"] = own.evaluated_frames
    out["sequences"] = own.sequences
    return out


def in_range(value, bounds) -> bool:
    """True when ``value`` lies inside ``bounds`` = (low | None, high | None); undefined values fail."""
    if value is None or not np.isfinite(value):
        return False
    low, high = bounds
    return (low is None or value >= low) and (high is None or value <= high)


def calibrate(kinds, seeds, noise: NoiseConfig, metrics: MetricsConfig, progress=None) -> dict:
    """Evaluate the suite.

    Returns:
        ``{"pooled": row, "per_kind": {kind: row}, "gt": row, "gt_per_sequence": {name: row},
        "sequences": [name, ...]}``; a row maps :data:`COLUMNS` (+ ``frames``, ``sequences``) to numbers
        (None where undefined).
    """
    pooled, pooled_held, gt_tot, gt_held = MetricTotals(), MetricTotals(), MetricTotals(), MetricTotals()
    per_kind, gt_seq, names = {}, {}, []
    total = len(kinds) * len(seeds)
    for kind in kinds:
        k_own, k_held = MetricTotals(), MetricTotals()
        for seed in seeds:
            t0 = time.perf_counter()
            gt = generate(kind, seed)
            noisy = apply_noise(gt, noise, np.random.default_rng([seed, NOISE_SALT]))
            held = hold_mask(gt)
            fm = compute_frame_metrics(gt, noisy, metrics, gt.name, noisy.name)
            own, own_held = totals_from_frames(fm, None, metrics), totals_from_frames(fm, held, metrics)
            k_own, k_held = k_own + own, k_held + own_held
            fg = compute_frame_metrics(gt, gt, metrics, gt.name, gt.name)
            g, g_held = totals_from_frames(fg, None, metrics), totals_from_frames(fg, held, metrics)
            gt_tot, gt_held = gt_tot + g, gt_held + g_held
            gt_seq[f"{kind}/{seed}"] = _result(g, g_held)
            names.append(gt.name)
            if progress:
                progress(
                    f"[{len(names)}/{total}] {kind} seed {seed}: {gt.num_frames} frames, "
                    f"{time.perf_counter() - t0:.1f} s"
                )
        per_kind[kind] = _result(k_own, k_held)
        pooled, pooled_held = pooled + k_own, pooled_held + k_held
    return {
        "pooled": _result(pooled, pooled_held),
        "per_kind": per_kind,
        "gt": _result(gt_tot, gt_held),
        "gt_per_sequence": gt_seq,
        "sequences": names,
    }


def gt_violations(result: dict) -> list[str]:
    """'kind/seed: metric value (bound)' for every GT-vs-GT value outside :data:`GT_BOUNDS`."""
    out = []
    for name, row in result["gt_per_sequence"].items():
        for key, bounds in GT_BOUNDS.items():
            if row[key] is not None and not in_range(row[key], bounds):
                out.append(f"{name}: GT {key} = {row[key]:.4g} (bound {bounds})")
    return out


def _fmt(key: str, value) -> str:
    return format_value("ObjJerk" if key == "ObjJerk-held" else key, value)


def _bounds_text(key: str) -> str:
    low, high = TARGETS[key]
    if high is None:
        return f">= {_fmt(key, low)}"
    return f"{_fmt(key, low)}-{_fmt(key, high)}"


def markdown(result: dict, seeds) -> str:
    """The calibration table (metrics as columns, like the paper's Table 1)."""
    head = ["", *COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * len(COLUMNS)) + "|"]

    def row(label: str, cells: list[str]) -> None:
        lines.append("| " + " | ".join([label, *cells]) + " |")

    pooled = result["pooled"]
    row("target", [_bounds_text(k) if k in TARGETS else "" for k in COLUMNS])
    row(
        "VisTracker (paper, BEHAVE)",
        [_fmt(k, PAPER_VISTRACKER.get(k)) if k in PAPER_VISTRACKER else "" for k in COLUMNS],
    )
    row(
        f"**noisy vs GT, pooled** ({pooled['sequences']} seq, {pooled['frames']} frames)",
        [f"**{_fmt(k, pooled[k])}**" for k in COLUMNS],
    )
    row("in range", [("yes" if in_range(pooled[k], TARGETS[k]) else "**no**") if k in TARGETS else "" for k in COLUMNS])
    for kind, vals in result["per_kind"].items():
        row(f"{kind} ({len(seeds)} seeds)", [_fmt(k, vals[k]) for k in COLUMNS])
    spread = []
    for k in COLUMNS:
        vals = [v[k] for v in result["per_kind"].values() if v[k] is not None]
        spread.append(f"{_fmt(k, min(vals))}-{_fmt(k, max(vals))}" if vals else "-")
    row("per-kind spread", spread)
    row("GT vs GT", [_fmt(k, result["gt"][k]) for k in COLUMNS])
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds per kind (default 3): FIRST .. FIRST+N-1")
    ap.add_argument("--first-seed", type=int, default=0, help="first seed (default 0; e.g. 3 for a hold-out set)")
    ap.add_argument(
        "--kinds",
        default=",".join(KINDS[:5]),
        help="comma-separated kinds (default: the five the "
        "calibration table was made on: lift_box, carry_box, push_box, sit_stool, turn_ball)",
    )
    ap.add_argument(
        "--profile", default="default", help="noise profile (default | hard, as `repho synth --noise-profile`)"
    )
    ap.add_argument("--noise-config", help="YAML with NoiseConfig fields over the profile's (as `repho synth`)")
    ap.add_argument("--json", help="write the table and the configuration as JSON here")
    ap.add_argument("--check", action="store_true", help="exit 1 when a pooled value is out of range or the GT fails")
    ap.add_argument(
        "--fast",
        action="store_true",
        help="fewer metric points (3000 body/object points, 500 Chamfer queries) for quick tuning; "
        "CD-H reads ~10%% higher than with the paper's counts",
    )
    args = ap.parse_args(argv)
    from repho_ros.cli.synth import load_noise_config

    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        ap.error(f"unknown kinds {unknown}; known: {', '.join(KINDS)}")
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    try:
        noise = load_noise_config(args.noise_config, args.profile)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    metrics = MetricsConfig(body_points=3000, object_points=3000, chamfer_queries=500) if args.fast else MetricsConfig()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    t0 = time.perf_counter()
    result = calibrate(kinds, seeds, noise, metrics, lambda msg: print(msg, file=sys.stderr, flush=True))
    elapsed = time.perf_counter() - t0
    bad_gt = gt_violations(result)
    out_of_range = [k for k in TARGETS if not in_range(result["pooled"][k], TARGETS[k])]
    if args.json:
        payload = {
            "kinds": kinds,
            "seeds": seeds,
            "noise_config": asdict(noise),
            "metrics_config": asdict(metrics),
            "targets": TARGETS,
            "paper_vistracker": PAPER_VISTRACKER,
            "out_of_range": out_of_range,
            "gt_violations": bad_gt,
            "elapsed_s": elapsed,
            **result,
        }
        atomic_write(args.json, json.dumps(payload, indent=2, default=float) + "\n")
    noise_text = f"profile {args.profile}" + (f" + {args.noise_config}" if args.noise_config else "")
    print(
        f"## Noise calibration: {len(kinds)} kinds x {len(seeds)} seeds, noise {noise_text}, "
        f"metrics {'--fast' if args.fast else 'paper defaults'} ({elapsed:.0f} s)\n"
    )
    print(markdown(result, seeds))
    print(
        f"\nGT sanity: {'all sequences within bounds' if not bad_gt else '; '.join(bad_gt)} "
        f"(GT-vs-GT ContDist is the mean distance of the GT contact points, < 1 cm by definition)"
    )
    print(f"Pooled out of range: {', '.join(out_of_range) if out_of_range else 'none'}")
    return 1 if args.check and (out_of_range or bad_gt) else 0


if __name__ == "__main__":
    sys.exit(main())
