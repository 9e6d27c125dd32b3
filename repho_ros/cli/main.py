"""The ``repho`` command line: one subcommand per module under ``repho_ros.cli``.

Each subcommand module defines ``add_parser(subparsers)`` (registering its parser with
``set_defaults(func=run)``) and ``run(args) -> int``. Bad input ends with exit code 2 and one line
on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Before numpy/torch load: BLAS single-threaded and OpenMP workers that sleep instead of spinning,
# so they do not starve the MuJoCo physics threads (the trainer sets torch's own thread counts).
for _var, _val in (("OPENBLAS_NUM_THREADS", "1"), ("MKL_NUM_THREADS", "1"), ("OMP_WAIT_POLICY", "PASSIVE")):
    os.environ.setdefault(_var, _val)

from repho_ros.errors import RephoError  # noqa: E402 - after the thread settings above, on purpose

#: Subcommand modules, in the order ``repho --help`` lists them.
SUBCOMMANDS = ("synth", "eval", "refine", "batch", "pretrain", "bag", "demo", "render")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="repho", description="RePHO: physically plausible HOI from noisy reconstructions."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"repho_ros.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"repho_ros.cli.{name}":
                continue  # subcommand not built yet
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RephoError as exc:
        print(f"repho {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"repho {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
