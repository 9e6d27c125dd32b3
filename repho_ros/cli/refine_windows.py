"""The windowed path of ``repho refine`` for long sequences (``repho_ros/batch/windowed.py``).

A sequence longer than the preset's ``refine.windows.auto_above_s`` (12 s) is refined in windows;
``--window-s S`` forces windows of about S seconds, ``--no-windows`` one policy for the whole sequence. The
windows train in parallel on Ray: a local instance with this machine's CPUs, or the cluster at ``--address``
(as ``repho batch``); ``--workers`` windows at once. ``--policy`` (inference with one checkpoint) never uses
windows.
"""

from __future__ import annotations

import sys
from pathlib import Path

from repho_ros.errors import InputError


def add_window_choice(p):
    """``--window-s`` / ``--no-windows`` (``repho refine``, ``repho batch``); returns their argument group."""
    g = p.add_argument_group("long sequences (windows)")
    how = g.add_mutually_exclusive_group()
    how.add_argument(
        "--window-s",
        type=float,
        default=None,
        help="refine in windows of about this many seconds; not given: in windows above the preset's "
        "refine.windows.auto_above_s",
    )
    how.add_argument("--no-windows", action="store_true", help="one policy for the whole sequence, however long")
    return g


def add_window_arguments(p) -> None:
    """``repho refine``'s window options: :func:`add_window_choice`, ``--address`` and ``--workers``."""
    g = add_window_choice(p)
    g.add_argument("--address", default=None, help="Ray cluster for the windows' tasks; not given: a local instance")
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        help="windows trained at once; not given: CPUs // refine.windows.cpus_per_window",
    )


def wants_windows(args, seq, cfg) -> bool:
    """Whether this ``repho refine`` run refines ``seq`` in windows (never with ``--policy``)."""
    from repho_ros.train.windows import use_windows

    if args.window_s is not None and not args.window_s > 0:
        raise InputError("--window-s", f"must be > 0, got {args.window_s}")
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}")
    return not args.policy and use_windows(seq, cfg.windows, args.window_s, args.no_windows)


def run_windowed(args, seq, cfg, out: Path, run_dir: Path, log) -> int:
    """Refine ``seq`` window by window into ``out`` (run files in ``run_dir``); the exit code."""
    import dataclasses

    from repho_ros.batch.task import RefineSettings
    from repho_ros.batch.windowed import refine_windowed
    from repho_ros.cli.stopping import StopSignals
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.fileio import exclusive_lock

    settings = RefineSettings(
        args.preset, args.config, args.ablation, args.minutes, args.samples, args.seed, args.init_policy
    )
    wcfg = cfg.windows if args.workers is None else dataclasses.replace(cfg.windows, workers=int(args.workers))
    if args.address:
        from repho_ros.batch.runner import check_reachable

        check_reachable(args.address)
    with exclusive_lock(run_dir, "--run-dir", folder=True), exclusive_lock(out, "--out"), StopSignals() as stop:
        refined, result = refine_windowed(
            seq,
            settings,
            run_dir,
            wcfg,
            window_s=args.window_s,
            address=args.address,
            resume=args.resume,
            log=log,
            stop_event=stop.event,
        )
        save_sequence(refined, out)
        n = len(result["windows"])
        summary = (
            f"SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}, {100 * result['valid_fraction']:.0f}% frames "
            f"refined, {n} windows ({len(result['handovers'])} of {n - 1} switches passed); run files in {run_dir}"
        )
        if stop.is_set():
            print(
                f"stopped by {stop.signal_name}: wrote the stitched output of the windows so far to {out} ({summary}); "
                "--resume trains the rest",
                file=sys.stderr,
                flush=True,
            )
            return stop.exit_code
    print(f"wrote {out}: {summary}", flush=True)
    return 0
