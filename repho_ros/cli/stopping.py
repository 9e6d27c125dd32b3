"""Graceful stops of long commands: SIGINT / SIGTERM set an event the work loop checks.

A batch system or a user's Ctrl-C sends one of these signals. The first one asks the work to stop at
its next safe point (``repho refine``: after the current iteration, then it writes the best output so
far); a second one stops at once (SIGINT: KeyboardInterrupt, SIGTERM: the default action). The exit
code is 128 + the signal number: 130 for SIGINT, 143 for SIGTERM.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from repho_ros.fileio import atomic_write

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Context manager: while inside, SIGINT / SIGTERM set :attr:`event` instead of killing the process.

    Attributes:
        event: set by the first signal (pass it as ``stop_event``).
        signum: the signal received (None while none was).
    """

    def __init__(self, log=None):
        self.event = threading.Event()
        self.signum: int | None = None
        self._old: dict = {}
        self._log = log or (lambda s: print(s, file=sys.stderr, flush=True))

    def _handle(self, signum, _frame) -> None:
        if self.event.is_set():  # the second signal: stop now
            signal.signal(signum, signal.SIG_DFL)
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            os.kill(os.getpid(), signum)
            return
        self.signum = signum
        self.event.set()
        self._log(
            f"{self.signal_name} received: finishing the current step, then writing what was done so far "
            f"(send it again to stop at once)"
        )

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handle) for s in _SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old = {}

    def is_set(self) -> bool:
        return self.event.is_set()

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name if self.signum else "stop request"

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 SIGINT, 143 SIGTERM); 130 for a stop without a signal."""
        return 128 + (self.signum or signal.SIGINT)


class StopMarker:
    """``<run_dir>/stopped.json``: a run was stopped by a signal (which, at which iteration, and the
    checkpoint iteration ``--resume`` continues from; 0 = the beginning)."""

    def __init__(self, run_dir: str | os.PathLike):
        self.path = Path(run_dir) / "stopped.json"

    def exists(self) -> bool:
        return self.path.is_file()

    def write(self, signal_name: str, iteration: int, resume_iteration: int) -> None:
        atomic_write(
            self.path,
            json.dumps(
                {
                    "signal": signal_name,
                    "iteration": int(iteration),
                    "resume_iteration": int(resume_iteration),
                    "time": time.time(),
                }
            )
            + "\n",
        )

    def describe(self) -> str:
        try:
            info = json.loads(self.path.read_text())
            return f"stopped by {info['signal']} at iteration {info['iteration']}, before the first checkpoint"
        except (OSError, ValueError, KeyError):
            return "stopped before the first checkpoint"

    def clear(self) -> None:
        self.path.unlink(missing_ok=True)
