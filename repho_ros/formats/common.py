"""Pieces shared by the VisTracker and BEHAVE readers/writers: pose arrays, templates, atomic writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from repho_ros import fileio
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.formats.checks import as_float, check_finite, finite_rows, frame_array, frame_names, require, warn
from repho_ros.formats.templates import find_template, load_template, mesh_ply_bytes, template_relpath

#: ``world_convention`` label of a sequence still in the Kinect colour camera frame.
CAMERA_CONVENTION = "camera_opencv_y_down_z_forward"


def smplh_poses(
    arr: np.ndarray, key: str, source, num_frames: int | None = None, count_key: str | None = None
) -> np.ndarray:
    """(T, 156) / (T, 52, 3) SMPL-H or (T, 72) SMPL axis-angle -> (T, 52, 3).

    SMPL poses keep their 22 body joints; the two SMPL hand joints are dropped and the fingers
    set to zero (with a warning).
    """
    arr = as_float(arr, key, source)
    if arr.ndim == 3 and arr.shape[1:] == (52, 3):
        arr = arr.reshape(arr.shape[0], 156)
    if arr.ndim != 2 or arr.shape[1] not in (156, 72):
        raise InputError(source, f"expected shape (T, 156) (SMPL-H axis-angle) or (T, 72) (SMPL), got {arr.shape}", key)
    if num_frames is not None and arr.shape[0] != num_frames:
        raise InputError(source, f"frame count mismatch: {arr.shape[0]} frames but {count_key} has {num_frames}", key)
    if arr.shape[1] == 72:
        warn(source, key, "SMPL poses (72 values): body joints kept, finger joints set to zero")
        out = np.zeros((arr.shape[0], 156))
        out[:, :66] = arr[:, :66]
        arr = out
    return arr.reshape(-1, 52, 3)


def read_human(data: dict, source, names_key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The SMPL-H ``poses`` (T, 52, 3) [rad] (:func:`smplh_poses`), ``trans`` (T, 3) [m] and the (T,) frame
    names under ``names_key`` of a BEHAVE / VisTracker parameter dict, their frame counts checked."""
    pose = smplh_poses(require(data, "poses", source), "poses", source)
    t = pose.shape[0]
    trans = frame_array(data, "trans", source, (3,), t, "poses")
    return pose, trans, frame_names(data, names_key, source, t, "poses")


def unknown_object(source, seq_name: str, no_name_where: str) -> InputError:
    """The error of a sequence whose object neither its name nor its file (``no_name_where``) tells."""
    return InputError(
        source,
        f"cannot tell the object from the sequence name {seq_name!r} (not like "
        f"Date03_Sub03_boxmedium or ICapS01_sub01_obj01_Seg_0) and {no_name_where}; pass obj_name",
        "obj_name",
    )


def shared_betas(arr: np.ndarray, key: str, source, rows: np.ndarray, num_frames: int, count_key: str) -> np.ndarray:
    """Per-frame (T, >=10) or shared (>=10,) betas -> (10,) (mean over ``rows``; warns if they vary)."""
    arr = as_float(arr, key, source)
    if arr.ndim == 1:
        arr = arr[None]
    elif arr.ndim != 2:
        raise InputError(source, f"expected shape (T, 10) or (10,), got {arr.shape}", key)
    if arr.shape[1] < 10:
        raise InputError(source, f"expected at least 10 shape coefficients, got {arr.shape}", key)
    if arr.shape[0] not in (1, num_frames):
        raise InputError(source, f"frame count mismatch: {arr.shape[0]} frames but {count_key} has {num_frames}", key)
    if arr.shape[0] == num_frames:
        use = rows if rows.any() else np.ones(num_frames, bool)
        check_finite(arr, key, source, use)
        arr = arr[use]
    check_finite(arr, key, source)
    betas = arr[:, :10].mean(axis=0)
    spread = float(np.abs(arr[:, :10] - betas).max())
    if spread > 1e-3:
        warn(source, key, f"betas vary over frames (up to {spread:.3g} from the mean); using the mean")
    return betas


def usable_rows(valid: np.ndarray, arrays: dict[str, np.ndarray], source) -> np.ndarray:
    """Check finiteness of valid frames (InputError) and return (T,) rows that are finite everywhere."""
    ok = np.ones(len(valid), bool)
    for key, arr in arrays.items():
        check_finite(arr, key, source, valid)
        ok &= finite_rows(arr)
    return ok


def resolve_template(name: str, object_dir, data_path: Path, source) -> tuple[trimesh.Trimesh, str]:
    """Template of ``name``: ``object_dir`` first, else an ``objects/`` folder next to the data (its
    folder or the one above; for a folder in BEHAVE's ``<root>/sequences/``, ``<root>/objects``), else the
    procedural objects."""
    search = [object_dir] if object_dir is not None else []
    if object_dir is None:
        base = data_path if data_path.is_dir() else data_path.parent
        search += [base / "objects", base.parent / "objects"]
        if base.parent.name == "sequences":
            search.append(base.parent.parent / "objects")
    for d in search:
        if find_template(name, d) is not None:
            return load_template(name, d, source)
    mesh, where = load_template(name, object_dir, source)
    if object_dir is not None:
        warn(source, "object", f"no template for {name!r} under {object_dir}; using the procedural one")
    return mesh, where


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`repho_ros.fileio.atomic_write`)."""
    return fileio.atomic_write(path, data)


def atomic_write(path: Path, writer) -> Path:
    """Call ``writer(tmp_path)`` then rename the result onto ``path`` (:func:`repho_ros.fileio.atomic_write`)."""
    return fileio.atomic_write(path, writer)


def centred_object(seq: HOISequence, bake_scale: bool) -> tuple[trimesh.Trimesh, np.ndarray, float]:
    """The template shifted to its vertex mean, the object translation (T, 3) that keeps the world
    vertices, and the scale (1 when ``bake_scale``: the scale goes into the template)."""
    verts = np.asarray(seq.obj.mesh.vertices, np.float64)
    c = verts.mean(axis=0)
    scale = float(seq.obj.scale)
    trans = np.asarray(seq.obj.trans_m) + scale * np.einsum("tij,j->ti", np.asarray(seq.obj.rot), c)
    verts = verts - c
    if bake_scale:
        verts, scale = verts * scale, 1.0
    return trimesh.Trimesh(verts, np.asarray(seq.obj.mesh.faces), process=False), trans, scale


def write_template(mesh: trimesh.Trimesh, name: str, objects_dir: Path) -> Path:
    """Write ``objects_dir/<name>/<BEHAVE file name>`` (binary PLY) atomically."""
    return atomic_write_bytes(objects_dir / template_relpath(name), mesh_ply_bytes(mesh))
