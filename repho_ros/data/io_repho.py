"""The project's own sequence file: one ``.npz`` per sequence.

Schema (``format`` = ``repho-hoi-1``), all arrays float64 unless stated:

==================== =========== ==================================================
key                  shape       meaning
==================== =========== ==================================================
format               ()  str     ``repho-hoi-1``
name                 ()  str     sequence name
fps                  ()          frame rate [Hz]
frame_times_s        (T,)        frame time from the sequence start [s]
valid                (T,) bool   frame is reconstructed / successfully rolled out
pose_aa              (T, 52, 3)  SMPL-H axis-angle [rad], global orient first
betas                (10,)       SMPL-H shape
trans_m              (T, 3)      SMPL translation [m]
gender               ()  str     male / female / neutral
obj_name             ()  str     object name
obj_rot              (T, 3, 3)   world-from-object rotation (column vectors)
obj_trans_m          (T, 3)      object centre [m]
obj_scale            ()          template scale
mesh_vertices        (V, 3)      mean-centred template vertices [m]
mesh_faces           (F, 3) int  template faces
world_from_source    (4, 4)      transform from the source (camera) frame to the world
world_convention     ()  str     ``z_up_gravity_-z_floor_z0``
meta_json            ()  str     provenance as JSON
==================== =========== ==================================================
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import trimesh

from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write

FORMAT_TAG = "repho-hoi-1"
_REQUIRED = (
    "format",
    "name",
    "fps",
    "frame_times_s",
    "valid",
    "pose_aa",
    "betas",
    "trans_m",
    "gender",
    "obj_name",
    "obj_rot",
    "obj_trans_m",
    "obj_scale",
    "mesh_vertices",
    "mesh_faces",
)


def save_sequence(seq: HOISequence, path: str | os.PathLike) -> Path:
    """Write ``seq`` to ``path`` (``.npz`` appended if missing) atomically; returns the path."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    arrays = dict(
        format=np.array(FORMAT_TAG),
        name=np.array(seq.name),
        fps=np.float64(seq.fps),
        frame_times_s=np.asarray(seq.frame_times_s, np.float64),
        valid=np.asarray(seq.valid, bool),
        pose_aa=np.asarray(seq.human.pose_aa, np.float64),
        betas=np.asarray(seq.human.betas, np.float64),
        trans_m=np.asarray(seq.human.trans_m, np.float64),
        gender=np.array(seq.human.gender),
        obj_name=np.array(seq.obj.name),
        obj_rot=np.asarray(seq.obj.rot, np.float64),
        obj_trans_m=np.asarray(seq.obj.trans_m, np.float64),
        obj_scale=np.float64(seq.obj.scale),
        mesh_vertices=np.asarray(seq.obj.mesh.vertices, np.float64),
        mesh_faces=np.asarray(seq.obj.mesh.faces, np.int64),
        world_from_source=np.asarray(seq.world_from_source, np.float64),
        world_convention=np.array(seq.world_convention),
        meta_json=np.array(json.dumps(seq.meta, default=str)),
    )
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays))
    return path


def load_sequence(path: str | os.PathLike) -> HOISequence:
    """Read a ``repho-hoi-1`` file; raises :class:`InputError` naming the file and key on bad data."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a readable .npz file ({exc.__class__.__name__}: {exc})") from None
    for key in _REQUIRED:
        if key not in data:
            raise InputError(path, "missing key", key)
    if str(data["format"]) != FORMAT_TAG:
        raise InputError(path, f"unknown format tag {str(data['format'])!r}, expected {FORMAT_TAG!r}", "format")
    try:
        mesh = trimesh.Trimesh(data["mesh_vertices"], data["mesh_faces"], process=False)
    except Exception as exc:  # trimesh raises several types on bad arrays
        raise InputError(path, f"bad template mesh: {exc}", "mesh_vertices") from None
    seq = HOISequence(
        name=str(data["name"]),
        fps=float(data["fps"]),
        frame_times_s=data["frame_times_s"],
        valid=data["valid"].astype(bool),
        human=HumanMotion(data["pose_aa"], data["betas"], data["trans_m"], str(data["gender"])),
        obj=ObjectMotion(str(data["obj_name"]), mesh, data["obj_rot"], data["obj_trans_m"], float(data["obj_scale"])),
        world_from_source=data.get("world_from_source", np.eye(4)),
        meta=json.loads(str(data["meta_json"])) if "meta_json" in data else {},
    )
    return seq.validate(str(path))
