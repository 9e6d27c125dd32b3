"""``repho pretrain --out DIR``: train one tracking prior over a corpus of clips (``repho_ros/train/pretrain.py``).

``DIR`` receives ``checkpoint.pt`` (the prior: ``repho refine --init-policy DIR/checkpoint.pt`` loads it),
``resume.pt`` (the rest of the run's state), ``corpus.json`` (the clips and the seed ranges kept out),
``prior.json`` (samples, wall time, the code's commit), ``curves.csv`` and ``curves.png``. They are
written at a round boundary at least every ``checkpoint_minutes`` and at the end. A folder holding the
shipped prior's files (``repho_ros/models/``: ``prior.pt``, ``prior_resume.pt``, ``prior_corpus.json``, ...)
keeps those names, so ``--out repho_ros/models --resume`` continues the shipped prior in place. SIGINT / SIGTERM abandon
the current round and write the last boundary's state; ``--resume`` continues from it exactly.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from repho_ros.errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "pretrain",
        help="train one tracking prior over a corpus of clips (fine-tuned by repho refine)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, help="run folder (checkpoint.pt, resume.pt, corpus.json, curves)")
    p.add_argument("--preset", default="default", help="preset in config/pretrain.yaml (default, test)")
    p.add_argument("--config", default=None, help="another pretrain.yaml")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--samples", type=int, default=None, help="sample budget of the run, all sessions together")
    budget.add_argument("--minutes", type=float, default=None, help="wall-clock budget of this session")
    p.add_argument("--seed", type=int, default=0, help="training seed (with --resume: the run's own)")
    p.add_argument("--resume", action="store_true", help="continue exactly from the run folder's state")
    p.add_argument("--workers", type=int, default=0, help="Ray collector actors (0 = collect in this process)")
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray instance)")
    p.add_argument("--corpus-dir", action="append", default=[], help="a folder of your sequences to add (repeatable)")
    p.add_argument("--kinds", default=None, help="synthetic kinds, comma-separated (default: the preset's)")
    p.add_argument("--seeds-per-kind", type=int, default=None, help="generator seeds per kind")
    p.add_argument("--checkpoint-minutes", type=float, default=None, help="least time between checkpoints")
    p.add_argument("--quiet", action="store_true", help="no per-round progress lines")
    p.set_defaults(func=run)


def code_commit() -> str:
    """The commit of the package's source (``+dirty`` with uncommitted changes under repho_ros/ or config/);
    ``unknown`` outside a git checkout."""
    from repho_ros.config import CONFIG_DIR

    root = CONFIG_DIR.parent
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--", "repho_ros", "config"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def format_round(row: dict, num_clips: int, eta_s: float) -> str:
    """The progress line of a round."""
    eta = "--:--" if eta_s != eta_s else f"{int(eta_s) // 3600:d}:{int(eta_s) % 3600 // 60:02d}:{int(eta_s) % 60:02d}"
    kinds = {k.split("/", 1)[1]: v for k, v in row.items() if k.startswith("success/") and v == v}
    mean = sum(kinds.values()) / len(kinds) if kinds else float("nan")
    srf = row["round_sr_f"]
    return (
        f"round {row['round']:5d} | it {row['iteration']:6d} | {row['samples'] / 1e6:8.3f}M samples | "
        f"{row['samples_per_s']:5.0f} samples/s | round SR-F {'  -  ' if srf != srf else f'{srf:.2f}'} | "
        f"success {'  -  ' if mean != mean else f'{mean:.2f}'} over {len(kinds)} kinds, seen {row['seen']}/{num_clips} "
        f"| {row['elapsed_s'] / 3600:5.2f} h | ETA {eta}"
    )


def eta_of(trainer, session_start: float, rate: float) -> float:
    cfg = trainer.cfg
    if cfg.max_samples and rate > 0:
        return max(0.0, (cfg.max_samples - trainer.samples) / rate)
    if cfg.max_minutes:
        return max(0.0, 60.0 * cfg.max_minutes - (time.monotonic() - session_start))
    return float("nan")


def write_prior_json(files: dict, trainer, commit: str, corpus: dict, workers: int) -> None:
    """The run's manifest (``files["manifest"]``): corpus summary, samples, wall time, commit; held-out scores
    that ``bench/prior.py`` wrote there are kept."""
    from repho_ros.fileio import atomic_write

    rows = trainer.rows
    kinds = {k.split("/", 1)[1]: v for k, v in (rows[-1] if rows else {}).items() if k.startswith("success/")}
    data = {
        "format": "repho-prior-1",
        "checkpoint": files["checkpoint"].name,
        "refine_preset": trainer.cfg.refine_preset,
        "samples": trainer.samples,
        "rounds": trainer.round,
        "iterations": trainer.iteration,
        "wall_s": round(trainer.elapsed_s, 1),
        "seed": trainer.seed,
        "commit": commit,
        "collectors": workers or "in-process",
        "corpus": {
            "file": files["corpus"].name,
            "num_clips": corpus["num_clips"],
            "kinds": sorted({c["kind"] for c in corpus["clips"]}),
            "seeds": sorted({c["seed"] for c in corpus["clips"] if c["seed"] >= 0}),
            "variants": sorted({c["variant"] for c in corpus["clips"]}),
            "suite_seeds_kept_out": corpus["suite_seeds"],
            "heldout_seeds_kept_out": corpus["heldout_seeds"],
        },
        "training_success_by_kind": {k: (None if v != v else round(v, 3)) for k, v in kinds.items()},
        "held_out": None,
    }
    old = files["manifest"]
    if old.is_file():  # keep the held-out scores bench/prior.py wrote
        try:
            data["held_out"] = json.loads(old.read_text()).get("held_out")
        except (OSError, ValueError):
            pass
    atomic_write(old, json.dumps(data, indent=2) + "\n")


def run(args) -> int:
    from repho_ros.cli.stopping import StopSignals
    from repho_ros.fileio import atomic_write, check_writable, exclusive_lock
    from repho_ros.train.collector import Collector, LocalPool, RayPool
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.corpus import build_corpus, clips_from_manifest, corpus_manifest
    from repho_ros.train.pretrain import Pretrainer, run_files
    from repho_ros.train.pretrain_config import load_pretrain_config

    if args.config and not Path(args.config).is_file():
        raise InputError(args.config, "config file not found", "--config")
    if args.workers < 0:
        raise InputError("--workers", f"must be >= 0, got {args.workers}")
    over: dict = {}
    if args.samples is not None:
        over.update(max_samples=args.samples, max_minutes=0.0)
    if args.minutes is not None:
        over.update(max_minutes=args.minutes, max_samples=0)
    if args.kinds:
        over["kinds"] = [k.strip() for k in args.kinds.split(",") if k.strip()]
    if args.seeds_per_kind is not None:
        over["seeds_per_kind"] = args.seeds_per_kind
    if args.checkpoint_minutes is not None:
        over["checkpoint_minutes"] = args.checkpoint_minutes
    cfg = load_pretrain_config(args.preset, args.config, over)
    refine_cfg, env_cfg = load_refine_config(cfg.refine_preset, overrides={"refine": {"init_policy": ""}})
    out = Path(args.out)
    check_writable(out, "--out", directory=True)
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    with exclusive_lock(out, "--out", folder=True):
        files = run_files(out)
        corpus_path = files["corpus"]
        if args.resume:
            if not files["checkpoint"].is_file() or not corpus_path.is_file():
                raise InputError(out, "no checkpoint and corpus to resume from", "--resume")
            clips = clips_from_manifest(json.loads(corpus_path.read_text()))
        else:
            clips = build_corpus(cfg.kinds, cfg.seeds_per_kind, cfg.first_seed, cfg.variants, args.corpus_dir)
        corpus = corpus_manifest(clips)
        atomic_write(corpus_path, json.dumps(corpus, indent=1) + "\n")
        owned = False
        if args.workers:
            from repho_ros.batch.runner import check_reachable, start_ray

            if args.address:
                check_reachable(args.address)
            owned = start_ray(args.address, args.workers)
            pool = RayPool(args.workers, 1, clips, refine_cfg, env_cfg, cfg.worlds_per_clip, cfg.env_cache_size, 1)
        else:
            pool = LocalPool(
                [Collector(clips, refine_cfg, env_cfg, cfg.worlds_per_clip, cfg.env_cache_size, cfg.physics_threads)]
            )
        try:
            code = _train(args, cfg, clips, corpus, pool, refine_cfg, env_cfg, files, log, StopSignals, Pretrainer)
        finally:
            pool.close()
            if owned:
                import ray

                ray.shutdown()
    return code


def _train(args, cfg, clips, corpus, pool, refine_cfg, env_cfg, files, log, stop_signals, pretrainer_cls) -> int:
    out = files["checkpoint"].parent
    trainer = pretrainer_cls(cfg, clips, pool, refine_cfg, env_cfg, seed=args.seed)
    if args.resume:
        trainer.load(out)
        log(f"resumed at round {trainer.round} ({trainer.samples} samples, {trainer.elapsed_s / 3600:.2f} h)")
    commit = code_commit()
    log(
        f"pretrain: {len(clips)} clips, {trainer.num_slots} per round x {cfg.worlds_per_clip} worlds x "
        f"{refine_cfg.num_steps_per_env} steps = {trainer.batch} samples per iteration, "
        f"{len(pool) if args.workers else 'in-process'} collector(s); writing {out}"
    )

    def checkpoint() -> None:
        trainer.save(out)
        trainer.write_curves(out)
        write_prior_json(files, trainer, commit, corpus, args.workers)

    session = time.monotonic()
    last_ckpt = time.monotonic()
    stopped = False
    with stop_signals() as stop:
        while not trainer.budget_spent(session):
            row = trainer.run_round(stop.event)
            if row is None:
                stopped = True
                break
            log(format_round(row, len(clips), eta_of(trainer, session, row["samples_per_s"])))
            if time.monotonic() - last_ckpt >= 60.0 * cfg.checkpoint_minutes:
                checkpoint()
                last_ckpt = time.monotonic()
            if stop.is_set():
                stopped = True
                break
        checkpoint()
        print(
            f"{'stopped by ' + stop.signal_name + ': ' if stopped else ''}wrote {files['checkpoint']} at round "
            f"{trainer.round} ({trainer.samples} samples, {trainer.elapsed_s / 3600:.2f} h); "
            f"--resume continues from there",
            file=sys.stderr if stopped else sys.stdout,
            flush=True,
        )
        return stop.exit_code if stopped else 0
