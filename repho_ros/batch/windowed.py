"""Windowed refinement of one long sequence on Ray: one task per window, then one stitched motion.

The windows (``train/windows.py``) are trained as separate sequences, each by :func:`window_task` (the
``repho refine`` code path, its checkpoints, log and progress file, as a ``repho batch`` task has them) under
``RUN/windows/wKK/``, in parallel on a local Ray instance (this machine's CPUs) or, with an address, on a
cluster. Every window starts from the preset's initial policy. A window's budget: the preset's own when no
budget is given (a window is a clip of the length the presets are made for, so the samples per second of
motion stay the same at any sequence length), else its share of the given total in proportion to its frames.
Its training seed is ``seed + 101 k``. A window whose ``done.json`` is there (same settings) is not trained
again; a window with a checkpoint resumes from it.

Every window tracks its frames of the whole sequence's cleaned-up reference (:func:`window_reference`), so two
windows agree on the frames they share. Then the driver rolls the windows out one after the other
(``train/window_stitch.py``), with one window's refiner (rebuilt from its checkpoint, with the policy its own
output chose: the last or the best snapshot) in memory at a time, and assembles the refined sequence as
``output.assemble_refined`` does.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import resource
import shutil
import threading
import time
from pathlib import Path

import numpy as np

from repho_ros.batch.progress import _fmt_s
from repho_ros.batch.task import CHECKPOINT_NAME, PROGRESS_NAME, RefineSettings, StopFlag, run_dir_of
from repho_ros.fileio import atomic_write
from repho_ros.train.windows import WindowConfig, WindowPlan, plan_windows

WINDOWS_DIR = "windows"
DONE_NAME = "done.json"
PLAN_NAME = "windows.json"
#: Seconds between progress lines while no window finishes, and between looks at the stop event.
PROGRESS_INTERVAL_S = 30.0
POLL_S = 0.5


class FlagEvent:
    """A stop event read from a batch's :class:`StopFlag` actor (``is_set()`` asks it; once set, stays set)."""

    def __init__(self, flag):
        self.flag, self._set = flag, False

    def is_set(self) -> bool:
        if not self._set and self.flag is not None:
            from repho_ros.batch.task import stop_requested

            self._set = stop_requested(self.flag) is not None
        return self._set


def window_dir(run_dir: Path, k: int) -> Path:
    return Path(run_dir) / WINDOWS_DIR / f"w{k:02d}"


def window_settings(settings: RefineSettings, plan: WindowPlan, k: int) -> RefineSettings:
    """Window k's settings: ``settings`` with its share of a given budget (frames of window k over all windows'
    frames) and the seed ``seed + 101 k``."""
    share = float(plan.stops[k] - plan.starts[k]) / float(np.sum(plan.stops - plan.starts))
    return dataclasses.replace(
        settings,
        minutes=None if settings.minutes is None else settings.minutes * share,
        samples=None if settings.samples is None else max(1, int(round(settings.samples * share))),
        seed=settings.seed + 101 * k,
    )


def window_reference(full, hoi_model, start: int, stop: int):
    """Frames ``[start, stop)`` of the whole sequence's cleaned-up reference ``full`` as a window's input reference:
    the clean-up (resting objects, feet grounded at the clip's ends, hands on the object) saw the whole motion, so
    two windows track the same states where they overlap."""
    from repho_ros.sim import Reference

    grip = None if full.grip is None else full.grip[start:stop]
    return Reference.from_qpos(hoi_model, full.qpos[start:stop], full.qvel[start:stop], full.fps, grip)


