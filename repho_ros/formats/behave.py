"""BEHAVE 30 fps parameters (and InterCap in VisTracker's BEHAVE-style conversion).

A sequence folder ``<seq>/`` holds ``smpl_fit_all.npz`` (``poses`` (T, 156), ``betas`` (T, 10),
``trans`` (T, 3), ``gender``, ``frame_times``) and ``object_fit_all.npz`` (``angles`` (T, 3)
axis-angle, ``trans`` (T, 3), ``frame_times``), optionally ``info.json`` (``cat``, ``gender``).
Object vertices ``V = V_c @ R.T + t`` with the mean-centred template ``V_c``. Not every frame is
registered in both files: frames are matched by ``frame_times``; a frame missing from either file is
marked invalid and holds the previous frame's values for the missing part. Sequence names
``Date03_Sub04_chairwood_sit`` (BEHAVE) or ``ICapS01_sub01_obj03_Seg_0`` (InterCap) name the object.
Everything is in the Kinect colour camera frame.
"""

from __future__ import annotations

import json
import os
import re
from functools import partial
from pathlib import Path

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError
from repho_ros.formats import checks
from repho_ros.formats.common import (
    CAMERA_CONVENTION,
    atomic_write,
    atomic_write_bytes,
    centred_object,
    read_human,
    resolve_template,
    shared_betas,
    unknown_object,
    write_template,
)
from repho_ros.formats.templates import INTERCAP_OBJECTS, is_intercap_name, object_from_sequence_name
from repho_ros.formats.transform import transform_sequence

SMPL_FILE = "smpl_fit_all.npz"
OBJECT_FILE = "object_fit_all.npz"


def is_behave_dir(path: str | os.PathLike) -> bool:
    """True if ``path`` is a folder with both BEHAVE parameter files."""
    p = Path(path)
    return p.is_dir() and (p / SMPL_FILE).is_file() and (p / OBJECT_FILE).is_file()


def load_npz(path: Path) -> dict:
    """All arrays of an .npz (object arrays allowed only if plain loading fails); InputError if unreadable."""
    if not path.is_file():
        raise InputError(path, "file not found")
    for allow in (False, True):
        try:
            with np.load(path, allow_pickle=allow) as z:
                return {k: z[k] for k in z.files}
        except ValueError as exc:
            if not allow and "allow_pickle" in str(exc):
                continue
            raise InputError(path, f"not a readable .npz file, truncated or corrupt? ({exc})") from None
        except Exception as exc:  # BadZipFile, EOFError, zlib.error, OSError, ...
            raise InputError(
                path, f"not a readable .npz file, truncated or corrupt? ({exc.__class__.__name__}: {exc})"
            ) from None
    raise AssertionError("unreachable")


def _info(seq_dir: Path) -> dict:
    path = seq_dir / "info.json"
    if not path.is_file():
        return {}
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(path, f"not readable JSON ({exc})") from None
    return info if isinstance(info, dict) else {}


def _object_name(seq_name: str, info: dict, source: str) -> str:
    cat = checks.text_value(info.get("cat"))
    if cat:
        m = re.fullmatch(r"obj(\d+)", cat)
        if m and 1 <= int(m.group(1)) <= len(INTERCAP_OBJECTS):
            return INTERCAP_OBJECTS[int(m.group(1)) - 1]
        return cat
    name = object_from_sequence_name(seq_name)
    if not name:
        raise unknown_object(source, seq_name, "info.json has no 'cat'")
    return name


