"""``repho eval``: the paper's metrics for one or more reconstructions against the ground truth.

``repho eval --gt GT --pred A [--pred B ...] [--json OUT.json] [--csv OUT.csv] [--config cfg.yaml]``

GT and each PRED are a sequence file (an MCAP bag included: ``--gt-namespace``, ``--namespace``) or a
directory of sequences; directory members are matched by name (file stem). Numbers are pooled over
sequences frame-weighted (see ``repho_ros.metrics.totals``).
Printed: Table 1 (each reconstruction on its own successful frames) and Table 2 (SR-B, SR-F and the
3D metrics on the intersection of all reconstructions' successful frames), as in the paper.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from repho_ros.config import load_config
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write
from repho_ros.metrics import MetricsConfig, MetricTotals, compute_frame_metrics, totals_from_frames
from repho_ros.metrics.report import TABLE1_KEYS, TABLE2_KEYS, csv_text, json_text, markdown_table

_SEQ_SUFFIXES = (".npz", ".pkl", ".pickle", ".mcap")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate reconstructions against ground truth (paper Tables 1-2)",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("--json", help="write {name: {metric: value|null}} (Table 1 frames + SR) here")
    p.add_argument("--csv", help="write both tables as CSV here")
    p.add_argument("--config", help="YAML file with MetricsConfig fields (thresholds, sample counts)")
    p.add_argument("--quiet", action="store_true", help="no per-sequence progress on stderr")
    from repho_ros.cli.inputs import add_input_arguments

    inputs = [
        (("--gt",), {"required": True, "help": "ground-truth sequence file or directory of sequences"}),
        (
            ("--pred",),
            {
                "required": True,
                "action": "append",
                "help": "reconstruction file or directory (repeat for several methods)",
            },
        ),
    ]
    # the object templates and world-frame options apply to the files of --gt and --pred alike
    group = add_input_arguments(p, inputs, namespace_help="the sequence namespace of an MCAP --pred")
    group.add_argument("--gt-namespace", default="/repho/ground_truth", help="the sequence namespace of an MCAP --gt")
    p.set_defaults(func=run)


def _load(path: Path, object_dir: str | None, namespace: str = "/repho/kinematic", world=None):
    """Read one sequence (any format, an MCAP bag's ``namespace`` included; ``world``: the world-frame override
    of camera-frame files)."""
    from repho_ros.cli.inputs import load_input

    return load_input(str(path), object_dir, namespace, world)


def _is_sequence(path: Path) -> bool:
    from repho_ros.formats import detect_format

    if path.is_file() and path.suffix == ".mcap":
        return True
    try:
        detect_format(path)
    except InputError:
        return False
    return True


def _members(path: Path) -> dict[str, Path] | None:
    """Sequences in a directory by name (file stem / folder name), or None when ``path`` is one sequence."""
    if not path.exists():
        raise InputError(path, "file or directory not found")
    if not path.is_dir() or _is_sequence(path):
        return None
    found: dict[str, Path] = {}
    for p in sorted(path.iterdir()):
        if (p.is_dir() or p.suffix.lower() in _SEQ_SUFFIXES) and _is_sequence(p):
            found.setdefault(p.stem if p.is_file() else p.name, p)
    if not found:
        raise InputError(path, "directory holds no readable sequences")
    return found


def _pairs(gt: Path, pred: Path) -> list[tuple[str, Path, Path]]:
    """(sequence name, GT path, pred path) for every GT sequence."""
    gt_members, pred_members = _members(gt), _members(pred)
    if gt_members is None:
        name = gt.stem if gt.is_file() else gt.name
        if pred_members is None:
            return [(name, gt, pred)]
        if name not in pred_members:
            raise InputError(pred, f"no reconstruction named {name!r} for the ground truth {gt}")
        return [(name, gt, pred_members[name])]
    if pred_members is None:
        if len(gt_members) != 1:
            raise InputError(pred, f"is one sequence but the ground truth {gt} holds {len(gt_members)}")
        ((name, g),) = gt_members.items()
        return [(name, g, pred)]
    missing = sorted(set(gt_members) - set(pred_members))
    if missing:
        raise InputError(
            pred,
            f"missing reconstructions for {len(missing)} ground-truth sequence(s): "
            f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}",
        )
    return [(n, gt_members[n], pred_members[n]) for n in gt_members]


def method_names(preds: list[Path]) -> list[str]:
    """A unique display name per reconstruction (file stem or directory name; '-2', '-3' on clashes)."""
    names: list[str] = []
    for p in preds:
        base = p.name if p.is_dir() else p.stem
        name, k = base, 1
        while name in names:
            k += 1
            name = f"{base}-{k}"
        names.append(name)
    return names


def run(args) -> int:
    from repho_ros.fileio import check_writable
    from repho_ros.formats.world_override import override_from_args

    for opt, out in (("--json", args.json), ("--csv", args.csv)):
        if out:
            check_writable(out, opt)
    cfg = load_config(MetricsConfig, args.config) if args.config else MetricsConfig()
    world = override_from_args(args)
    gt_path, preds = Path(args.gt), [Path(p) for p in args.pred]
    names = method_names(preds)
    pairings = [_pairs(gt_path, p) for p in preds]
    seq_names = [n for n, _, _ in pairings[0]]
    own = {n: MetricTotals() for n in names}
    inter = {n: MetricTotals() for n in names}
    for i, seq_name in enumerate(seq_names):
        gt_file = pairings[0][i][1]
        gt = _load(gt_file, args.object_dir, args.gt_namespace, world)
        frame_sets = []
        for name, pairing in zip(names, pairings):
            pred_file = pairing[i][2]
            pred = _load(pred_file, args.object_dir, args.namespace, world)
            frame_sets.append(compute_frame_metrics(gt, pred, cfg, str(gt_file), str(pred_file)))
            if not args.quiet:
                print(f"eval: [{i + 1}/{len(seq_names)}] {seq_name}: {name}", file=sys.stderr)
        common = np.logical_and.reduce([fm.alignable for fm in frame_sets])
        for name, fm in zip(names, frame_sets):
            own[name] = own[name] + totals_from_frames(fm, None, cfg)
            inter[name] = inter[name] + totals_from_frames(fm, common, cfg)
    table1 = [(n, own[n].result()) for n in names]
    table2 = [(n, inter[n].result()) for n in names]
    frames1 = ", ".join(f"{n}: {own[n].evaluated_frames}" for n in names)
    print(
        f"## Table 1: each reconstruction on its own successful frames ({len(seq_names)} sequences; frames {frames1})\n"
    )
    print(markdown_table(table1, TABLE1_KEYS))
    print(
        f"\n## Table 2: success rates; 3D metrics on the intersection of successful frames "
        f"({inter[names[0]].evaluated_frames} frames)\n"
    )
    print(markdown_table(table2, TABLE2_KEYS))
    if args.json:
        atomic_write(args.json, json_text(dict(table1)))
    if args.csv:
        info = {n: {"sequences": own[n].sequences, "evaluated_frames": own[n].evaluated_frames} for n in names}
        info2 = {n: {"sequences": inter[n].sequences, "evaluated_frames": inter[n].evaluated_frames} for n in names}
        atomic_write(
            args.csv,
            csv_text({"table1": [(n, v, info[n]) for n, v in table1], "table2": [(n, v, info2[n]) for n, v in table2]}),
        )
    return 0
