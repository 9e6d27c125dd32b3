"""``load_any``: one entry point for every supported sequence file or folder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.io_repho import FORMAT_TAG, load_sequence
from repho_ros.data.sequence import WORLD_CONVENTION, HOISequence
from repho_ros.errors import InputError
from repho_ros.formats.behave import OBJECT_FILE, SMPL_FILE, is_behave_dir, load_npz, read_behave
from repho_ros.formats.checks import warn
from repho_ros.formats.transform import transform_sequence
from repho_ros.formats.vistracker import read_vistracker
from repho_ros.formats.world_frame import WorldFrameConfig, estimate_world_frame
from repho_ros.formats.world_override import WorldOverride

_PICKLE_SUFFIXES = (".pkl", ".pickle", ".joblib")


def detect_format(path: str | os.PathLike) -> str:
    """``repho`` (project .npz), ``vistracker`` (.pkl), ``behave`` or ``intercap`` (sequence folder).

    A BEHAVE parameter file (``smpl_fit_all.npz`` / ``object_fit_all.npz``) stands for its folder.
    Raises InputError for anything else.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(p, "no such file or folder")
    if p.is_file() and p.name in (SMPL_FILE, OBJECT_FILE):
        p = p.parent
    if p.is_dir():
        if is_behave_dir(p):
            return "intercap" if p.name.lower().startswith("icap") else "behave"
        missing = [f for f in (SMPL_FILE, OBJECT_FILE) if not (p / f).is_file()]
        if len(missing) == 1:
            raise InputError(p, f"BEHAVE-style sequence folder without {missing[0]}")
        raise InputError(p, f"not a sequence folder: expected {SMPL_FILE} and {OBJECT_FILE} inside")
    suffix = p.suffix.lower()
    if suffix in _PICKLE_SUFFIXES:
        return "vistracker"
    if suffix == ".npz":
        tag = load_npz(p).get("format")
        if tag is not None and str(tag) == FORMAT_TAG:
            return "repho"
        raise InputError(
            p,
            f"an .npz that is neither a project sequence (format {FORMAT_TAG!r}) nor a BEHAVE "
            f"parameter file ({SMPL_FILE} / {OBJECT_FILE})",
            "format",
        )
    raise InputError(
        p,
        f"unsupported file type {suffix or '(none)'!r}: expected a project .npz, a VisTracker "
        ".pkl or a BEHAVE/InterCap sequence folder",
    )


def load_any(
    path: str | os.PathLike,
    object_dir: str | os.PathLike | None = None,
    world_from_source: np.ndarray | None = None,
    world_cfg: WorldFrameConfig | None = None,
    obj_name: str | None = None,
    skeleton: Skeleton | None = None,
    world_override: WorldOverride | None = None,
) -> HOISequence:
    """Load a sequence in any supported format, in the project world (Z up, floor z = 0).

    Args:
        path: a project ``.npz`` (loaded as is), a VisTracker ``.pkl``, or a BEHAVE / InterCap
            sequence folder (or one of its two parameter files).
        object_dir: folder with object templates in the BEHAVE layout (``<name>/<name>_f1000.ply``);
            default: an ``objects/`` folder next to the data, else the procedural objects.
        world_from_source: (4, 4) known camera-to-world transform; default: estimated from the feet
            (:func:`estimate_world_frame`).
        world_cfg: settings of that estimate.
        obj_name: object name when neither the file nor the sequence name tells it.
        skeleton: body for the frame change and the floor estimate (default: built-in mean shape).
        world_override: user-given up / floor / extrinsics for camera-frame inputs
            (:mod:`repho_ros.formats.world_override`); ignored, with a warning, for project files.
    Returns:
        The sequence with ``world_from_source`` set (identity for project files written in the world).
    Raises:
        InputError (or UnknownObjectError) naming the file, key and problem.
    """
    fmt = detect_format(path)
    p = Path(path)
    if fmt == "repho":
        if world_override is not None and not world_override.empty:
            warn(p, "world_frame", "a project file is already in the world; the given up/floor/extrinsics are ignored")
        return load_sequence(p)
    if fmt == "vistracker":
        cam = read_vistracker(p, object_dir, obj_name, skeleton)
    else:
        seq_dir = p.parent if p.is_file() else p
        cam = read_behave(seq_dir, object_dir, obj_name, skeleton)
    if world_from_source is not None:
        out = transform_sequence(cam, world_from_source, skeleton, convention=WORLD_CONVENTION)
        out.meta["world_frame"] = {"method": "given"}
        return out
    return estimate_world_frame(cam, world_cfg, skeleton, source=str(p), override=world_override)
