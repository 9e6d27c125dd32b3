"""Object names and template meshes of BEHAVE and InterCap, and the project's fallback templates.

Templates are looked up in an object directory in the BEHAVE layout
(``<dir>/<name>/<name>_f1000.ply``; chairblack/chairwood ``_f2500``, tablesquare ``_f2000``,
monitor ``monitor_closed_f1000.ply``; a ``<dir>/objects/`` level is also accepted, and InterCap's
``<dir>/NN.ply``), else made procedurally by ``repho_ros.synth.objects``. Loaded templates are
mean-centred (vertex mean at the origin), as BEHAVE's object parameters expect.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np
import trimesh

from repho_ros.errors import InputError, UnknownObjectError

# The dataset object names live in one place (the procedural templates' module, which has no heavy imports).
from repho_ros.synth.objects import BEHAVE_OBJECT_NAMES as BEHAVE_OBJECTS
from repho_ros.synth.objects import INTERCAP_OBJECT_NAMES as INTERCAP_OBJECTS

_SPECIAL_FILES = {
    "chairblack": "chairblack_f2500.ply",
    "chairwood": "chairwood_f2500.ply",
    "tablesquare": "tablesquare_f2000.ply",
    "monitor": "monitor_closed_f1000.ply",
}
_INTERCAP_NAME = re.compile(r"^ICapS\d+_sub\d+_obj(\d+)(?:_|$)", re.IGNORECASE)
_BEHAVE_NAME = re.compile(r"^Date\d+_Sub\d+_([A-Za-z]+)")


def template_filename(name: str) -> str:
    """BEHAVE template file name of an object: ``boxmedium`` -> ``boxmedium_f1000.ply``."""
    return _SPECIAL_FILES.get(name, f"{name}_f1000.ply")


def template_relpath(name: str) -> Path:
    """Path of an object's template inside a BEHAVE ``objects`` directory."""
    return Path(name) / template_filename(name)


def object_from_sequence_name(seq_name: str) -> str | None:
    """Object of a BEHAVE (``Date03_Sub04_chairwood_sit``) or InterCap (``ICapS01_sub01_obj03_Seg_0``)
    sequence name; None when the name follows neither pattern or the InterCap index is out of range."""
    m = _INTERCAP_NAME.match(seq_name)
    if m:
        k = int(m.group(1))
        return INTERCAP_OBJECTS[k - 1] if 1 <= k <= len(INTERCAP_OBJECTS) else None
    m = _BEHAVE_NAME.match(seq_name)
    return m.group(1).lower() if m else None


def is_intercap_name(seq_name: str) -> bool:
    return bool(_INTERCAP_NAME.match(seq_name))


def _candidates(name: str, object_dir: Path) -> list[Path]:
    roots = [object_dir, object_dir / "objects"]
    files = [template_filename(name), f"{name}_f1000.ply", f"{name}.ply", f"{name}.obj"]
    out = [root / name / f for root in roots for f in dict.fromkeys(files)]
    if name in INTERCAP_OBJECTS:
        k = INTERCAP_OBJECTS.index(name) + 1
        out += [root / f"{k:02d}.ply" for root in roots] + [root / f"obj{k:02d}.ply" for root in roots]
    return out


def find_template(name: str, object_dir: str | os.PathLike | None) -> Path | None:
    """The first existing template file for ``name`` under ``object_dir`` (None if none)."""
    if object_dir is None:
        return None
    for path in _candidates(name, Path(object_dir)):
        if path.is_file():
            return path
    return None


def read_mesh(path: str | os.PathLike, centre: bool = True) -> trimesh.Trimesh:
    """Read a .ply/.obj template (vertex order kept), mean-centred; InputError naming the file if bad."""
    path = Path(path)
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh/numpy raise many types on truncated or corrupt files
        raise InputError(path, f"not a readable mesh ({exc.__class__.__name__}: {exc})") from None
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    if len(verts) < 4 or len(faces) < 1:
        raise InputError(path, f"mesh has {len(verts)} vertices and {len(faces)} faces; expected a surface")
    if not np.isfinite(verts).all():
        raise InputError(path, "non-finite vertex coordinates", "vertex")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(path, "face indices out of range", "face")
    if centre:
        verts = verts - verts.mean(axis=0)
    return trimesh.Trimesh(verts, faces, process=False)


def _procedural():
    """``(make_object, OBJECT_NAMES)`` from the synthetic-data module, or None if it is not there."""
    try:
        from repho_ros.synth.objects import OBJECT_NAMES, make_object
    except ImportError:
        return None
    return make_object, tuple(OBJECT_NAMES)


def known_object_names(object_dir: str | os.PathLike | None = None) -> list[str]:
    """Names with a template: those under ``object_dir`` plus the procedural ones."""
    names: set[str] = set()
    if object_dir is not None and Path(object_dir).is_dir():
        for name in sorted(set(BEHAVE_OBJECTS) | set(INTERCAP_OBJECTS)):
            if find_template(name, object_dir) is not None:
                names.add(name)
        for root in (Path(object_dir), Path(object_dir) / "objects"):
            if root.is_dir():
                names.update(p.name for p in root.iterdir() if p.is_dir() and find_template(p.name, object_dir))
    proc = _procedural()
    if proc is not None:
        names.update(proc[1])
    return sorted(names)


def load_template(
    name: str, object_dir: str | os.PathLike | None = None, source: str | os.PathLike = "<template>"
) -> tuple[trimesh.Trimesh, str]:
    """The mean-centred template of ``name`` and where it came from (a file path or ``procedural``).

    Raises:
        UnknownObjectError: no template file under ``object_dir`` and no procedural object of that
            name; the message names ``source``, the object and the known names.
    """
    path = find_template(name, object_dir)
    if path is not None:
        return read_mesh(path), str(path)
    proc = _procedural()
    if proc is not None and name in proc[1]:
        mesh = proc[0](name)
        verts = np.asarray(mesh.vertices, np.float64)
        return trimesh.Trimesh(verts - verts.mean(axis=0), np.asarray(mesh.faces), process=False), "procedural"
    where = f" under {object_dir}" if object_dir is not None else ""
    known = known_object_names(object_dir)
    raise UnknownObjectError(
        source,
        f"unknown object {name!r}: no template{where} and no procedural object "
        f"of that name; known: {', '.join(known) or 'none'}",
        "object",
    )


def mesh_ply_bytes(mesh: trimesh.Trimesh) -> bytes:
    """Binary PLY of a mesh (vertices, faces)."""
    buf = io.BytesIO()
    buf.write(trimesh.exchange.ply.export_ply(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)))
    return buf.getvalue()
