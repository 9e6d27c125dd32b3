"""Find the sequences of a batch: every input file or folder becomes one or more named units of work.

Supported inputs (any mix, files or folders searched recursively):

* project sequence files (``.npz``, ``repho-hoi-1``), named by their stored sequence name;
* VisTracker output (``recon_*/<seq>_k1.pkl``, ``_k0`` for InterCap), named ``<seq>``;
* BEHAVE / InterCap sequence folders (``smpl_fit_all.npz`` + ``object_fit_all.npz``), named by the
  folder; in a BEHAVE-layout root (``sequences/<seq>/`` + ``objects/``) the templates come from the
  nearest ``objects/`` folder above the sequence;
* MCAP bags (rosbag2 layout), read with ``msg_adapters.bagfile`` (no ROS needed): the
  ``/repho/kinematic`` sequence, else the bag's only sequence.

A file that cannot be read still becomes a unit (named by its file stem), so that the batch marks it
failed with its error line and goes on with the others. Folders named ``objects``, hidden folders,
run folders (``*.run``) and batch output folders (holding ``batch.json``) are not searched.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from repho_ros.errors import InputError

#: File suffixes searched in folders.
SEQUENCE_SUFFIXES = (".npz", ".pkl", ".pickle", ".joblib", ".mcap")
#: The namespace a bag's input sequence is read from when present; these are never the input.
BAG_INPUT_NAMESPACE = "/repho/kinematic"
BAG_OTHER_NAMESPACES = ("/repho/ground_truth", "/repho/refined")
BAG_GT_NAMESPACE = "/repho/ground_truth"
#: Suffix of the synthetic noisy copies' names (``repho synth``): ``<gt name>_noisy``.
NOISY_SUFFIX = "_noisy"


@dataclass(frozen=True)
class SequenceInput:
    """One unit of work.

    Attributes:
        name: the sequence name (output folder ``DIR/<name>/``).
        path: the file or folder it is read from.
        kind: ``repho``, ``vistracker``, ``behave``, ``mcap`` or ``other`` (unreadable / unknown).
        object_dir: object template folder for the real formats (None: the loader's default).
        namespace: for bags, the sequence namespace to read.
    """

    name: str
    path: str
    kind: str
    object_dir: str | None = None
    namespace: str | None = None


def _npz_name(path: Path) -> tuple[str, str]:
    """(name, kind) of an .npz: the stored name of a project file, else its stem and ``other``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" in z.files and "name" in z.files:
                return str(z["name"]), "repho"
    except Exception:  # unreadable: the load reports it
        pass
    return path.stem, "other"


def _bag_namespace(namespaces: list[str]) -> str | None:
    if BAG_INPUT_NAMESPACE in namespaces:
        return BAG_INPUT_NAMESPACE
    rest = [ns for ns in namespaces if ns not in BAG_OTHER_NAMESPACES]
    return rest[0] if len(rest) == 1 else None


def _bag_names(path: Path) -> dict[str, str]:
    """``{namespace: sequence name}`` from the bag's ``sequence_info`` messages ({} if unreadable)."""
    import json

    from msg_adapters import schemas
    from msg_adapters.bagfile import read_messages
    from msg_adapters.topics import split_topic

    names: dict[str, str] = {}
    try:
        for msg in read_messages(path):
            split = split_topic(msg.topic)
            if split is not None and split[1] == "sequence_info" and split[0] not in names:
                info = json.loads(schemas.decode(msg.type, msg.data, msg.topic).data)
                names[split[0]] = str(info.get("name") or path.stem)
    except (InputError, ValueError, AttributeError):
        return {}
    return names


def describe_file(path: Path, object_dir: str | None = None, namespace: str | None = None) -> SequenceInput:
    """The unit a single file stands for (BEHAVE parameter files stand for their folder); a bag's sequence is
    ``namespace``, else its input sequence."""
    from repho_ros.formats.behave import OBJECT_FILE, SMPL_FILE
    from repho_ros.formats.vistracker import sequence_name_of

    suffix = path.suffix.lower()
    if path.name in (SMPL_FILE, OBJECT_FILE):
        return SequenceInput(path.parent.name, str(path.parent), "behave", object_dir)
    if suffix == ".npz":
        name, kind = _npz_name(path)
        return SequenceInput(name, str(path), kind, object_dir)
    if suffix in (".pkl", ".pickle", ".joblib"):
        return SequenceInput(sequence_name_of(path)[0], str(path), "vistracker", object_dir)
    if suffix == ".mcap":
        names = _bag_names(path)
        ns = namespace or _bag_namespace(sorted(names))
        return SequenceInput(names.get(ns, path.stem), str(path), "mcap", object_dir, ns)
    return SequenceInput(path.stem, str(path), "other", object_dir)


def _walk(root: Path, object_dir: str | None, out: list[SequenceInput], namespace: str | None = None) -> None:
    from repho_ros.formats.behave import is_behave_dir

    if is_behave_dir(root):
        out.append(SequenceInput(root.name, str(root), "behave", object_dir))
        return
    if (root / "objects").is_dir():
        object_dir = str(root / "objects")
    for child in sorted(root.iterdir()):
        if child.name.startswith("."):
            continue
        if child.is_dir():
            if child.name == "objects" or child.name.endswith(".run") or (child / "batch.json").exists():
                continue
            _walk(child, object_dir, out, namespace)
        elif child.suffix.lower() in SEQUENCE_SUFFIXES:
            out.append(describe_file(child, object_dir, namespace))


def discover(
    inputs: list[str | os.PathLike], object_dir: str | None = None, namespace: str | None = None
) -> list[SequenceInput]:
    """The units of work of ``inputs`` (files and folders, any mix), in input order; ``object_dir`` (if
    given) holds the templates of every unit, ``namespace`` (if given) is the sequence read from bags.

    Raises:
        InputError: an input that does not exist; two units with the same name (their output
            folders would clash); no sequence at all.
    """
    found: list[SequenceInput] = []
    for item in inputs:
        p = Path(item)
        if not p.exists():
            raise InputError(p, "no such file or folder")
        if p.is_dir():
            before = len(found)
            _walk(p, None, found, namespace)
            if len(found) == before:
                raise InputError(
                    p,
                    f"folder holds no sequences (searched for {', '.join(SEQUENCE_SUFFIXES)} "
                    "files and BEHAVE sequence folders)",
                )
        else:
            found.append(describe_file(p, None, namespace))
    if object_dir:
        found = [replace(u, object_dir=str(object_dir)) for u in found]
    seen: dict[str, SequenceInput] = {}
    for unit in found:
        if unit.name in seen and Path(seen[unit.name].path).resolve() != Path(unit.path).resolve():
            raise InputError(
                unit.path,
                f"sequence name {unit.name!r} is also the name of {seen[unit.name].path}; "
                "every sequence of a batch needs its own name",
            )
        seen.setdefault(unit.name, unit)
    return list(seen.values())


def load_unit(unit: SequenceInput, world_override=None):
    """Read one unit's sequence (world frame); raises InputError naming the file and the problem.

    ``world_override`` (:class:`repho_ros.formats.world_override.WorldOverride`) replaces the estimated world
    frame of camera-frame inputs."""
    from repho_ros.cli.inputs import load_input

    if unit.kind == "mcap" and unit.namespace is None:
        from msg_adapters.bagfile import read_sequences

        names = _bag_names(Path(unit.path))
        if not names:
            read_sequences(unit.path)  # raises the reader's own error line
        raise InputError(
            unit.path,
            f"no input sequence: namespaces {sorted(names)} (expected {BAG_INPUT_NAMESPACE} or exactly one other)",
        )
    return load_input(unit.path, unit.object_dir, unit.namespace, world_override)


def ground_truth_index(root: str | os.PathLike, object_dir: str | None = None) -> dict[str, SequenceInput]:
    """Ground-truth sequences under ``root`` (a file or folder, found as :func:`discover` finds inputs)
    by name; a bag contributes its ``/repho/ground_truth`` sequence; ``object_dir`` (if given) holds the
    templates of every one."""
    p = Path(root)
    if not p.exists():
        raise InputError(p, "no such file or folder", "--gt")
    units: list[SequenceInput] = []
    if p.is_dir():
        _walk(p, None, units)
    else:
        units.append(describe_file(p))
    index: dict[str, SequenceInput] = {}
    for u in units:
        if u.kind == "mcap":
            names = _bag_names(Path(u.path))
            if BAG_GT_NAMESPACE not in names:
                continue
            u = SequenceInput(names[BAG_GT_NAMESPACE], u.path, "mcap", u.object_dir, BAG_GT_NAMESPACE)
        index.setdefault(u.name, replace(u, object_dir=str(object_dir)) if object_dir else u)
    return index


def match_ground_truth(name: str, index: dict[str, SequenceInput]) -> SequenceInput | None:
    """The ground truth of sequence ``name``: ``name`` without the synthetic ``_noisy`` suffix if the
    index has it, else ``name`` itself; None if neither."""
    if name.endswith(NOISY_SUFFIX) and name[: -len(NOISY_SUFFIX)] in index:
        return index[name[: -len(NOISY_SUFFIX)]]
    return index.get(name)
