"""``repho batch INPUT... --out DIR``: refine every sequence of a data set, one Ray task per sequence.

Inputs are sequence files and folders in any mix (project .npz, VisTracker ``recon_*/<seq>_k1.pkl``,
BEHAVE / InterCap sequence folders or a BEHAVE-layout root, MCAP bags). ``DIR/<seq>/`` gets the
refined ``refined.npz``, the run folder ``run/`` (checkpoints, curves) and ``log.txt``;
``DIR/batch.json`` records every sequence's state; ``DIR/summary.md`` / ``summary.json`` the results
(with ``--gt``, the paper's Tables 1 and 2 over the set). Running the same command again skips the
finished sequences and resumes the interrupted ones. Exit code 1 if any sequence failed. SIGINT /
SIGTERM: the running sequences finish their current iteration and write their best output so far,
the manifest marks them interrupted, exit code 130 / 143.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    p = sub.add_parser(
        "batch",
        help="refine a whole data set on Ray (local, or a cluster by --address)",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--preset", default="cpu", help="preset in config/refine.yaml (cpu, test)")
    p.add_argument("--config", default=None, help="another refine.yaml")
    p.add_argument("--ablation", default="preset", help="Table 3 row (see repho refine --help)")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument("--minutes", type=float, default=None, help="wall-clock budget per sequence")
    budget.add_argument("--samples", type=int, default=None, help="sample budget per sequence")
    p.add_argument("--seed", type=int, default=0, help="training seed of every sequence")
    p.add_argument(
        "--init-policy",
        default=None,
        help="checkpoint every sequence's training starts from; default: the preset's refine.init_policy "
        "(cpu: the shipped prior); 'none' = from scratch",
    )
    p.add_argument(
        "--gt",
        default=None,
        metavar="GT_ROOT",
        help="ground-truth file or folder, matched by sequence name (a synthetic '<name>_noisy' "
        "input matches '<name>'): Tables 1 and 2 of input and refined over the set",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="sequences at once (unset: CPUs // --cpus-per-sequence, of this machine or the cluster)",
    )
    p.add_argument("--cpus-per-sequence", type=int, default=1, help="CPUs each sequence reserves and uses")
    p.add_argument("--address", default=None, help="join this Ray cluster (host:port) instead of starting Ray here")
    p.add_argument("--retries", type=int, default=2, help="attempts after a worker process dies")
    from repho_ros.cli.refine_windows import add_window_choice

    add_window_choice(p)
    from repho_ros.cli.inputs import add_input_arguments

    inputs = [
        (("inputs",), {"nargs": "+", "metavar": "INPUT", "help": "sequence files or folders (searched recursively)"})
    ]
    add_input_arguments(
        p,
        inputs,
        namespace=None,
        namespace_help="the sequence namespace of MCAP inputs (unset: /repho/kinematic, else a bag's only other one)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from repho_ros.batch import BatchOptions, RefineSettings, run_batch
    from repho_ros.errors import InputError

    for name in ("workers", "cpus_per_sequence", "retries", "samples"):
        value = getattr(args, name)
        if value is not None and value < (0 if name == "retries" else 1):
            raise InputError(
                f"--{name.replace('_', '-')}", f"must be {'>= 0' if name == 'retries' else '>= 1'}, got {value}"
            )
    if args.minutes is not None and not args.minutes > 0:
        raise InputError("--minutes", f"must be > 0, got {args.minutes}")
    settings = RefineSettings(
        args.preset, args.config, args.ablation, args.minutes, args.samples, args.seed, args.init_policy
    )
    from repho_ros.cli.inputs import InputOptions

    opts = BatchOptions(
        Path(args.out),
        settings,
        args.gt,
        args.workers,
        args.cpus_per_sequence,
        args.address,
        args.retries,
        inputs=InputOptions.from_args(args),
        windows={"window_s": args.window_s, "no_windows": args.no_windows}
        if args.window_s or args.no_windows
        else None,
    )
    try:
        return run_batch(args.inputs, opts)
    except KeyboardInterrupt:  # a second Ctrl-C: stop at once
        print(
            f"repho batch: interrupted; run the same command again to resume ({Path(args.out) / 'batch.json'})",
            file=sys.stderr,
        )
        return 130
