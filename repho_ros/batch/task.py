"""One sequence of a batch, as it runs inside a Ray worker: the ``repho refine`` code path
(:func:`repho_ros.cli.refine.refine_run`) with the run folder under ``DIR/<seq>/``.

The task gets the input (and ground-truth) sequence through Ray's object store and hands back the
refined sequence, its success rates and metric totals the same way; the training state stays in the
run folder (checkpoints every ``checkpoint_interval_iterations``), from which a later attempt resumes.

A stop request of the driver (SIGINT / SIGTERM to ``repho batch``) reaches the tasks through a
:class:`StopFlag` actor (Ray's pattern of one actor that synchronises tasks): every task asks it after
each iteration, and a set flag ends the training there, as the stop event of ``repho refine`` does.
"""

from __future__ import annotations

import json
import os
import threading
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

#: Seconds between the orphan checks of :func:`exit_with_parent`.
PARENT_CHECK_INTERVAL_S = 2.0
RUN_DIR_NAME = "run"
LOG_NAME = "log.txt"
#: ``DIR/<seq>/progress.json``: the running task's last iteration (``iteration``, ``samples``, ``eta_s``).
PROGRESS_NAME = "progress.json"
CHECKPOINT_NAME = "checkpoint.pt"
#: Seconds a task waits for the :class:`StopFlag`'s answer before it trains on (an unreachable flag).
STOP_FLAG_TIMEOUT_S = 5.0


class StopFlag:
    """The body of the batch's stop actor (``ray.remote(num_cpus=0)(StopFlag).remote()``): the driver
    calls :meth:`set` with the signal's name on a stop signal, each task :meth:`reason` after every
    iteration."""

    def __init__(self):
        self._reason: str | None = None

    def set(self, reason: str) -> None:
        self._reason = str(reason)

    def reason(self) -> str | None:
        """The stop request's reason (the signal's name), None while there is none."""
        return self._reason


@dataclass(frozen=True)
class RefineSettings:
    """The per-sequence refinement settings of a batch (``repho refine``'s options of the same names)."""

    preset: str = "cpu"
    config: str | None = None
    ablation: str = "preset"
    minutes: float | None = None
    samples: int | None = None
    seed: int = 0
    init_policy: str | None = None  # None: the preset's refine.init_policy; 'none': from scratch

    def as_dict(self) -> dict:
        out = asdict(self)
        if out["init_policy"] is None:  # the manifests of batches run before the option still match
            del out["init_policy"]
        return out


def stop_requested(flag) -> str | None:
    """The reason of the :class:`StopFlag` actor ``flag`` (None: no flag, not set, or it cannot be asked
    because the driver is gone, which ends its tasks anyway)."""
    if flag is None:
        return None
    import ray

    try:
        return ray.get(flag.reason.remote(), timeout=STOP_FLAG_TIMEOUT_S)
    except (ray.exceptions.RayError, TimeoutError):
        return None


def exit_with_parent(interval_s: float = PARENT_CHECK_INTERVAL_S) -> None:
    """End this process when its parent (the Ray node's raylet) goes away.

    A local Ray instance lives in the batch process; when that process is killed, the raylet dies with
    it but a busy worker can go on for a minute before Ray notices. Training on would race the
    resumed batch over the same checkpoint, so the worker leaves at once (checkpoints are written
    atomically; the next attempt resumes from the last one).
    """
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(interval_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="repho-batch-parent-watch", daemon=True).start()


def run_dir_of(seq_dir: str | os.PathLike) -> Path:
    return Path(seq_dir) / RUN_DIR_NAME


