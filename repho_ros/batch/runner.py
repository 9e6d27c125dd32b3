"""The batch driver: discover the sequences, run one Ray task per sequence, keep the manifest, summarise.

Ray runs locally (started here, on 127.0.0.1, without dashboard or usage reporting, shut down at the
end) or, with an address, on an existing cluster. At most ``workers`` sequences are in flight; each
task reserves ``cpus_per_sequence`` CPUs and uses that many physics / update threads. Inputs are read
here and travel to the task through the object store; the refined sequence and its numbers travel
back the same way and are written here (``DIR/<seq>/refined.npz``, ``metrics.json``). A task that
raises (bad input, a bug) fails its sequence at once; a worker that dies is retried ``retries`` times,
each attempt resuming from the sequence's last checkpoint.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

from repho_ros.batch.discover import SequenceInput, discover, ground_truth_index, load_unit, match_ground_truth
from repho_ros.batch.manifest import STATES, Manifest, OutputLock
from repho_ros.batch.progress import Progress, _fmt_s, task_eta_s
from repho_ros.batch.summary import build_summary, sequence_totals, write_summary
from repho_ros.batch.task import PROGRESS_NAME, RefineSettings, StopFlag, refine_task
from repho_ros.cli.inputs import InputOptions
from repho_ros.errors import InputError, RephoError
from repho_ros.fileio import atomic_write

REFINED_NAME = "refined.npz"
METRICS_NAME = "metrics.json"
#: Seconds between progress lines while nothing finishes.
PROGRESS_INTERVAL_S = 30.0
#: Seconds between the driver's looks at its stop signal while it waits for the tasks.
STOP_POLL_S = 0.5
#: Object store of a local Ray instance [bytes]: room for the in-flight inputs and results.
LOCAL_OBJECT_STORE_BYTES = 256 * 1024 * 1024


@dataclass
class BatchOptions:
    """How a batch runs (the refinement itself is :class:`RefineSettings`).

    Attributes:
        out_dir: output folder (``DIR/<seq>/``, ``batch.json``, ``summary.md/json``).
        settings: per-sequence refinement settings.
        gt_root: ground-truth file or folder (Tables 1 and 2 over the set), or None.
        workers: sequences in flight at once (None: CPUs // cpus_per_sequence).
        cpus_per_sequence: CPUs each task reserves (Ray ``num_cpus``) and threads it uses.
        address: Ray cluster address (None: start Ray locally).
        retries: attempts after a worker dies (Ray ``max_retries``).
        inputs: the input options (``--object-dir`` for every input and ground truth instead of the nearest
            ``objects/`` folder, ``--namespace`` of bags, the world frame of camera-frame inputs and ground
            truths ``--up/--floor/--extrinsics``; None each: found or estimated per sequence).
        windows: ``{"window_s", "no_windows"}`` (``--window-s`` / ``--no-windows``, ``batch/windowed.py``), or
            None: sequences longer than the preset's ``refine.windows.auto_above_s`` are refined in windows.
    """

    out_dir: Path
    settings: RefineSettings = field(default_factory=RefineSettings)
    gt_root: str | None = None
    workers: int | None = None
    cpus_per_sequence: int = 1
    address: str | None = None
    retries: int = 2
    inputs: InputOptions = field(default_factory=lambda: InputOptions(namespace=None))
    windows: dict | None = None


def error_line(exc: BaseException) -> str:
    """The one-line error of a failed task (the original exception, not Ray's wrapper)."""
    import ray.exceptions

    if isinstance(exc, ray.exceptions.RayTaskError) and exc.cause is not None:
        exc = exc.cause
    if isinstance(exc, RephoError):
        text = str(exc)
    elif isinstance(
        exc, (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError, ray.exceptions.LocalRayletDiedError)
    ):
        text = f"the worker process died ({exc.__class__.__name__}) on every attempt"
    else:
        text = f"{exc.__class__.__name__}: {exc}"
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[0] if lines else exc.__class__.__name__


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast (InputError) when nothing listens at a ``host:port`` address; Ray itself retries for
    minutes. Other address forms (``auto``, ``ray://...``) are left to Ray."""
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "://" in address:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise InputError(
            address,
            f"no Ray cluster answers there ({exc.__class__.__name__}: {exc}); start one with "
            "`ray start --head` or leave --address out to run locally",
            "--address",
        ) from None


def start_ray(address: str | None, num_cpus: int) -> bool:
    """Connect to ``address`` or start a local instance with ``num_cpus`` CPUs; True if this call
    initialised Ray (the caller then shuts it down), False if the process had initialised it already
    (a program or test that runs several batches on one Ray instance)."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if ray.is_initialized():
        return False

    common = dict(log_to_driver=False, logging_level=logging.WARNING, configure_logging=True)
    if address:
        try:
            ray.init(address=address, **common)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise InputError(
                address,
                f"cannot join the Ray cluster ({exc.__class__.__name__}: "
                f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''})",
                "--address",
            ) from None
        return True
    ray.init(
        address="local",
        num_cpus=num_cpus,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        object_store_memory=LOCAL_OBJECT_STORE_BYTES,
        **common,
    )
    return True


def _finished(out_dir: Path, name: str, entry: dict) -> bool:
    return entry["state"] == "done" and (out_dir / name / REFINED_NAME).is_file()


def _gt_unit_for(unit: SequenceInput, index: dict) -> SequenceInput | None:
    """The ground truth matched to ``unit`` by name, unless it is the input itself."""
    gt_unit = match_ground_truth(unit.name, index)
    if gt_unit is None or (
        Path(gt_unit.path).resolve() == Path(unit.path).resolve() and gt_unit.namespace == unit.namespace
    ):
        return None
    return gt_unit


def _load_gt(unit: SequenceInput, seq, index: dict, echo, world_override=None) -> tuple[SequenceInput | None, object]:
    """The ground truth of ``unit`` (unit, sequence), or (None, None) with a note when there is none or
    it cannot be read or compared: the sequence is refined anyway, only not evaluated."""
    from repho_ros.metrics import check_pair

    if not index:
        return None, None
    gt_unit = _gt_unit_for(unit, index)
    if gt_unit is None:
        echo(f"batch: {unit.name}: no ground truth of that name; it will not be evaluated")
        return None, None
    try:
        gt = load_unit(gt_unit, world_override)
        check_pair(gt, seq, gt_unit.path, unit.path)
    except RephoError as exc:
        echo(f"batch: {unit.name}: not evaluated: {error_line(exc)}")
        return None, None
    return gt_unit, gt


def _save_outputs(seq_dir: Path, out: dict, gt_unit: SequenceInput | None) -> None:
    from repho_ros.data.io_repho import save_sequence

    save_sequence(out["refined"], seq_dir / REFINED_NAME)
    if out["metrics"] is not None:
        atomic_write(
            seq_dir / METRICS_NAME,
            json.dumps({"ground_truth": gt_unit.path if gt_unit else None, "totals": out["metrics"]}, indent=2) + "\n",
        )


def _metrics_of(out_dir: Path, unit: SequenceInput, index: dict, echo, world_override=None) -> dict | None:
    """The metric totals of a done sequence: its ``metrics.json`` if it was computed against the same
    ground truth, else computed now (a ground truth given only on a later run)."""
    from repho_ros.data.io_repho import load_sequence

    gt_unit = _gt_unit_for(unit, index)
    if gt_unit is None:
        return None
    path = out_dir / unit.name / METRICS_NAME
    if path.is_file():
        data = json.loads(path.read_text())
        if data.get("ground_truth") == gt_unit.path:
            return data["totals"]
    echo(f"batch: evaluating {unit.name} against {gt_unit.path}")
    totals = sequence_totals(
        load_unit(gt_unit, world_override),
        {"input": load_unit(unit, world_override), "refined": load_sequence(out_dir / unit.name / REFINED_NAME)},
        gt_source=gt_unit.path,
    )
    atomic_write(path, json.dumps({"ground_truth": gt_unit.path, "totals": totals}, indent=2) + "\n")
    return totals


def run_batch(inputs: list[str], opts: BatchOptions, echo=None) -> int:
    """Refine every sequence of ``inputs`` into ``opts.out_dir``; returns 0 if all are done, 1 if any failed,
    130 / 143 when SIGINT / SIGTERM stopped it (the running sequences finish their current iteration and
    write their best output so far; the manifest marks them ``interrupted``, a rerun resumes them).

    Raises:
        InputError: an input or ``--gt`` that does not exist, clashing names, a manifest written
            with other settings, another batch on the same folder, a cluster that cannot be joined.
    """
    echo = echo or (lambda s: print(s, file=sys.stderr, flush=True))
    c = max(1, int(opts.cpus_per_sequence))
    out_dir = Path(opts.out_dir).resolve()
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(out_dir, "exists and is not a folder", "--out")
    from repho_ros.train.config import load_refine_config

    st = opts.settings
    load_refine_config(st.preset, st.config, st.ablation)  # unknown preset / ablation: fail before any work
    if opts.address:
        check_reachable(opts.address)
    units = discover(inputs, opts.inputs.object_dir, opts.inputs.namespace)
    gt_index = ground_truth_index(opts.gt_root, opts.inputs.object_dir) if opts.gt_root else {}
    t_start = time.monotonic()
    with OutputLock(out_dir):
        windows = {"windows": opts.windows} if opts.windows else {}  # batches without the options still match
        manifest = Manifest(out_dir, opts.settings.as_dict() | windows)
        for u in units:
            manifest.add(u.name, u.path, u.kind)
        todo = [u for u in units if not _finished(out_dir, u.name, manifest.sequences[u.name])]
        for u in todo:
            manifest.sequences[u.name].update(state="pending")
        manifest.save()
        skipped = len(units) - len(todo)
        echo(f"batch: {len(units)} sequences, {skipped} already done, {len(todo)} to refine into {out_dir}")
        stop_code = _run_tasks(todo, opts, c, manifest, out_dir, gt_index, echo) if todo else None
        metrics = {}
        for u in units:
            if manifest.sequences[u.name]["state"] == "done" and gt_index:
                try:
                    m = _metrics_of(out_dir, u, gt_index, echo, opts.inputs.world)
                except RephoError as exc:
                    echo(f"batch: {u.name}: not evaluated: {exc}")
                    m = None
                if m is not None:
                    metrics[u.name] = m
        entries = {u.name: manifest.sequences[u.name] for u in units}
        markdown, data = build_summary(entries, metrics, time.monotonic() - t_start)
        md_path, _ = write_summary(out_dir, markdown, data)
    print(markdown, flush=True)
    counts = {s: sum(e["state"] == s for e in entries.values()) for s in STATES}
    stopped = f", {counts['interrupted']} interrupted, {counts['pending']} not started" if stop_code else ""
    echo(f"batch: {counts['done']} done, {counts['failed']} failed{stopped}; summary in {md_path} and summary.json")
    if stop_code:
        echo(f"batch: stopped; run the same command again to resume ({manifest.path})")
        return stop_code
    return 1 if counts["failed"] else 0


def _collect(ref, unit, gt_unit, t0: float, manifest: Manifest, out_dir: Path, progress: Progress, echo) -> None:
    """Write the outputs of a finished (or stopped) task and its manifest entry."""
    import ray

    try:
        out = ray.get(ref)
    except Exception as exc:  # the task's own error or a worker that died every attempt
        manifest.set(unit.name, state="failed", error=error_line(exc), wall_s=time.monotonic() - t0)
        echo(f"batch: failed {unit.name}: {manifest.sequences[unit.name]['error']}")
        return
    _save_outputs(out_dir / unit.name, out, gt_unit)
    stopped = out.get("stopped")
    if not stopped:
        progress.durations.append(time.monotonic() - t0)
    manifest.set(
        unit.name,
        state="interrupted" if stopped else "done",
        error=None,
        wall_s=out["wall_s"],
        result=out["result"],
        resumed=out["resumed"],
        stopped=stopped,
    )
    r = out["result"]
    what = f"interrupted {unit.name} after iteration {stopped['iteration']}" if stopped else f"done {unit.name}"
    echo(
        f"batch: {what}: SR-B {r['SR-B']:.0f}, SR-F {r['SR-F']:.2f}, "
        f"{_fmt_s(out['wall_s'])}{' (resumed)' if out['resumed'] else ''}"
        + (f"; resumes from iteration {stopped['resume_iteration']}" if stopped else "")
    )
    if out.get("metrics_error"):
        echo(f"batch: {unit.name}: not evaluated: {out['metrics_error']}")


def _run_tasks(
    todo: list[SequenceInput], opts: BatchOptions, c: int, manifest: Manifest, out_dir: Path, gt_index: dict, echo
) -> int | None:
    """Run the tasks of ``todo``; returns the stop signal's exit code (130 / 143) or None."""
    import ray

    from repho_ros.cli.stopping import StopSignals

    workers = opts.workers or max(1, (os.cpu_count() or 1) // c)
    preinitialised = ray.is_initialized()
    owned = start_ray(opts.address, workers * c)
    # after ray.init, which sets its own SIGTERM handler in the driver
    with StopSignals(echo) as stop:
        try:
            return _schedule(todo, opts, c, manifest, out_dir, gt_index, echo, workers, preinitialised, stop)
        finally:
            if owned:
                ray.shutdown()  # a local instance stops; a cluster only loses this driver


def _schedule(todo, opts, c, manifest, out_dir, gt_index, echo, workers, preinitialised, stop) -> int | None:
    import ray

    cluster_cpus = int(ray.cluster_resources().get("CPU", 0))
    if c > cluster_cpus:
        raise InputError("--cpus-per-sequence", f"{c} CPUs per sequence but the Ray cluster has {cluster_cpus}")
    if (opts.address or preinitialised) and not opts.workers:
        workers = max(1, cluster_cpus // c)
    remote = ray.remote(refine_task)
    stop_flag = ray.remote(num_cpus=0)(StopFlag).remote()
    flag_sent = False
    queue, running = deque(todo), {}
    names = [u.name for u in todo]
    progress = Progress(len(todo), workers, echo)

    def counts() -> dict:
        states = [manifest.sequences[n]["state"] for n in names]
        return {s: states.count(s) for s in STATES}

    def running_times() -> list[tuple[float, float | None]]:
        now = time.monotonic()
        return [(now - t0, task_eta_s(out_dir / u.name)) for u, _, t0 in running.values()]

    where = (
        f"the cluster at {opts.address}"
        if opts.address
        else "this process's Ray instance"
        if preinitialised
        else "a local Ray instance"
    )
    echo(f"batch: {workers} at a time, {c} CPU(s) each, on {where} ({cluster_cpus} CPUs)")
    while queue or running:
        while queue and len(running) < workers and not stop.is_set():
            unit = queue.popleft()
            entry = manifest.sequences[unit.name]
            try:
                seq = load_unit(unit, opts.inputs.world)
            except RephoError as exc:
                manifest.set(unit.name, state="failed", error=error_line(exc))
                echo(f"batch: failed {unit.name}: {entry['error']}")
                continue
            gt_unit, gt = _load_gt(unit, seq, gt_index, echo, opts.inputs.world)
            seq_dir = out_dir / unit.name
            for stale in (PROGRESS_NAME, METRICS_NAME):  # rewritten by this attempt
                (seq_dir / stale).unlink(missing_ok=True)
            ref = remote.options(
                num_cpus=c, max_retries=int(opts.retries), retry_exceptions=False, name=f"refine {unit.name}"
            ).remote(seq, gt, opts.settings, c, str(seq_dir), stop_flag, opts.windows)
            running[ref] = (unit, gt_unit, time.monotonic())
            manifest.set(unit.name, state="running", error=None, attempts=entry.get("attempts", 0) + 1)
            progress.last_line = 0.0  # a line after this round of submissions
        if not running:
            break
        if stop.is_set() and not flag_sent:
            stop_flag.set.remote(stop.signal_name)
            flag_sent = True
            echo(
                f"batch: {stop.signal_name}: {len(running)} running sequence(s) finish their current iteration and "
                f"write their best output so far; {len(queue)} not started"
            )
        if progress.last_line == 0.0:
            progress.line(counts(), running_times())
        # short waits: a stop signal is acted on at once
        ready, _ = ray.wait(list(running), num_returns=1, timeout=STOP_POLL_S)
        for ref in ready:
            _collect(ref, *running.pop(ref), manifest, out_dir, progress, echo)
        if ready or time.monotonic() - progress.last_line >= PROGRESS_INTERVAL_S:
            progress.line(counts(), running_times())
    return stop.exit_code if stop.is_set() else None
