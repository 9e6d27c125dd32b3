"""``repho refine INPUT --out OUT``: train the tracking policies on one sequence and write the result."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from repho_ros.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser("refine", help="refine a noisy reconstruction by RL tracking in MuJoCo",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("input", help="sequence file (project .npz, VisTracker .pkl, BEHAVE/InterCap dir)")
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
    p.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    from repho_ros.formats.world_override import add_world_frame_arguments

    add_world_frame_arguments(p)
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


def load_input(path: str, object_dir: str | None = None, world=None):
    """Read any supported sequence format."""
    try:
        from repho_ros.formats import load_any
    except ImportError:  # pragma: no cover - formats always ship; keeps the CLI usable on project files
        from repho_ros.data.io_repho import load_sequence

        return load_sequence(path)
    return load_any(path, object_dir=object_dir, world_override=world)


def budget_overrides(minutes: float | None = None, samples: int | None = None, policy: str | None = None,
                     resume: bool = False, init_policy: str | None = None) -> dict:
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


def refine_run(seq, cfg, env_cfg, run_dir: Path, seed: int = 0, resume: bool = False, policy: str | None = None,
               title: str = "", log=print, on_iteration=None):
    """Train on ``seq`` (or load ``policy``) and return ``(refined HOISequence, result dict)``.

    ``run_dir`` receives ``checkpoint.pt`` (every checkpoint interval and at the end), ``curves.csv/png``
    and ``buffer.png``; ``resume`` continues from its checkpoint. ``log(line)`` gets the progress lines,
    ``on_iteration(stats)`` (if given) the refiner's statistics after every iteration.
    On KeyboardInterrupt the checkpoint is written and the interrupt re-raised.
    """
    from repho_ros.train.refiner import Refiner

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt = run_dir / "checkpoint.pt"
    refiner = Refiner(seq, cfg, env_cfg, seed=seed)
    if policy:
        refiner.load_state(policy, weights_only=True)
    else:
        if resume:
            if not ckpt.exists():
                raise InputError(ckpt, "no checkpoint to resume from")
            refiner.load_state(ckpt)
            log(f"resumed at iteration {refiner.iteration} ({refiner.samples} samples)")
        log(f"refining {seq.name}: {seq.num_frames} frames, directions {refiner.directions}, "
            f"{cfg.num_envs} worlds x {cfg.num_steps_per_env} steps, budget "
            + (f"{cfg.max_samples} samples" if cfg.max_samples else f"{cfg.max_seconds / 60:.1f} min"))
        try:
            def progress(stats: dict) -> None:
                log(format_progress(stats))
                if on_iteration is not None:
                    on_iteration(stats)

            refiner.run(progress=progress, checkpoint_path=ckpt)
        except KeyboardInterrupt:
            refiner.save(ckpt)
            raise
        refiner.curves.write_csv(run_dir / "curves.csv")
        refiner.curves.write_png(run_dir / "curves.png", title=title or seq.name)
        refiner.buffer.plot(str(run_dir / "buffer.png"), seq.fps)
    return refiner.refine_sequence()


def run(args) -> int:
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.train.config import load_refine_config

    from repho_ros.formats.world_override import override_from_args

    seq = load_input(args.input, args.object_dir, override_from_args(args))
    overrides = budget_overrides(args.minutes, args.samples, args.policy, args.resume, args.init_policy)
    cfg, env_cfg = load_refine_config(args.preset, args.config, args.ablation, overrides)
    out = Path(args.out)
    run_dir = Path(args.run_dir) if args.run_dir else out.with_name(out.stem + ".run")
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    try:
        refined, result = refine_run(seq, cfg, env_cfg, run_dir, args.seed, args.resume, args.policy,
                                     f"{seq.name} ({args.ablation})", log)
    except KeyboardInterrupt:
        print(f"interrupted; checkpoint in {run_dir / 'checkpoint.pt'} (continue with --resume)", file=sys.stderr)
        return 130
    save_sequence(refined, out)
    print(f"wrote {out}: SR-B {result['SR-B']:.0f}, SR-F {result['SR-F']:.2f}, "
          f"{100 * result['valid_fraction']:.0f}% frames refined; run files in {run_dir}", flush=True)
    return 0
