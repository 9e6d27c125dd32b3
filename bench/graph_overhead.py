"""Overhead of the ROS graph over the same refinement through ``repho refine``.

    .venv/bin/python bench/graph_overhead.py [--source BAG_OR_FILE] [--preset test] [--samples 4096]
                                              [--mode dual|forward]

Runs ``repho refine`` (one process, both directions) and ``repho_graph`` (publisher, forward and
backward tracker processes, buffer node, recorder) on the same sequence with the same total sample
budget (both with repho_graph's thread settings unless ``--user-env``), and prints both wall times (process start to
exit) and the graph's overhead
``wall_graph / wall_refine - 1`` (target < 5 %). ``--mode forward`` compares the forward-only run
(``repho refine --ablation adaptive_updates`` vs ``repho_graph --no-backward``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = 0.05


def timed(cmd: list[str], cwd: str, env: dict, log: Path) -> float:
    t0 = time.perf_counter()
    with open(log, "w") as f:
        code = subprocess.run(cmd, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    if code != 0:
        print(log.read_text()[-3000:])
        raise SystemExit(f"{cmd[:3]} exited with {code}")
    return wall


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--source", default=None, help="bag or sequence file (default: the bundled sample bag)")
    p.add_argument("--preset", default="test")
    p.add_argument("--samples", type=int, default=4096, help="total sample budget (split over the directions)")
    p.add_argument("--mode", choices=("dual", "forward"), default="dual")
    p.add_argument(
        "--user-env",
        action="store_true",
        help="run repho refine with the caller's thread settings "
        "instead of repho_graph's (OMP/BLAS 1 thread, passive wait)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="alternate the two runs this often; the fastest of each counts (robust to other jobs on a shared machine)",
    )
    args = p.parse_args()
    sys.path.insert(0, str(ROOT))
    from repho_ros.nodes.graph_runner import THREAD_ENV

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if not args.user_env:
        for key, val in THREAD_ENV.items():  # the thread settings repho_graph gives its nodes, for both runs
            env.setdefault(key, val)
    env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "SHM")
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", "96")
    from repho_ros.nodes.kinematics_publisher import default_source, load_source

    source = Path(args.source) if args.source else default_source()
    with tempfile.TemporaryDirectory() as tmp:
        from repho_ros.data.io_repho import save_sequence

        seq_file = save_sequence(load_source(source), Path(tmp) / "input.npz")
        bin_dir = Path(sys.executable).parent
        refine = [
            str(bin_dir / "repho"),
            "refine",
            str(seq_file),
            "--out",
            str(Path(tmp) / "refined.npz"),
            "--preset",
            args.preset,
            "--samples",
            str(args.samples),
            "--quiet",
        ]
        graph = [
            str(bin_dir / "repho_graph"),
            "--source",
            str(seq_file),
            "--output",
            str(Path(tmp) / "graph.mcap"),
            "--preset",
            args.preset,
            "--no-metrics",
            "--max-seconds",
            "0",
        ]
        if args.mode == "forward":
            refine += ["--ablation", "adaptive_updates"]
            graph += ["--no-backward", "--max-samples", str(args.samples)]
        else:
            refine += ["--ablation", "full"]  # the graph runs the full method (the cpu preset is forward-only)
            graph += ["--max-samples", str(args.samples // 2)]
        walls_refine, walls_graph = [], []
        for _ in range(max(1, args.repeat)):
            walls_refine.append(timed(refine, tmp, env, Path(tmp) / "refine.log"))
            walls_graph.append(timed(graph, tmp, env, Path(tmp) / "graph.log"))
    wall_refine, wall_graph = min(walls_refine), min(walls_graph)
    overhead = wall_graph / wall_refine - 1.0
    if len(walls_refine) > 1:
        print(
            "runs [s]: refine "
            + ", ".join(f"{w:.1f}" for w in walls_refine)
            + " | graph "
            + ", ".join(f"{w:.1f}" for w in walls_graph)
        )
    print(f"sequence {source.name}, preset {args.preset}, {args.samples} samples, mode {args.mode}")
    print(
        f"repho refine {wall_refine:7.1f} s | repho_graph {wall_graph:7.1f} s | overhead {100 * overhead:+.1f} % "
        f"(target < {100 * TARGET:.0f} %)"
    )
    print("PASS" if overhead < TARGET else "ABOVE TARGET")
    return 0 if overhead < TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
