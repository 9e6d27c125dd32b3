"""``repho refine INPUT --out OUT``: train the tracking policies on one sequence and write the result.

The run folder and the output are locked for the run (a second run on them exits at once naming the
first). SIGINT / SIGTERM finish the current iteration, write the best refined output so far and exit
130 / 143; ``--resume`` then continues from the last checkpoint boundary, exactly as if uninterrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from repho_ros.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "refine",
        help="refine a noisy reconstruction by RL tracking in MuJoCo",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, help="refined sequence (.npz, project format)")
    p.add_argument("--preset", default="cpu", help="preset in config/refine.yaml (cpu, test)")
    p.add_argument("--config", default=None, help="another refine.yaml")
    p.add_argument(
        "--ablation",
        default="preset",
        help="Table 3 row: naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; "
        "preset (default) = the preset's own switches",
    )
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, help="wall-clock budget")
    budget.add_argument("--samples", type=int, default=None, help="sample budget (all directions); exact with --resume")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue from the run directory's checkpoint")
    p.add_argument("--run-dir", default=None, help="checkpoints, curves, buffer plot (default OUT.run/)")
    p.add_argument("--policy", default=None, help="checkpoint: skip training, refine by inference only")
    p.add_argument(
        "--init-policy",
        default=None,
        help="checkpoint to start the policies from (fine-tuning); "
        "default: the preset's refine.init_policy; 'none' = from scratch",
    )
    p.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    from repho_ros.cli.refine_windows import add_window_arguments

    add_window_arguments(p)
    from repho_ros.cli.inputs import add_input_arguments

    add_input_arguments(p)
    p.set_defaults(func=run)


def one_line(exc: InputError) -> InputError:
    """``exc`` with its problem cut to the first line (+ how many more): torch's state-dict errors span many."""
    lines = [ln.strip() for ln in exc.problem.splitlines() if ln.strip()]
    if len(lines) <= 1:
        return exc
    more = f" (and {len(lines) - 2} more)" if len(lines) > 2 else ""
    return InputError(exc.source, f"{lines[0]} {lines[1]}{more}", exc.key)


def budget_overrides(
    minutes: float | None = None,
    samples: int | None = None,
    policy: str | None = None,
    resume: bool = False,
    init_policy: str | None = None,
) -> dict:
    """The ``overrides`` of :func:`load_refine_config` for the budget and policy options.

    ``minutes`` (wall clock) or ``samples`` (all directions) replace the preset's budget; ``policy``
    (inference only) sets no budget; with ``policy`` or ``resume`` no initial policy is loaded (the
    checkpoint replaces the weights); ``init_policy`` 'none' trains from scratch.
    """
    overrides: dict = {"refine": {}}
    if minutes is not None:
        overrides["refine"].update(max_seconds=60.0 * minutes, max_samples=0)
    if samples is not None:
        overrides["refine"].update(max_samples=samples, max_seconds=0.0)
    if policy:
        overrides["refine"].update(max_samples=0, max_seconds=0.0)
    if policy or resume:  # their checkpoint replaces the weights anyway
        overrides["refine"]["init_policy"] = ""
    elif init_policy is not None:
        overrides["refine"]["init_policy"] = "" if init_policy.lower() == "none" else init_policy
    return overrides


