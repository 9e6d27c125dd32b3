"""``repho render INPUT [--refined REFINED] --out FILE.mp4|.gif``: the input and the refined motion side by
side (MuJoCo offscreen renderer; contacts coloured, frame counter and validity mask shown).

INPUT is anything ``repho refine`` reads, with the same input options; a camera-frame INPUT is drawn in the
world frame the REFINED file was refined in (the one it records), so the two panels match."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    from repho_ros.cli.inputs import add_input_arguments

    p = sub.add_parser(
        "render",
        help="video of a sequence and its refinement side by side",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_input_arguments(
        p,
        namespace=None,
        namespace_help="the sequence namespace of an MCAP INPUT (unset: /repho/kinematic, else /repho/refined, "
        "else the bag's only one)",
    )
    p.add_argument("--refined", help="refined sequence (file or bag) shown beside the input")
    p.add_argument("--out", required=True, help="the video (.mp4 or .gif)")
    p.add_argument(
        "--refined-namespace",
        help="namespace in a bag REFINED (unset: /repho/refined, else /repho/kinematic, else the bag's only one)",
    )
    p.add_argument("--width", type=int, default=480, help="width of one panel [px]")
    p.add_argument("--height", type=int, default=352, help="height [px]")
    p.add_argument("--max-frames", type=int, default=0, help="render only the first N frames (0 = all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from repho_ros.cli.inputs import InputOptions
    from repho_ros.render.video import render_video

    out = render_video(
        args.input,
        args.out,
        args.refined,
        args.width,
        args.height,
        args.max_frames,
        inputs=InputOptions.from_args(args),
        refined_namespace=args.refined_namespace,
    )
    print(f"wrote {out}")
    return 0
