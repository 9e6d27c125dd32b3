"""``repho render INPUT [--refined REFINED] --out FILE.mp4|.gif``: the input and the refined motion side by
side (MuJoCo offscreen renderer; contacts coloured, frame counter and validity mask shown)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser(
        "render",
        help="video of a sequence and its refinement side by side",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("input", help="input sequence (file of any supported format, or MCAP bag)")
    p.add_argument("--refined", help="refined sequence (file or bag) shown beside the input")
    p.add_argument("--out", required=True, help="the video (.mp4 or .gif)")
    p.add_argument("--input-namespace", help="namespace in a bag INPUT (default /repho/kinematic, else the first)")
    p.add_argument("--refined-namespace", help="namespace in a bag REFINED (default /repho/refined, else the first)")
    p.add_argument("--width", type=int, default=480, help="width of one panel [px]")
    p.add_argument("--height", type=int, default=352, help="height [px]")
    p.add_argument("--max-frames", type=int, default=0, help="render only the first N frames (0 = all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from repho_ros.render.video import render_video

    out = render_video(
        args.input,
        args.out,
        args.refined,
        args.width,
        args.height,
        args.max_frames,
        args.input_namespace,
        args.refined_namespace,
    )
    print(f"wrote {out}")
    return 0
