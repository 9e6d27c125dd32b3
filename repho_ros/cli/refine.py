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
    p = sub.add_parser("refine", help="refine a noisy reconstruction by RL tracking in MuJoCo",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("input", help="sequence file (project .npz, VisTracker .pkl, BEHAVE/InterCap dir, MCAP bag)")
    p.add_argument("--out", required=True, help="refined sequence (.npz, project format)")
    p.add_argument("--preset", default="cpu", help="preset in config/refine.yaml (cpu, test)")
    p.add_argument("--config", default=None, help="another refine.yaml")
    p.add_argument("--ablation", default="preset",
                   help="Table 3 row: naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; "
                        "preset (default) = the preset's own switches")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, help="wall-clock budget")
    budget.add_argument("--samples", type=int, default=None, help="sample budget (all directions); exact with --resume")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue from the run directory's checkpoint")
    p.add_argument("--run-dir", default=None, help="checkpoints, curves, buffer plot (default OUT.run/)")
    p.add_argument("--policy", default=None, help="checkpoint: skip training, refine by inference only")
    p.add_argument("--init-policy", default=None, help="checkpoint to start the policies from (fine-tuning); "
                   "default: the preset's refine.init_policy; 'none' = from scratch")
    p.add_argument("--object-dir", default=None, help="object templates for real formats (BEHAVE layout)")
    p.add_argument("--namespace", default="/repho/kinematic", help="sequence namespace of an MCAP input")
    p.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    p.set_defaults(func=run)


def format_progress(stats: dict) -> str:
    """One progress line: iteration, samples, rate, episode length, eval SR-F (and where the evaluation
    rollout ended, by which termination rules; ``avg``: the averaged actor's SR-F), coverage, ETA."""
    eta = stats.get("eta_s", float("nan"))
    failed = stats.get("eval_failed_by", "")
    end = f" (ends f{stats['eval_last_frame']} {failed})" if failed and stats.get("evaluated") else ""
    eta_txt = "--:--" if eta != eta else f"{int(eta) // 60:d}:{int(eta) % 60:02d}"
    srf = stats.get("eval_sr_f", float("nan"))
    avg = stats.get("eval_avg_sr_f", float("nan"))
    avg_txt = f" avg {avg:.2f}" if avg == avg and stats.get("evaluated") else ""
    return (f"it {stats['iteration']:5d} | {stats['samples'] / 1000:8.1f}k samples | {stats['samples_per_s']:6.0f} samples/s"
            f" | ep len {stats['mean_rollout_len']:6.1f} | SR-F {'  -  ' if srf != srf else f'{srf:.2f}'}{end}{avg_txt}"
            f" | updated {100 * stats['coverage']:3.0f}% | ETA {eta_txt}")


def load_input(path: str, object_dir: str | None = None, namespace: str = "/repho/kinematic"):
    """Read any supported sequence: project .npz, VisTracker .pkl, BEHAVE/InterCap folder, or the
    ``namespace`` sequence of an MCAP bag (a crashed recording's ``.part`` up to its last complete chunk)."""
    if str(path).endswith((".mcap", ".mcap.part")):
        from msg_adapters.bagfile import read_bag_sequence

        return read_bag_sequence(path, namespace)
    from repho_ros.formats import load_any

    return load_any(path, object_dir=object_dir)


def one_line(exc: InputError) -> InputError:
    """``exc`` with its problem cut to the first line (+ how many more): torch's state-dict errors span many."""
    lines = [ln.strip() for ln in exc.problem.splitlines() if ln.strip()]
    if len(lines) <= 1:
        return exc
    more = f" (and {len(lines) - 2} more)" if len(lines) > 2 else ""
    return InputError(exc.source, f"{lines[0]} {lines[1]}{more}", exc.key)


