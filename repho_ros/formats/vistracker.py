"""VisTracker's packed output: one joblib pickle per sequence, ``recon_<name>/<seq>_k1.pkl``.

Keys (T frames): ``poses`` (T, 156) SMPL-H axis-angle, ``betas`` (T, 10), ``trans`` (T, 3),
``root_joints`` (T, 3) pelvis positions, ``obj_angles`` (T, 3, 3) rotation applied as a row-vector
multiply, ``obj_trans`` (T, 3), ``obj_scales`` (T,), ``recon_exist`` (T,) bool, ``frames`` (T,)
names like ``t0003.033``, ``gender``. Object vertices:
``V = (V_template_centred @ obj_angles + obj_trans) * obj_scales``, so in the project's column
convention ``R = obj_angles.T``, ``t = obj_scales * obj_trans``, ``scale = obj_scales``. Everything
is in the Kinect colour camera frame (k1 for BEHAVE, k0 for InterCap). The project adds an optional
``obj_name`` key; without it the object comes from the sequence name.

Pickles can name code to run when loaded: they are read with a restricted unpickler
(:mod:`repho_ros.formats.safe_pickle`) that admits only arrays, dtypes and plain containers.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import joblib
import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError
from repho_ros.formats import checks
from repho_ros.formats.common import (
    CAMERA_CONVENTION,
    atomic_write,
    centred_object,
    read_human,
    resolve_template,
    shared_betas,
    unknown_object,
    usable_rows,
    write_template,
)
from repho_ros.formats.safe_pickle import UnsafePickleError, safe_load
from repho_ros.formats.templates import is_intercap_name, object_from_sequence_name
from repho_ros.formats.transform import transform_sequence

_KINECT_SUFFIX = re.compile(r"_k(\d+)$")


def sequence_name_of(path: str | os.PathLike) -> tuple[str, int | None]:
    """``.../Date03_Sub03_boxmedium_k1.pkl`` -> (``Date03_Sub03_boxmedium``, 1)."""
    stem = Path(path).stem
    m = _KINECT_SUFFIX.search(stem)
    return (stem[: m.start()], int(m.group(1))) if m else (stem, None)


def _load_pickle(path: Path) -> dict:
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        data = safe_load(path)
    except UnsafePickleError:
        raise
    except Exception as exc:  # truncated/corrupt pickles raise EOFError, UnpicklingError, ValueError, ...
        raise InputError(
            path, f"not a readable joblib pickle, truncated or corrupt? ({exc.__class__.__name__}: {exc})"
        ) from None
    if not isinstance(data, dict):
        raise InputError(path, f"expected a dict of arrays, got {type(data).__name__}")
    return data


def read_vistracker(
    path: str | os.PathLike,
    object_dir: str | os.PathLike | None = None,
    obj_name: str | None = None,
    skeleton: Skeleton | None = None,
) -> HOISequence:
    """Read a VisTracker pickle into a sequence still in the camera frame.

    Frames are placed on a regular grid from their names; frames with ``recon_exist`` False, or
    missing from the grid, are marked invalid and hold the previous frame's values when their own are
    unusable (non-finite). ``world_convention`` is :data:`CAMERA_CONVENTION`; map it into the world
    with :func:`repho_ros.formats.estimate_world_frame`.

    Raises:
        InputError: truncated file, missing key, wrong shape, frame-count mismatch, NaN/inf in a valid
            frame, a matrix that is not a rotation; UnknownObjectError: no template for the object.
    """
    path = Path(path)
    src = str(path)
    data = _load_pickle(path)
    pose, trans, names = read_human(data, src, "frames")
    t = pose.shape[0]
    times = checks.parse_frame_times(names, "frames", src)
    if "recon_exist" in data:
        valid = np.asarray(data["recon_exist"]).reshape(-1).astype(bool)
        if len(valid) != t:
            raise InputError(src, f"frame count mismatch: {len(valid)} frames but poses has {t}", "recon_exist")
    else:
        valid = np.ones(t, bool)
    angles = checks.frame_array(data, "obj_angles", src, (3, 3), t, "poses")
    obj_trans = checks.frame_array(data, "obj_trans", src, (3,), t, "poses")
    scales = checks.as_float(data.get("obj_scales", 1.0), "obj_scales", src).reshape(-1)
    if scales.size == 1:
        scales = np.full(t, float(scales[0]))
    if scales.shape != (t,):
        raise InputError(src, f"frame count mismatch: {scales.size} scales but poses has {t}", "obj_scales")
    ok = usable_rows(
        valid, {"poses": pose, "trans": trans, "obj_angles": angles, "obj_trans": obj_trans, "obj_scales": scales}, src
    )
    betas = shared_betas(checks.require(data, "betas", src), "betas", src, valid, t, "poses")
    if np.any(scales[valid] <= 0):
        raise InputError(src, f"object scale must be positive, got {scales[valid].min()}", "obj_scales")
    rot_t, rot_ok = checks.repair_rotations(angles, "obj_angles", src, valid)
    rot = np.swapaxes(rot_t, 1, 2)
    ok &= rot_ok & (scales > 0)
    use = valid & ok
    if not use.any():
        raise InputError(
            src, "no frame has a usable reconstruction (recon_exist all False or values unusable)", "recon_exist"
        )
    scale = float(np.median(scales[use]))
    spread = float(np.abs(scales[use] - scale).max())
    if spread > 1e-4 * scale:
        checks.warn(
            src,
            "obj_scales",
            f"object scale varies over frames ({scales[use].min():.4g}..{scales[use].max():.4g}); "
            f"using the median {scale:.4g}",
        )
    obj_t = obj_trans * scales[:, None]

    skel = skeleton or Skeleton.mean_shape()
    meta: dict = {"source_format": "vistracker", "source_path": src, "start_time_s": float(times[0])}
    if "root_joints" in data:
        roots = checks.frame_array(data, "root_joints", src, (3,), t, "poses")
        checks.check_finite(roots, "root_joints", src, use)
        offset = roots[use] - trans[use] - skel.pelvis_rest_m
        if len(offset):
            mid = np.median(offset, axis=0)
            drift = float(np.linalg.norm(offset - mid, axis=1).max())
            if drift > 0.01:
                checks.warn(
                    src,
                    "root_joints",
                    f"root_joints do not follow trans + a fixed pelvis offset (up to "
                    f"{drift * 100:.1f} cm off); trans is used",
                )
            meta["root_joint_offset_m"] = [float(v) for v in mid]

    fps, idx, length = checks.frame_grid(times, "frames", src)
    present = np.zeros(length, bool)
    present[idx] = ok  # rows with usable values (invalid frames keep theirs when usable)
    grid_valid = np.zeros(length, bool)
    grid_valid[idx] = valid & ok

    def grid(a: np.ndarray) -> np.ndarray:
        return checks.on_grid(a, idx, present, length)

    seq_name, kinect = sequence_name_of(path)
    name = obj_name or checks.text_value(data.get("obj_name")) or object_from_sequence_name(seq_name)
    if not name:
        raise unknown_object(src, seq_name, "there is no obj_name key")
    mesh, template_src = resolve_template(name, object_dir, path, src)
    meta.update(
        {
            "kinect": kinect,
            "template_source": template_src,
            "dataset": "intercap" if is_intercap_name(seq_name) else "behave",
        }
    )
    seq = HOISequence(
        name=seq_name,
        fps=fps,
        frame_times_s=np.arange(length) / fps,
        valid=grid_valid,
        human=HumanMotion(grid(pose), betas, grid(trans), checks.gender_value(data.get("gender"), src)),
        obj=ObjectMotion(name, mesh, grid(rot), grid(obj_t), scale),
        world_from_source=np.eye(4),
        meta=meta,
        world_convention=CAMERA_CONVENTION,
    )
    return seq.validate(src)


def write_vistracker(
    seq: HOISequence,
    out_dir: str | os.PathLike,
    camera_from_world: np.ndarray,
    save_name: str = "repho",
    kinect: int | None = None,
    template: bool = True,
    dtype=np.float32,
    skeleton: Skeleton | None = None,
) -> Path:
    """Write ``seq`` (in the world) as a VisTracker pickle in the camera frame.

    Args:
        seq: the sequence, world convention.
        out_dir: output folder; the file is ``out_dir/recon_<save_name>/<seq.name>_k<kinect>.pkl``.
        camera_from_world: (4, 4) rigid transform (OpenCV camera: y down, z forward).
        save_name: VisTracker's experiment name in the folder name.
        kinect: camera index in the file name (default 0 for InterCap names, else 1).
        template: also write the mean-centred template ``out_dir/objects/<name>/<name>_f1000.ply``.
        dtype: float type of the arrays (VisTracker writes float32).
        skeleton: gives the rest pelvis for ``root_joints`` and the frame change.
    Returns:
        The pickle's path. Written atomically (a temporary file renamed into place).
    """
    skel = skeleton or Skeleton.mean_shape()
    cam = transform_sequence(seq, camera_from_world, skel, convention=CAMERA_CONVENTION)
    mesh, obj_t, scale = centred_object(cam, bake_scale=False)
    t = cam.num_frames
    if kinect is None:
        kinect = 0 if is_intercap_name(seq.name) else 1
    start = float(seq.meta.get("start_time_s", 0.0)) if isinstance(seq.meta, dict) else 0.0
    data = {
        "poses": cam.human.pose_aa.reshape(t, 156).astype(dtype),
        "betas": np.tile(np.asarray(cam.human.betas, float), (t, 1)).astype(dtype),
        "trans": cam.human.trans_m.astype(dtype),
        "root_joints": (cam.human.trans_m + skel.pelvis_rest_m).astype(dtype),
        "obj_angles": np.swapaxes(cam.obj.rot, 1, 2).astype(dtype),
        "obj_trans": (obj_t / scale).astype(dtype),
        "obj_scales": np.full(t, scale, dtype=dtype),
        "recon_exist": np.asarray(cam.valid, bool).copy(),
        "frames": np.array([checks.frame_name(start + ft) for ft in cam.frame_times_s]),
        "gender": cam.human.gender,
        "obj_name": cam.obj.name,
    }
    out_dir = Path(out_dir)
    path = out_dir / f"recon_{save_name}" / f"{seq.name}_k{kinect}.pkl"
    if template:
        write_template(mesh, cam.obj.name, out_dir / "objects")
    return atomic_write(path, lambda tmp: joblib.dump(data, tmp))
