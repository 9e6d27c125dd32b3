"""Progress of a batch over sequences, with an ETA from the finished sequences and the running tasks'
own ETA (``DIR/<seq>/progress.json``)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from repho_ros.batch.task import PROGRESS_NAME


def _fmt_s(seconds: float | None) -> str:
    if seconds is None or seconds != seconds:
        return "--:--"
    s = int(round(seconds))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:d}:{s % 60:02d}"


class Progress:
    """Progress over sequences with an ETA.

    A sequence's duration is estimated by the mean wall time of those finished in this run, before
    the first finishes by the running tasks' elapsed time plus their own ETA (``progress.json``). The
    time left (pending sequences at that estimate, running ones at their own ETA or the estimate
    minus their elapsed time) is shared by the workers.
    """

    def __init__(self, total: int, workers: int, echo):
        self.total, self.workers, self.echo = total, max(1, workers), echo
        self.start = time.monotonic()
        self.durations: list[float] = []
        self.last_line = 0.0

    def eta_s(self, pending: int, running: list[tuple[float, float | None]]) -> float:
        """Seconds left; ``running``: (elapsed, the task's own ETA or None) per running sequence."""
        own = [(e, r) for e, r in running if r is not None and r == r]
        if self.durations:
            per_seq = sum(self.durations) / len(self.durations)
        elif own:
            per_seq = sum(e + r for e, r in own) / len(own)
        else:
            return float("nan")
        left = pending * per_seq + sum(
            r if r is not None and r == r else max(per_seq - e, 0.1 * per_seq) for e, r in running
        )
        return left / min(self.workers, max(1, pending + len(running)))

    def line(self, counts: dict, running: list[tuple[float, float | None]]) -> None:
        finished = counts["done"] + counts["failed"]
        width = 20
        fill = int(width * finished / max(self.total, 1))
        eta = self.eta_s(counts["pending"], running) if counts["pending"] or running else 0.0
        stopped = f"{counts['interrupted']} interrupted, " if counts.get("interrupted") else ""
        self.echo(
            f"batch [{'#' * fill}{'.' * (width - fill)}] {finished}/{self.total}: {counts['done']} done, "
            f"{counts['failed']} failed, {stopped}{counts['running']} running, {counts['pending']} pending | "
            f"{_fmt_s(time.monotonic() - self.start)} elapsed | ETA {_fmt_s(eta)}"
        )
        self.last_line = time.monotonic()


def task_eta_s(seq_dir: Path) -> float | None:
    """The running task's own ETA from ``progress.json`` (None before its first iteration)."""
    try:
        return float(json.loads((seq_dir / PROGRESS_NAME).read_text())["eta_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
