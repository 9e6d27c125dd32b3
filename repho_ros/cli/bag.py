"""``repho bag info|export|import|make-samples``: MCAP bags <-> sequence files (no ROS needed).

- ``info BAG``: topics, types, message counts, the sequences in it (an incomplete sequence is
  described with what it lacks; a crashed recording's ``.part`` is read up to its last complete chunk).
- ``export BAG --out SEQ.npz [--namespace NS]``: rebuild one sequence (default: the refined one if
  present, else the kinematic one) and write it in the project format.
- ``recover FILE.part [--out BAG.mcap]``: a crashed recording -> a finished, indexed bag of everything
  up to the last complete chunk.
- ``import SEQ --out BAG.mcap [--namespace NS] [--gt GT]``: write a sequence (any supported input, with
  the input options of ``repho refine``) as a bag of reconstructions the publisher can replay,
  optionally with the ground truth under ``/repho/ground_truth``.
- ``make-samples --out DIR``: the bundled sample bags: synthetic noisy reconstructions (+ ground
  truth) of a few interaction kinds, seeded, each < 2 MB.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from repho_ros.errors import InputError

NS_PREFERENCE = ("/repho/refined", "/repho/kinematic")
#: (file stem, synth kind, seed, seconds or None for the whole clip) of the bundled samples; the
#: first is the publisher's default.
SAMPLES = (("lift_box", "lift_box", 0, None), ("push_box", "push_box", 1, None), ("sit_stool", "sit_stool", 2, None))
MAX_SAMPLE_BYTES = 2 * 1024 * 1024


def add_parser(sub) -> None:
    p = sub.add_parser("bag", help="inspect MCAP bags, convert between bags and sequence files")
    cmds = p.add_subparsers(dest="bag_command", required=True)
    info = cmds.add_parser("info", help="topics, types, counts and sequences of a bag")
    info.add_argument("bag")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    exp = cmds.add_parser("export", help="bag -> sequence file (.npz, project format)")
    exp.add_argument("bag")
    exp.add_argument("--out", required=True)
    exp.add_argument("--namespace", default=None, help="sequence namespace (default: refined, else kinematic)")
    imp = cmds.add_parser("import", help="sequence file -> bag of reconstructions")
    from repho_ros.cli.inputs import add_input_arguments

    group = add_input_arguments(
        imp, namespace_help="the namespace the sequence is written under (and read from an MCAP input)"
    )
    group.add_argument("--gt", default=None, help="ground-truth sequence to add under /repho/ground_truth")
    imp.add_argument("--out", required=True, help="output .mcap")
    imp.add_argument("--start-stamp-s", type=float, default=0.0, help="stamp of the first frame [s]")
    imp.add_argument("--markers", action="store_true", help="also store the MarkerArray per frame (larger)")
    rec = cmds.add_parser("recover", help="crashed recording (.part) -> finished bag up to the last complete chunk")
    rec.add_argument("part", help="the unfinished recording (OUTPUT.mcap.part)")
    rec.add_argument("--out", default=None, help="finished bag (default: the name without .part)")
    rec.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    mk = cmds.add_parser("make-samples", help="write the bundled synthetic sample bags")
    mk.add_argument("--out", default="bags")
    mk.add_argument("--only", nargs="*", default=None, help="sample names to write (default all)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return {
        "info": cmd_info,
        "export": cmd_export,
        "import": cmd_import,
        "recover": cmd_recover,
        "make-samples": cmd_make_samples,
    }[args.bag_command](args)


def describe_sequences(path: str) -> dict:
    """``{namespace: summary}`` of every sequence in a bag; an incomplete one says what it lacks."""
    from msg_adapters.bagfile import assemble

    out = {}
    for ns, asm in assemble(path).items():
        if asm.info is None:
            continue
        info = asm.info
        entry = {
            "name": info["name"],
            "frames": int(info["num_frames"]),
            "fps": float(info["fps"]),
            "object": info["obj_name"],
            "complete": asm.complete,
            "frames_received": asm.num_frames_received,
        }
        if asm.complete:
            try:
                entry["valid_frames"] = int(asm.to_sequence().valid.sum())
            except InputError as exc:  # all messages there, but the data is bad: say so, describe the rest
                entry["complete"], entry["missing"], entry["invalid"] = False, {}, exc.problem
        else:
            entry["missing"] = {k: (len(v) if isinstance(v, list) else "all") for k, v in asm.missing().items()}
        out[ns] = entry
    return out


def cmd_info(args) -> int:
    from msg_adapters.bagfile import bag_info

    info = bag_info(args.bag)
    info["sequence_summary"] = describe_sequences(args.bag) if info["sequences"] else {}
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    dur = 0.0 if info["start_ns"] is None else (info["end_ns"] - info["start_ns"]) / 1e9
    state = (
        ""
        if info["complete"]
        else " (unfinished recording: read up to its last complete chunk; 'repho bag recover' writes a finished copy)"
    )
    print(f"{info['path']}: {info['messages']} messages, {dur:.2f} s{state}")
    width = max([len(t) for t in info["topics"]] + [5])
    for t, v in info["topics"].items():
        print(f"  {t:<{width}}  {v['type']:<40} {v['count']:6d}")
    for ns, s in info["sequence_summary"].items():
        head = f"  sequence {ns}: {s['name']}, {s['frames']} frames at {s['fps']:g} fps, object {s['object']}"
        if s["complete"]:
            print(f"{head}, {s['valid_frames']} valid")
        elif s.get("invalid"):
            print(f"{head}, invalid: {s['invalid']}")
        else:
            lacks = ", ".join(f"{k} {v}" if v == "all" else f"{v} {k}" for k, v in s["missing"].items())
            print(f"{head}, incomplete: {s['frames_received']} of {s['frames']} frames received (missing: {lacks})")
    return 0


def pick_namespace(available: list[str], wanted: str | None, source: str) -> str:
    """The namespace to export: ``wanted`` or the first of refined / kinematic that is present."""
    from repho_ros.cli.inputs import choose_namespace

    return choose_namespace(available, wanted, NS_PREFERENCE, source)


def cmd_export(args) -> int:
    from msg_adapters.bagfile import bag_info, read_bag_sequence
    from repho_ros.data.io_repho import save_sequence
    from repho_ros.fileio import check_writable

    check_writable(args.out, "--out")
    ns = pick_namespace(bag_info(args.bag)["sequences"], args.namespace, args.bag)
    seq = read_bag_sequence(args.bag, ns)
    out = save_sequence(seq, args.out)
    print(f"wrote {out}: {seq.name} ({ns}), {seq.num_frames} frames")
    return 0


def cmd_import(args) -> int:
    from msg_adapters.bagfile import write_sequence_bag
    from repho_ros.cli.inputs import GROUND_TRUTH, InputOptions
    from repho_ros.fileio import check_writable

    check_writable(args.out, "--out")
    inputs = InputOptions.from_args(args)
    seqs = {args.namespace: inputs.load(args.input)}
    if args.gt:
        seqs[GROUND_TRUTH] = inputs.load(args.gt, GROUND_TRUTH)
    out = write_sequence_bag(args.out, seqs, int(round(args.start_stamp_s * 1e9)), with_markers=args.markers)
    print(
        f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): " + ", ".join(f"{ns} {s.name}" for ns, s in seqs.items())
    )
    return 0


def cmd_recover(args) -> int:
    from msg_adapters.bag_recovery import recover_bag

    r = recover_bag(args.part, args.out, args.overwrite)
    cut = (
        f"; the last {r['total_bytes'] - r['read_bytes']} bytes (an unfinished chunk) were lost"
        if r["read_bytes"] < r["total_bytes"]
        else ""
    )
    print(f"wrote {r['output']}: {r['messages']} messages on {len(r['topics'])} topics from {args.part}{cut}")
    return 0


def make_sample(kind: str, seed: int, seconds: float | None = None):
    """``(gt, noisy)`` synthetic sequences of ``kind`` (seeded)."""
    import numpy as np

    from repho_ros.synth import NoiseConfig, apply_noise, generate

    gt = generate(kind, seed)
    if seconds is not None and int(round(seconds * gt.fps)) < gt.num_frames:
        gt = gt.slice(0, int(round(seconds * gt.fps)))
    noisy = apply_noise(gt, NoiseConfig(), np.random.default_rng(seed))
    return gt, noisy


def cmd_make_samples(args) -> int:
    from msg_adapters.bagfile import write_sequence_bag
    from repho_ros.fileio import check_writable

    out_dir = check_writable(Path(args.out), "--out", directory=True)
    for stem, kind, seed, seconds in SAMPLES:
        if args.only and stem not in args.only:
            continue
        gt, noisy = make_sample(kind, seed, seconds)
        path = write_sequence_bag(out_dir / f"{stem}.mcap", {"/repho/kinematic": noisy, "/repho/ground_truth": gt}, 0)
        size = path.stat().st_size
        if size > MAX_SAMPLE_BYTES:
            raise InputError(path, f"sample bag is {size / 1e6:.1f} MB, over the 2 MB limit")
        print(f"wrote {path} ({size / 1024:.0f} KiB): {kind} seed {seed}, {noisy.num_frames} frames")
    return 0
