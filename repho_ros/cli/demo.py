"""``repho demo``: the main job. Replays the bundled noisy lift-and-place bag through the whole graph
(publisher, tracker(s) and buffer node running the method of ``config/graph.yaml``, recorder), records
the refined result to ``OUT_DIR/refined.mcap``, prints the before/after metric table and renders
``OUT_DIR/before_after.mp4`` (input and refined motion side by side). With the default budget it
takes under 12 minutes on 2 cores: ~30 s start-up, the training budget (live results included), the
final rollout, the metrics and ~30 s of rendering."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

#: Training budget of the demo [min]: with start-up, final rollout, metrics and video it stays within 12 min.
DEMO_MINUTES = 9.0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole graph on the bundled sample bag",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out-dir", default="out/demo", help="where the recorded bag and the video go")
    p.add_argument("--minutes", type=float, default=DEMO_MINUTES, help="training budget of each tracker")
    p.add_argument("--source", default=None, help="another bag or sequence file instead of bags/lift_box.mcap")
    p.add_argument("--method", default=None, help="Table 3 row or preset instead of config/graph.yaml's")
    p.add_argument(
        "--live",
        action="store_true",
        help="replay in real time; the forward tracker publishes each frame simulated at once on /repho/live "
        "(recorded too), then trains as usual",
    )
    p.add_argument("--no-video", action="store_true", help="skip before_after.mp4")
    p.set_defaults(func=run)


def run(args) -> int:
    from repho_ros.errors import RephoError
    from repho_ros.fileio import check_writable
    from repho_ros.nodes.graph_runner import main as graph_main

    t0 = time.monotonic()
    out_dir = check_writable(Path(args.out_dir), "--out-dir", directory=True)
    bag = out_dir / "refined.mcap"
    argv = ["--output", str(bag), "--max-seconds", str(60.0 * args.minutes)]
    if args.source:
        argv += ["--source", args.source]
    if args.method:
        argv += ["--method", args.method]
    if args.live:
        argv.append("--live")
    code = graph_main(argv)
    if code != 0 or args.no_video:
        return code
    from repho_ros.nodes.kinematics_publisher import default_source
    from repho_ros.render.video import render_video

    video = out_dir / "before_after.mp4"
    try:
        render_video(str(args.source or default_source()), str(video), str(bag))
    except RephoError as exc:  # the bag and the table are there; the video is extra
        print(f"repho demo: error: video not written: {exc}", file=sys.stderr)
        return 0
    print(f"[repho demo] {bag} and {video} written in {time.monotonic() - t0:.0f} s", flush=True)
    return 0