def refine_task(
    seq, gt, settings: RefineSettings, threads: int, seq_dir: str, stop_flag=None, windows: dict | None = None
) -> dict:
    """Refine ``seq`` with ``settings`` using ``threads`` cores; resume if ``seq_dir/run`` has a checkpoint.

    Args:
        seq: the input HOISequence (world frame).
        gt: its ground truth (HOISequence) or None; with it the metric totals of the input and the
            refined sequence are computed here (:func:`repho_ros.batch.summary.sequence_totals`).
        settings: preset, ablation, budget, seed.
        threads: physics threads and PPO update threads (the CPUs this task reserved).
        seq_dir: ``DIR/<seq>/``; receives ``run/`` (checkpoint, curves, buffer plot), ``log.txt`` and
            ``progress.json`` (rewritten every iteration; the driver's ETA reads it).
        stop_flag: a :class:`StopFlag` actor handle or None; once it is set, training ends after the
            current iteration and the result is the best output so far (``repho refine``'s stop).
        windows: ``{"window_s": S or None, "no_windows": bool}`` (``--window-s`` / ``--no-windows``); a sequence
            longer than the preset's ``refine.windows.auto_above_s`` is refined in windows, each a Ray task of
            its own (``batch/windowed.py``), unless ``no_windows``.
    Returns:
        ``{"refined": HOISequence, "result": {"SR-B", "SR-F", "valid_fraction"}, "wall_s": s,
        "resumed": bool, "metrics": sequence totals or None, "metrics_error": one line or None,
        "stopped": None or {"iteration": last iteration run, "resume_iteration": the checkpoint's}}``.
    """
    from repho_ros.batch.summary import sequence_totals
    from repho_ros.cli.refine import budget_overrides, refine_run
    from repho_ros.cli.stopping import StopMarker
    from repho_ros.errors import RephoError
    from repho_ros.fileio import atomic_write
    from repho_ros.train.config import load_refine_config

    exit_with_parent()
    start = time.monotonic()
    seq_dir = Path(seq_dir)
    run_dir = run_dir_of(seq_dir)
    resume = (run_dir / CHECKPOINT_NAME).is_file()
    seq_dir.mkdir(parents=True, exist_ok=True)
    stop, reason = threading.Event(), [None]
    with open(seq_dir / LOG_NAME, "a", buffering=1) as log_file:

        def log(line: str) -> None:
            log_file.write(line + "\n")

        def report(stats: dict) -> None:
            atomic_write(
                seq_dir / PROGRESS_NAME,
                json.dumps(
                    {
                        "iteration": int(stats["iteration"]),
                        "samples": int(stats["samples"]),
                        "eta_s": float(stats.get("eta_s", float("nan"))),
                    }
                )
                + "\n",
            )
            if not stop.is_set():
                reason[0] = stop_requested(stop_flag)
                if reason[0]:
                    stop.set()
                    log(f"{reason[0]} to the batch: stopping after iteration {int(stats['iteration'])}")

        log(
            f"== {time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()} {'resuming' if resume else 'starting'} "
            f"{seq.name} with {settings.as_dict()}, {threads} threads"
        )
        try:
            overrides = budget_overrides(
                settings.minutes, settings.samples, resume=resume, init_policy=settings.init_policy
            )
            overrides["refine"]["update_threads"] = int(threads)
            overrides["env"] = {"num_threads": int(threads)}
            cfg, env_cfg = load_refine_config(settings.preset, settings.config, settings.ablation, overrides)
            from repho_ros.train.windows import use_windows

            win = windows or {}
            if use_windows(seq, cfg.windows, win.get("window_s"), bool(win.get("no_windows"))):
                from repho_ros.batch.windowed import FlagEvent, refine_windowed

                refined, result = refine_windowed(
                    seq,
                    settings,
                    run_dir,
                    cfg.windows,
                    window_s=win.get("window_s"),
                    resume=True,
                    log=log,
                    stop_event=FlagEvent(stop_flag),
                )
            else:
                refined, result = refine_run(
                    seq,
                    cfg,
                    env_cfg,
                    run_dir,
                    settings.seed,
                    resume,
                    title=f"{seq.name} ({settings.ablation})",
                    log=log,
                    on_iteration=report,
                    stop_event=stop,
                )
            stopped = None
            if result["stopped"]:
                stopped = {"iteration": result["stopped_at_iteration"], "resume_iteration": result["resume_iteration"]}
                StopMarker(run_dir).write(reason[0], stopped["iteration"], stopped["resume_iteration"])
            metrics, metrics_error = None, None
            if gt is not None:
                try:
                    metrics = sequence_totals(
                        gt, {"input": seq, "refined": refined}, gt_source=f"ground truth of {seq.name}"
                    )
                except RephoError as exc:  # the refined result is kept; only its evaluation is missing
                    metrics_error = str(exc)
                    log(f"not evaluated: {exc}")
        except BaseException:
            log(traceback.format_exc().rstrip())
            raise
        wall_s = time.monotonic() - start
        what = f"stopped after iteration {stopped['iteration']}" if stopped else "finished"
        log(
            f"{what}: "
            f"SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}, "
            f"{100 * result['valid_fraction']:.0f}% frames refined, {wall_s:.1f} s"
        )
    return {
        "refined": refined,
        "wall_s": wall_s,
        "resumed": resume,
        "metrics": metrics,
        "metrics_error": metrics_error,
        "stopped": stopped,
        "result": {k: float(result[k]) for k in ("SR-B", "SR-F", "valid_fraction")},
    }
