"""The paper's result tables as Markdown, CSV and JSON text (written with :func:`repho_ros.fileio.atomic_write`)."""

from __future__ import annotations

import csv
import io
import json
import math

from repho_ros.metrics.totals import METRIC_KEYS

#: Table 1 (kinematic comparison) and Table 2 (physics comparison) column layouts.
TABLE1_KEYS = ("CD-H", "CD-O", "ContRate-h", "ContDist-h", "ContDist-w", "Pen", "ObjFloat", "ObjJerk")
TABLE2_KEYS = ("SR-B", "SR-F", "IntKeep", "CD-H", "CD-O", "ContRate-h", "ContDist-h", "ContDist-w")
#: Better direction of each metric (for the header arrows).
HIGHER_IS_BETTER = {"ContRate-h", "SR-B", "SR-F", "IntKeep"}
_DECIMALS = {"ObjJerk": 1, "ContRate-h": 2, "ObjFloat": 2, "SR-B": 3, "SR-F": 3, "IntKeep": 2}


def format_value(key: str, value: float | None) -> str:
    """Number as the paper prints it (2 decimals; ObjJerk 1; SR 3), '-' when undefined."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{_DECIMALS.get(key, 2)}f}"


def markdown_table(rows: list[tuple[str, dict]], keys: tuple[str, ...]) -> str:
    """A Markdown table: one row per (method name, metrics dict)."""
    head = ["Method"] + [f"{k} {'↑' if k in HIGHER_IS_BETTER else '↓'}" for k in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * len(keys)) + "|"]
    for name, vals in rows:
        lines.append("| " + " | ".join([name] + [format_value(k, vals.get(k)) for k in keys]) + " |")
    return "\n".join(lines)


def csv_text(tables: dict[str, list[tuple[str, dict, dict]]]) -> str:
    """CSV with one row per (table, method): table, method, sequences, evaluated_frames, every metric key.

    Args:
        tables: table name -> [(method, metrics, info)] with info holding ``sequences`` and
            ``evaluated_frames``.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["table", "method", "sequences", "evaluated_frames", *METRIC_KEYS])
    for table, rows in tables.items():
        for name, vals, info in rows:
            w.writerow(
                [
                    table,
                    name,
                    info.get("sequences", ""),
                    info.get("evaluated_frames", ""),
                    *["" if vals.get(k) is None else repr(float(vals[k])) for k in METRIC_KEYS],
                ]
            )
    return buf.getvalue()


def json_text(results: dict[str, dict]) -> str:
    """``{name: {key: number | null}}`` with exactly the :data:`METRIC_KEYS` per name."""
    clean = {
        name: {k: (None if vals.get(k) is None else float(vals[k])) for k in METRIC_KEYS}
        for name, vals in results.items()
    }
    return json.dumps(clean, indent=2) + "\n"
