"""Batch results: per-sequence metric totals, the paper's Tables 1 and 2 pooled over the set, and the
``summary.md`` / ``summary.json`` files.

Pooling is ``repho eval``'s: for each sequence the per-frame terms of every method against the ground
truth (:func:`repho_ros.metrics.compute_frame_metrics`) are reduced to sums and counts on the
method's own successful frames (Table 1) and on the intersection of all methods' successful frames
(Table 2), then summed over sequences (frame-weighted; SR-B over sequences, SR-F over frames).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from repho_ros.fileio import atomic_write
from repho_ros.metrics import MetricsConfig, MetricTotals, compute_frame_metrics, totals_from_frames
from repho_ros.metrics.report import TABLE1_KEYS, TABLE2_KEYS, format_value, json_text, markdown_table

#: The methods of the batch tables: the kinematic input and the refined output.
METHODS = ("input", "refined")


def sequence_totals(gt, methods: dict, cfg: MetricsConfig | None = None, gt_source: str = "gt") -> dict:
    """``{method: {"own": totals dict, "inter": totals dict}}`` of one sequence (JSON-ready).

    Args:
        gt: the ground-truth HOISequence.
        methods: ``{method name: HOISequence}`` reconstructions of the same frames.
    """
    cfg = cfg or MetricsConfig()
    frames = {name: compute_frame_metrics(gt, seq, cfg, gt_source, name) for name, seq in methods.items()}
    common = np.logical_and.reduce([fm.alignable for fm in frames.values()])
    return {
        name: {
            "own": dataclasses.asdict(totals_from_frames(fm, None, cfg)),
            "inter": dataclasses.asdict(totals_from_frames(fm, common, cfg)),
        }
        for name, fm in frames.items()
    }


def pool(per_sequence: list[dict]) -> tuple[dict[str, MetricTotals], dict[str, MetricTotals]]:
    """Sum :func:`sequence_totals` results: ``(own, inter)`` with one MetricTotals per method."""
    own = {m: MetricTotals() for m in METHODS}
    inter = {m: MetricTotals() for m in METHODS}
    for entry in per_sequence:
        for m in METHODS:
            own[m] = own[m] + MetricTotals(**entry[m]["own"])
            inter[m] = inter[m] + MetricTotals(**entry[m]["inter"])
    return own, inter


def _fmt_s(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    s = int(round(seconds))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


def sequence_table(sequences: dict[str, dict]) -> str:
    """Markdown table: per sequence its state, SR-B, SR-F, refined frames and wall time (error if failed)."""
    lines = [
        "| Sequence | State | SR-B ↑ | SR-F ↑ | Refined frames | Wall time | Error |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for name, s in sequences.items():
        r = s.get("result") or {}
        frames = "-" if r.get("valid_fraction") is None else f"{100 * r['valid_fraction']:.0f}%"
        err = (s.get("error") or "").replace("|", "/")
        lines.append(
            f"| {name} | {s['state']} | {format_value('SR-B', r.get('SR-B'))} | "
            f"{format_value('SR-F', r.get('SR-F'))} | {frames} | {_fmt_s(s.get('wall_s'))} | {err} |"
        )
    return "\n".join(lines)


def build_summary(sequences: dict[str, dict], metrics: dict[str, dict], batch_wall_s: float | None) -> tuple[str, dict]:
    """``(markdown, json dict)`` of the batch.

    Args:
        sequences: the manifest's ``{name: entry}``.
        metrics: ``{name: sequence_totals(...)}`` of the sequences with a ground truth.
        batch_wall_s: wall time of this run of the batch [s].
    """
    done = sum(s["state"] == "done" for s in sequences.values())
    failed = sum(s["state"] == "failed" for s in sequences.values())
    interrupted = sum(s["state"] == "interrupted" for s in sequences.values())
    md = [
        f"# Batch summary\n\n{len(sequences)} sequences: {done} done, {failed} failed"
        + (f", {interrupted} interrupted (best output so far; rerun to resume)" if interrupted else "")
        + (f"; this run took {_fmt_s(batch_wall_s)}" if batch_wall_s is not None else "")
        + ".\n",
        sequence_table(sequences),
    ]
    out: dict = {
        "sequences": {
            n: {k: s.get(k) for k in ("state", "source", "error", "wall_s", "result")} for n, s in sequences.items()
        },
        "batch_wall_s": batch_wall_s,
        "table1": None,
        "table2": None,
    }
    if metrics:
        own, inter = pool(list(metrics.values()))
        table1 = [(m, own[m].result()) for m in METHODS]
        table2 = [(m, inter[m].result()) for m in METHODS]
        frames1 = ", ".join(f"{m}: {own[m].evaluated_frames}" for m in METHODS)
        md += [
            f"\n## Table 1: each reconstruction on its own successful frames ({len(metrics)} sequences; "
            f"frames {frames1})\n",
            markdown_table(table1, TABLE1_KEYS),
            f"\n## Table 2: success rates; 3D metrics on the intersection of successful frames "
            f"({inter[METHODS[0]].evaluated_frames} frames)\n",
            markdown_table(table2, TABLE2_KEYS),
        ]
        out["table1"] = json.loads(json_text(dict(table1)))
        out["table2"] = json.loads(json_text(dict(table2)))
        out["evaluated_sequences"] = sorted(metrics)
    return "\n".join(md) + "\n", out


def write_summary(out_dir: Path, markdown: str, data: dict) -> tuple[Path, Path]:
    """Write ``summary.md`` and ``summary.json`` (atomically) into ``out_dir``."""
    return (
        atomic_write(out_dir / "summary.md", markdown),
        atomic_write(out_dir / "summary.json", json.dumps(data, indent=2, default=float) + "\n"),
    )