def window_task(seq, reference, settings: RefineSettings, threads: int, wdir: str, stop_flag=None) -> dict:
    """Train one window (``repho refine``'s ``refine_run`` on ``seq``, tracking ``reference``, in ``wdir/run/``,
    progress in ``wdir/progress.json``, lines in ``wdir/log.txt``; resumes from a checkpoint there). Returns its
    result, the policy its output chose, its samples and iterations, and the worker's peak resident memory [MB]."""
    from repho_ros.batch.task import LOG_NAME, exit_with_parent, stop_requested
    from repho_ros.cli.refine import budget_overrides, refine_run
    from repho_ros.train.config import load_refine_config

    exit_with_parent()
    t0 = time.monotonic()
    wdir = Path(wdir)
    wdir.mkdir(parents=True, exist_ok=True)
    resume = (run_dir_of(wdir) / CHECKPOINT_NAME).is_file()
    overrides = budget_overrides(settings.minutes, settings.samples, resume=resume, init_policy=settings.init_policy)
    overrides["refine"]["update_threads"] = int(threads)
    overrides["env"] = {"num_threads": int(threads)}
    cfg, env_cfg = load_refine_config(settings.preset, settings.config, settings.ablation, overrides)
    stop = threading.Event()
    with open(wdir / LOG_NAME, "a", buffering=1) as log_file:

        def report(stats: dict) -> None:
            progress = {"iteration": int(stats["iteration"]), "samples": int(stats["samples"])}
            atomic_write(wdir / PROGRESS_NAME, json.dumps(progress | {"eta_s": float(stats["eta_s"])}) + "\n")
            if not stop.is_set() and stop_requested(stop_flag):
                stop.set()

        log = lambda line: log_file.write(line + "\n")  # noqa: E731
        refined, result = refine_run(
            seq,
            cfg,
            env_cfg,
            run_dir_of(wdir),
            settings.seed,
            resume,
            log=log,
            on_iteration=report,
            stop_event=stop,
            reference=reference,
        )
    return {
        "result": {k: float(result[k]) for k in ("SR-B", "SR-F", "valid_fraction")},
        "policy": str(result.get("policy", "last")),
        "samples": int(refined.meta.get("samples", 0)),
        "iterations": int(refined.meta.get("iterations", 0)),
        "wall_s": time.monotonic() - t0,
        "stopped": bool(result["stopped"]),
        "resumed": resume,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def _eta_s(running: dict, durations: list[float], queued: int, workers: int, run_dir: Path) -> float:
    """Seconds left: the running windows' own ETA (their ``progress.json``), the queued ones at the mean
    duration of the finished windows (before that, of the running ones' elapsed time + ETA), over ``workers``."""
    now, left, guesses = time.monotonic(), 0.0, []
    for k, t0 in running.values():
        try:
            eta = float(json.loads((window_dir(run_dir, k) / PROGRESS_NAME).read_text())["eta_s"])
        except (OSError, ValueError, KeyError):
            eta = float("nan")
        if eta == eta:
            left += eta
            guesses.append(now - t0 + eta)
    per = np.mean(durations) if durations else (np.mean(guesses) if guesses else float("nan"))
    return (left + queued * per) / max(1, min(workers, queued + len(running)))


def train_windows(
    seq,
    hoi_model,
    reference,
    plan: WindowPlan,
    settings: RefineSettings,
    run_dir: Path,
    wcfg: WindowConfig,
    *,
    address: str | None = None,
    log=print,
    stop_event=None,
) -> list[dict]:
    """Train every window of ``plan`` as a Ray task (``wcfg.cpus_per_window`` CPUs each, ``wcfg.workers`` at once),
    each tracking its frames of ``reference``, the whole sequence's cleaned-up input (``hoi_model``'s layout);
    returns per window :func:`window_task`'s result (None for a window not trained: stopped before it began).
    Progress lines (windows done, running, ETA) go to ``log``."""
    import ray

    from repho_ros.batch.runner import start_ray

    c = int(wcfg.cpus_per_window)
    workers = wcfg.workers or max(1, (os.cpu_count() or 1) // c)
    owned = start_ray(address, workers * c)
    try:
        if address and not wcfg.workers:
            workers = max(1, int(ray.cluster_resources().get("CPU", c)) // c)
        remote = ray.remote(max_calls=1)(window_task)  # a fresh worker per window: its memory ends with it
        flag = ray.remote(num_cpus=0)(StopFlag).remote()
        results: list[dict | None] = [None] * plan.count
        queue = []
        for k in range(plan.count):
            done = window_dir(run_dir, k) / DONE_NAME
            st = window_settings(settings, plan, k)
            if done.is_file() and json.loads(done.read_text()).get("settings") == st.as_dict():
                results[k] = json.loads(done.read_text())["window"]
            else:
                queue.append(k)
        log(
            f"windows: {plan.count} of {np.mean(plan.lengths_s(seq.fps)):.1f} s on average, "
            f"{plan.count - len(queue)} already trained, {workers} at a time, {c} CPU(s) each"
        )
        running, durations, last_line, flagged = {}, [], time.monotonic(), False
        while queue or running:
            while queue and len(running) < workers and not (stop_event is not None and stop_event.is_set()):
                k = queue.pop(0)
                a, b = int(plan.starts[k]), int(plan.stops[k])
                ref = remote.options(num_cpus=c, name=f"window {k}").remote(
                    seq.slice(a, b),
                    window_reference(reference, hoi_model, a, b),
                    window_settings(settings, plan, k),
                    c,
                    str(window_dir(run_dir, k)),
                    flag,
                )
                running[ref] = (k, time.monotonic())
            if not running:
                break
            if time.monotonic() - last_line >= PROGRESS_INTERVAL_S:  # after the submissions: counts are current
                finished = sum(r is not None for r in results)
                eta = _eta_s(running, durations, len(queue), workers, run_dir)
                log(f"windows: {finished}/{plan.count} done, {len(running)} running, ETA {_fmt_s(eta)}")
                last_line = time.monotonic()
            if stop_event is not None and stop_event.is_set() and not flagged:
                flag.set.remote("stop")
                flagged = True
            ready, _ = ray.wait(list(running), num_returns=1, timeout=POLL_S)
            for ref in ready:
                k, t0 = running.pop(ref)
                out = ray.get(ref)
                results[k] = out
                if not out["stopped"]:
                    durations.append(time.monotonic() - t0)
                    doc = {"settings": window_settings(settings, plan, k).as_dict(), "window": out}
                    atomic_write(window_dir(run_dir, k) / DONE_NAME, json.dumps(doc, indent=2) + "\n")
                r = out["result"]
                log(
                    f"windows: w{k:02d} {'stopped' if out['stopped'] else 'done'}: SR-F {r['SR-F']:.2f} on its "
                    f"own frames, {out['samples']} samples, {_fmt_s(out['wall_s'])}, peak {out['peak_rss_mb']:.0f} MB"
                )
            if ready:
                last_line = 0.0  # a progress line once the next windows are submitted
        return results
    finally:
        if owned:
            ray.shutdown()


@contextlib.contextmanager
def chosen_policy(refiner, name: str):
    """Within the block ``refiner``'s forward actor and reference are those of its output's ``name`` (``last``,
    or ``best@i`` / ``best-avg@i``: the best snapshot, with the reference it tracked then)."""
    from repho_ros.train.snapshot import weights_loaded

    snap = refiner.best
    if not name.startswith("best") or snap is None:
        yield refiner
        return
    current = refiner.reference
    refiner.track_states(snap.reference_qpos, snap.reference_qvel)
    try:
        with weights_loaded(refiner.policies.actor("forward"), snap.actor_state):
            yield refiner
    finally:
        refiner.set_reference(current)


def stitch_windows(
    seq, hoi_model, reference, plan: WindowPlan, windows: list[dict | None], settings: RefineSettings, run_dir: Path
):
    """The refined sequence and result of the trained ``windows`` (:func:`train_windows`) rolled out as one motion.
    A window never trained leaves its frames to the input (invalid); the next window restarts after it."""
    from repho_ros.cli.refine import budget_overrides
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.output import assemble_refined
    from repho_ros.train.refiner import Refiner
    from repho_ros.train.window_stitch import WindowRoller, stitch

    cfg, env_cfg = load_refine_config(
        settings.preset, settings.config, settings.ablation, budget_overrides(resume=True)
    )
    input_qpos = reference.qpos

    @contextlib.contextmanager
    def open_window(k: int):
        ckpt = run_dir_of(window_dir(run_dir, k)) / CHECKPOINT_NAME
        if windows[k] is None or not ckpt.is_file():
            yield None
            return
        a, b = int(plan.starts[k]), int(plan.stops[k])
        refiner = Refiner(
            seq.slice(a, b),
            cfg,
            env_cfg,
            seed=settings.seed + 101 * k,
            reference=window_reference(reference, hoi_model, a, b),
        )
        refiner.load(ckpt)
        with chosen_policy(refiner, windows[k]["policy"]):
            yield WindowRoller(refiner)

    stitched = stitch(
        plan,
        open_window,
        input_qpos,
        invalid_tail_steps=cfg.invalid_tail_steps,
        restart_after_failure=cfg.restart_after_failure,
    )
    trained = [w for w in windows if w is not None]
    refined, result = assemble_refined(
        seq,
        hoi_model,
        stitched.rollout,
        iteration=sum(w["iterations"] for w in trained),
        samples=sum(w["samples"] for w in trained),
    )
    result["policy"] = "windows"
    result["windows"] = [
        None
        if w is None
        else {k: w[k] for k in ("policy", "samples", "wall_s", "peak_rss_mb")} | {"SR-F": w["result"]["SR-F"]}
        for w in windows
    ]
    result["handovers"] = [h["frame"] for h in stitched.handovers]
    result["plan"] = plan.to_dict()
    refined.meta.update(policy="windows", windows=plan.to_dict(), handovers=result["handovers"])
    return refined, result


def refine_windowed(
    seq,
    settings: RefineSettings,
    run_dir,
    wcfg: WindowConfig,
    *,
    window_s: float | None = None,
    address: str | None = None,
    resume: bool = False,
    log=print,
    stop_event=None,
):
    """Refine ``seq`` window by window (plan, train on Ray, stitch); returns ``(refined, result)`` as
    ``refine_run`` does, with ``result["windows"]`` (per window: policy, samples, wall time, peak memory, its own
    SR-F), ``handovers`` (the switch frames passed) and ``plan``; ``result["stopped"]`` when ``stop_event`` ended
    the training early. Without ``resume`` the run folder's earlier windows are removed first."""
    run_dir = Path(run_dir)
    plan = plan_windows(seq, wcfg, window_s)
    if not resume and (run_dir / WINDOWS_DIR).exists():
        shutil.rmtree(run_dir / WINDOWS_DIR)
    (run_dir / WINDOWS_DIR).mkdir(parents=True, exist_ok=True)
    atomic_write(run_dir / PLAN_NAME, json.dumps({"plan": plan.to_dict(), "settings": settings.as_dict()}) + "\n")
    t0 = time.monotonic()
    from repho_ros.sim import Reference, build_model_for
    from repho_ros.train.config import load_refine_config

    _, env_cfg = load_refine_config(settings.preset, settings.config, settings.ablation)
    hoi_model = build_model_for(seq, env_cfg.sim)
    reference = Reference.from_sequence(seq, hoi_model)  # cleaned up once, over the whole motion
    windows = train_windows(
        seq, hoi_model, reference, plan, settings, run_dir, wcfg, address=address, log=log, stop_event=stop_event
    )
    train_s = time.monotonic() - t0
    refined, result = stitch_windows(seq, hoi_model, reference, plan, windows, settings, run_dir)
    result["train_wall_s"], result["stitch_wall_s"] = train_s, time.monotonic() - t0 - train_s
    result["stopped"] = any(w is None or w["stopped"] for w in windows)
    result["stopped_at_iteration"], result["resume_iteration"] = refined.meta["iterations"], 0  # per window
    return refined, result