def read_behave(
    seq_dir: str | os.PathLike,
    object_dir: str | os.PathLike | None = None,
    obj_name: str | None = None,
    skeleton: Skeleton | None = None,
) -> HOISequence:
    """Read a BEHAVE / InterCap sequence folder into a sequence still in the camera frame.

    Raises:
        InputError: missing/truncated file, missing key, wrong shape, frame-count mismatch, NaN/inf,
            a matrix that is not a rotation; UnknownObjectError: no template for the object.
    """
    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir():
        raise InputError(seq_dir, "sequence folder not found")
    hp, op = seq_dir / SMPL_FILE, seq_dir / OBJECT_FILE
    hs, os_ = str(hp), str(op)
    h, o = load_npz(hp), load_npz(op)
    pose, trans, h_names = read_human(h, hs, "frame_times")
    th = pose.shape[0]
    betas = shared_betas(checks.require(h, "betas", hs), "betas", hs, np.ones(th, bool), th, "poses")
    checks.check_finite(pose, "poses", hs)
    checks.check_finite(trans, "trans", hs)

    angles = checks.as_float(checks.require(o, "angles", os_), "angles", os_)
    to = angles.shape[0] if angles.ndim else 0
    if angles.ndim == 2 and angles.shape[1:] == (3,):
        checks.check_finite(angles, "angles", os_)
        rot = axis_angle_to_matrix(angles)
    elif angles.ndim == 3 and angles.shape[1:] == (3, 3):
        checks.check_finite(angles, "angles", os_)
        rot, _ = checks.repair_rotations(angles, "angles", os_)
    else:
        raise InputError(os_, f"expected shape (T, 3) (axis-angle) or (T, 3, 3), got {angles.shape}", "angles")
    obj_t = checks.frame_array(o, "trans", os_, (3,), to, "angles")
    checks.check_finite(obj_t, "trans", os_)
    o_names = checks.frame_names(o, "frame_times", os_, to, "angles")

    th_s = checks.parse_frame_times(h_names, "frame_times", hs)
    to_s = checks.parse_frame_times(o_names, "frame_times", os_)
    union = np.unique(np.round(np.concatenate([th_s, to_s]), 6))
    fps, idx, length = checks.frame_grid(union, "frame_times", f"{hs} + {os_}")
    slot_h = idx[np.searchsorted(union, np.round(th_s, 6))]
    slot_o = idx[np.searchsorted(union, np.round(to_s, 6))]
    for slots, src in ((slot_h, hs), (slot_o, os_)):
        if len(np.unique(slots)) != len(slots):
            raise InputError(src, "duplicate frame times", "frame_times")
    has_h, has_o = np.zeros(length, bool), np.zeros(length, bool)
    has_h[slot_h], has_o[slot_o] = True, True
    on_grid = partial(checks.on_grid, length=length)

    info = _info(seq_dir)
    name = obj_name or _object_name(seq_dir.name, info, hs)
    mesh, template_src = resolve_template(name, object_dir, seq_dir, hs)
    intercap = is_intercap_name(seq_dir.name)
    gender = checks.gender_value(h["gender"] if "gender" in h else info.get("gender"), hs)
    meta = {
        "source_format": "intercap" if intercap else "behave",
        "source_path": str(seq_dir),
        "start_time_s": float(union[0]),
        "template_source": template_src,
        "frames_missing_human": int((~has_h).sum()),
        "frames_missing_object": int((~has_o).sum()),
    }
    seq = HOISequence(
        name=seq_dir.name,
        fps=fps,
        frame_times_s=np.arange(length) / fps,
        valid=has_h & has_o,
        human=HumanMotion(on_grid(pose, slot_h, has_h), betas, on_grid(trans, slot_h, has_h), gender),
        obj=ObjectMotion(name, mesh, on_grid(rot, slot_o, has_o), on_grid(obj_t, slot_o, has_o), 1.0),
        world_from_source=np.eye(4),
        meta=meta,
        world_convention=CAMERA_CONVENTION,
    )
    return seq.validate(str(seq_dir))


def _npz_writer(arrays: dict):
    def write(tmp: str) -> None:
        np.savez(tmp, **arrays)

    return write


def write_behave(
    seq: HOISequence,
    out_dir: str | os.PathLike,
    camera_from_world: np.ndarray,
    drop_invalid: bool = True,
    template: bool = True,
    dtype=np.float32,
    skeleton: Skeleton | None = None,
) -> Path:
    """Write ``seq`` (in the world) as a BEHAVE sequence folder in the camera frame.

    Writes ``out_dir/<seq.name>/{smpl_fit_all.npz, object_fit_all.npz, info.json}`` and, with
    ``template``, ``out_dir/objects/<name>/<name>_f1000.ply`` (BEHAVE file names; the object scale is
    baked into the template since BEHAVE has none). With ``drop_invalid`` frames marked invalid are
    left out of both files (as unregistered BEHAVE frames are). Each file is written atomically.
    Returns the sequence folder.
    """
    skel = skeleton or Skeleton.mean_shape()
    cam = transform_sequence(seq, camera_from_world, skel, convention=CAMERA_CONVENTION)
    mesh, obj_t, _ = centred_object(cam, bake_scale=True)
    keep = np.asarray(cam.valid, bool) if drop_invalid else np.ones(cam.num_frames, bool)
    if keep.sum() < 2:
        raise InputError(seq.name, f"only {int(keep.sum())} valid frames to write", "valid")
    start = float(seq.meta.get("start_time_s", 0.0)) if isinstance(seq.meta, dict) else 0.0
    names = np.array([checks.frame_name(start + ft) for ft in cam.frame_times_s[keep]])
    n = int(keep.sum())
    smpl = {
        "poses": cam.human.pose_aa[keep].reshape(n, 156).astype(dtype),
        "betas": np.tile(np.asarray(cam.human.betas, float), (n, 1)).astype(dtype),
        "trans": cam.human.trans_m[keep].astype(dtype),
        "gender": np.array(cam.human.gender),
        "frame_times": names,
    }
    obj = {
        "angles": matrix_to_axis_angle(cam.obj.rot[keep]).astype(dtype),
        "trans": obj_t[keep].astype(dtype),
        "frame_times": names,
    }
    seq_dir = Path(out_dir) / seq.name
    if template:
        write_template(mesh, cam.obj.name, Path(out_dir) / "objects")
    atomic_write(seq_dir / SMPL_FILE, _npz_writer(smpl))
    atomic_write(seq_dir / OBJECT_FILE, _npz_writer(obj))
    info = json.dumps({"cat": cam.obj.name, "gender": cam.human.gender}, indent=2)
    atomic_write_bytes(seq_dir / "info.json", info.encode())
    return seq_dir