def refine_run(
    seq,
    cfg,
    env_cfg,
    run_dir: Path,
    seed: int = 0,
    resume: bool = False,
    policy: str | None = None,
    title: str = "",
    log=print,
    on_iteration=None,
    stop_event=None,
    reference=None,
):
    """Train on ``seq`` (or load ``policy``) and return ``(refined HOISequence, result dict)``.

    ``run_dir`` receives ``checkpoint.pt`` (at every checkpoint boundary, where all worlds restart, so resuming
    from it reproduces the uninterrupted run exactly; and at the end of the budget), ``curves.csv/png`` and
    ``buffer.png``; ``resume`` continues from its checkpoint. ``log(line)`` gets the progress lines,
    ``on_iteration(stats)`` (if given) the refiner's statistics after every iteration. When ``stop_event``
    (a ``threading.Event``) is set, training ends after the current iteration and the result is the best
    output so far, with ``result["stopped"]`` True and ``result["resume_iteration"]`` the boundary that
    ``--resume`` continues from (a :class:`~repho_ros.cli.stopping.StopMarker` in ``run_dir`` records it).
    ``reference`` (optional) is the cleaned-up input the refiner tracks (``Refiner``'s argument).
    """
    from repho_ros.cli.stopping import StopMarker
    from repho_ros.train.progress import format_progress
    from repho_ros.train.refiner import Refiner

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt = run_dir / "checkpoint.pt"
    marker = StopMarker(run_dir)
    refiner = Refiner(seq, cfg, env_cfg, seed=seed, reference=reference)
    every = cfg.checkpoint_interval_iterations
    stopped = False
    if policy:
        try:
            refiner.load(policy, weights_only=True)
        except InputError as exc:
            raise one_line(exc) from None
    else:
        if resume:
            if ckpt.exists():
                try:
                    refiner.load(ckpt)
                except InputError as exc:
                    raise one_line(exc) from None
                log(f"resumed at iteration {refiner.iteration} ({refiner.samples} samples)")
            elif marker.exists():
                log(f"no checkpoint yet ({marker.describe()}): starting from the beginning")
            else:
                raise InputError(ckpt, "no checkpoint to resume from")
        marker.clear()

        def progress(stats: dict) -> None:
            log(format_progress(stats))
            # Checkpoints only at the run's boundaries (every N iterations, where all worlds restart):
            # resuming from one reproduces the uninterrupted run exactly, also after a stop signal.
            if every and refiner.iteration % every == 0:
                refiner.save(ckpt)
            if on_iteration is not None:
                on_iteration(stats)

        refiner.run(progress=progress, stop_event=stop_event)
        stopped = stop_event is not None and stop_event.is_set() and not refiner.finished
        if not stopped and not (every and refiner.iteration % every == 0):
            refiner.save(ckpt)  # budget spent off a boundary: the final state
        refiner.curves.write_csv(run_dir / "curves.csv")
        refiner.curves.write_png(run_dir / "curves.png", title=title or seq.name)
        refiner.buffer.plot(run_dir / "buffer.png")
    refined, result = refiner.refine_sequence()
    result["stopped"] = stopped
    if stopped:
        refined.meta["stopped_at_iteration"] = refiner.iteration
        result["stopped_at_iteration"] = refiner.iteration
        result["resume_iteration"] = (refiner.iteration // every) * every if every else 0
    return refined, result


def run(args) -> int:
    from repho_ros.cli.inputs import InputOptions
    from repho_ros.cli.stopping import StopMarker, StopSignals
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.fileio import check_writable, exclusive_lock
    from repho_ros.train.config import load_refine_config

    if args.config and not Path(args.config).is_file():
        raise InputError(args.config, "config file not found", "--config")
    out = Path(args.out)
    if out.suffix != ".npz":
        out = out.with_name(out.name + ".npz")
    run_dir = Path(args.run_dir) if args.run_dir else out.with_name(out.stem + ".run")
    check_writable(out, "--out")
    check_writable(run_dir, "--run-dir", directory=True)
    seq = InputOptions.from_args(args).load(args.input)
    overrides = budget_overrides(args.minutes, args.samples, args.policy, args.resume, args.init_policy)
    cfg, env_cfg = load_refine_config(args.preset, args.config, args.ablation, overrides)
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    from repho_ros.cli.refine_windows import run_windowed, wants_windows

    if wants_windows(args, seq, cfg):  # a long sequence: window by window on Ray
        return run_windowed(args, seq, cfg, out, run_dir, log)
    with exclusive_lock(run_dir, "--run-dir", folder=True), exclusive_lock(out, "--out"), StopSignals() as stop:
        refined, result = refine_run(
            seq,
            cfg,
            env_cfg,
            run_dir,
            args.seed,
            args.resume,
            args.policy,
            f"{seq.name} ({args.ablation})",
            log,
            stop_event=stop.event,
        )
        save_sequence(refined, out)
        summary = (
            f"SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}, {100 * result['valid_fraction']:.0f}% "
            f"frames refined; run files in {run_dir}"
        )
        if result["stopped"]:
            StopMarker(run_dir).write(stop.signal_name, result["stopped_at_iteration"], result["resume_iteration"])
            print(
                f"stopped by {stop.signal_name} after iteration {result['stopped_at_iteration']}: wrote the best "
                f"output so far to {out} ({summary}); --resume continues from iteration "
                f"{result['resume_iteration']}",
                file=sys.stderr,
                flush=True,
            )
            return stop.exit_code
    print(f"wrote {out}: {summary}", flush=True)
    return 0