def run(args) -> int:
    from repho_ros.fileio import check_writable, exclusive_lock
    from repho_ros.train.config import load_refine_config
    from repho_ros.cli.stopping import StopSignals

    if args.config and not Path(args.config).is_file():
        raise InputError(args.config, "config file not found", "--config")
    out = Path(args.out)
    if out.suffix != ".npz":
        out = out.with_name(out.name + ".npz")
    run_dir = Path(args.run_dir) if args.run_dir else out.with_name(out.stem + ".run")
    check_writable(out, "--out")
    check_writable(run_dir, "--run-dir", directory=True)
    seq = load_input(args.input, args.object_dir, args.namespace)
    overrides: dict = {"refine": {}}
    if args.minutes is not None:
        overrides["refine"].update(max_seconds=60.0 * args.minutes, max_samples=0)
    if args.samples is not None:
        overrides["refine"].update(max_samples=args.samples, max_seconds=0.0)
    if args.policy:
        overrides["refine"].update(max_samples=0, max_seconds=0.0)
    if args.policy or args.resume:  # their checkpoint replaces the weights anyway
        overrides["refine"]["init_policy"] = ""
    elif args.init_policy is not None:
        overrides["refine"]["init_policy"] = "" if args.init_policy.lower() == "none" else args.init_policy
    cfg, env_cfg = load_refine_config(args.preset, args.config, args.ablation, overrides)
    with exclusive_lock(run_dir, "--run-dir", folder=True), exclusive_lock(out, "--out"), StopSignals() as stop:
        return _refine(args, seq, cfg, env_cfg, out, run_dir, stop)


def _refine(args, seq, cfg, env_cfg, out: Path, run_dir: Path, stop) -> int:
    """Train (or resume) under the held locks; on a stop signal write the best output so far."""
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.train.refiner import Refiner
    from repho_ros.cli.stopping import StopMarker

    ckpt = run_dir / "checkpoint.pt"
    marker = StopMarker(run_dir)
    refiner = Refiner(seq, cfg, env_cfg, seed=args.seed)
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    every = cfg.checkpoint_interval_iterations
    stopped = False
    if args.policy:
        try:
            refiner.load_state(args.policy, weights_only=True)
        except InputError as exc:
            raise one_line(exc) from None
    else:
        if args.resume:
            if ckpt.exists():
                try:
                    refiner.load_state(ckpt)
                except InputError as exc:
                    raise one_line(exc) from None
                log(f"resumed at iteration {refiner.iteration} ({refiner.samples} samples)")
            elif marker.exists():
                log(f"no checkpoint yet ({marker.describe()}): starting from the beginning")
            else:
                raise InputError(ckpt, "no checkpoint to resume from")
        marker.clear()
        log(f"refining {seq.name}: {seq.num_frames} frames, directions {refiner.directions}, "
            f"{cfg.num_envs} worlds x {cfg.num_steps_per_env} steps, budget "
            + (f"{cfg.max_samples} samples" if cfg.max_samples else f"{cfg.max_seconds / 60:.1f} min"))

        def progress(stats: dict) -> None:
            log(format_progress(stats))
            # Checkpoints only at the run's boundaries (every N iterations, where all worlds restart):
            # resuming from one reproduces the uninterrupted run exactly, also after a stop signal.
            if every and refiner.iteration % every == 0:
                refiner.save(ckpt)

        refiner.run(progress=progress, stop_event=stop.event)
        stopped = stop.is_set() and not refiner.finished  # a stop during the last iteration changes nothing
        if not stopped and not (every and refiner.iteration % every == 0):
            refiner.save(ckpt)  # budget spent off a boundary: the final state
        refiner.curves.write_csv(run_dir / "curves.csv")
        refiner.curves.write_png(run_dir / "curves.png", title=f"{seq.name} ({args.ablation})")
        refiner.buffer.plot(str(run_dir / "buffer.png"), seq.fps)
    refined, result = refiner.refine_sequence()
    if stopped:
        refined.meta["stopped_at_iteration"] = refiner.iteration
    save_sequence(refined, out)
    summary = (f"SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}, {100 * result['valid_fraction']:.0f}% frames "
               f"refined; run files in {run_dir}")
    if stopped:
        resume_at = (refiner.iteration // every) * every if every else 0
        marker.write(stop.signal_name, refiner.iteration, resume_at)
        print(f"stopped by {stop.signal_name} after iteration {refiner.iteration}: wrote the best output so far to "
              f"{out} ({summary}); --resume continues from iteration {resume_at}", file=sys.stderr, flush=True)
        return stop.exit_code
    print(f"wrote {out}: {summary}", flush=True)
    return 0
