"""The batch manifest ``DIR/batch.json`` and the lock that keeps one batch per output folder.

Manifest (``repho-batch-1``)::

    {"format": "repho-batch-1", "settings": {preset, config, ablation, minutes, samples, seed},
     "sequences": {name: {"state": "pending" | "running" | "interrupted" | "done" | "failed",
                          "source": path, "kind": ..., "error": one line | null, "attempts": n,
                          "wall_s": s | null, "result": {"SR-B", "SR-F", "valid_fraction"} | null,
                          "stopped": {"iteration", "resume_iteration"} | null}}}

``interrupted``: a stop signal ended the sequence's training after ``stopped.iteration``; its
``refined.npz`` is the best output so far, and a rerun resumes it from the checkpoint of
``stopped.resume_iteration`` (0: from the beginning).

Every change is written at once, atomically (temporary file + rename), so a killed batch leaves the
last state. A sequence is finished when it is ``done`` and its refined file exists; anything else is
run again (``running`` ones resume from their checkpoint).
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write

MANIFEST_FORMAT = "repho-batch-1"
MANIFEST_NAME = "batch.json"
LOCK_NAME = ".batch.lock"
STATES = ("pending", "running", "interrupted", "done", "failed")


class Manifest:
    """The manifest of one output folder.

    Args:
        out_dir: the batch output folder.
        settings: the refinement settings of this run; a manifest written with other settings is an
            error (its checkpoints and results belong to those).
    """

    def __init__(self, out_dir: str | os.PathLike, settings: dict):
        self.path = Path(out_dir) / MANIFEST_NAME
        self.settings = dict(settings)
        self.sequences: dict[str, dict] = {}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
            except (OSError, ValueError) as exc:
                raise InputError(self.path, f"unreadable batch manifest ({exc.__class__.__name__}: {exc})") from None
            if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
                raise InputError(self.path, f"not a {MANIFEST_FORMAT} manifest")
            if data.get("settings") != self.settings:
                old = data.get("settings") or {}
                diff = ", ".join(f"{k} {old.get(k)!r} -> {v!r}" for k, v in self.settings.items() if old.get(k) != v)
                raise InputError(
                    self.path, f"written with other settings ({diff}); use another --out or the same settings"
                )
            self.sequences = dict(data.get("sequences") or {})

    def add(self, name: str, source: str, kind: str) -> dict:
        """The entry of ``name`` (a new ``pending`` one if the manifest does not have it yet)."""
        entry = self.sequences.setdefault(
            name,
            {
                "state": "pending",
                "source": source,
                "kind": kind,
                "error": None,
                "attempts": 0,
                "wall_s": None,
                "result": None,
            },
        )
        entry["source"], entry["kind"] = source, kind
        return entry

    def set(self, name: str, **fields) -> None:
        """Update ``name``'s entry and write the manifest."""
        if "state" in fields and fields["state"] not in STATES:
            raise ValueError(f"state must be one of {STATES}, got {fields['state']!r}")
        self.sequences[name].update(fields)
        self.save()

    def save(self) -> Path:
        return atomic_write(
            self.path,
            json.dumps({"format": MANIFEST_FORMAT, "settings": self.settings, "sequences": self.sequences}, indent=2)
            + "\n",
        )

    def counts(self) -> dict[str, int]:
        return {s: sum(e["state"] == s for e in self.sequences.values()) for s in STATES}


class OutputLock:
    """An exclusive ``flock`` on ``DIR/.batch.lock`` for the life of a batch (released when the process
    ends, also when it is killed), so that two batches never write the same folder."""

    def __init__(self, out_dir: str | os.PathLike):
        self.path = Path(out_dir) / LOCK_NAME
        self._fd: int | None = None

    def __enter__(self) -> OutputLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(self.path.parent, "another repho batch is writing this folder") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
