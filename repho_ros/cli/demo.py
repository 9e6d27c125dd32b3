"""``repho demo``: the main job. Replays the bundled noisy lift-and-place bag through the whole graph
(publisher, forward + backward trackers, buffer, recorder), records the refined result to MCAP and
prints the before/after metric table. About 12 minutes on 2 cores with the default budget."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="run the whole graph on the bundled sample bag",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--out-dir", default="out/demo", help="where the recorded bag goes")
    p.add_argument("--minutes", type=float, default=10.0, help="training budget of each tracker")
    p.add_argument("--source", default=None, help="another bag or sequence file (default: bags/lift_box.mcap)")
    p.set_defaults(func=run)


def run(args) -> int:
    from repho_ros.nodes.graph_runner import main as graph_main

    from repho_ros.fileio import check_writable

    out_dir = check_writable(Path(args.out_dir), "--out-dir", directory=True)
    argv = ["--output", str(out_dir / "refined.mcap"), "--preset", "cpu", "--max-seconds", str(60.0 * args.minutes)]
    if args.source:
        argv += ["--source", args.source]
    return graph_main(argv)
