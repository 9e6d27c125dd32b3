"""User-given world frame for camera-frame inputs: ``--up X,Y,Z --floor H`` or ``--extrinsics FILE.json``.

One helper serves every consumer (``repho refine``, ``repho eval``, the publisher node):
:func:`add_world_frame_arguments` adds the options to a parser, :func:`override_from_args` (or
:func:`override_from_values` for node parameters) turns them into a :class:`WorldOverride`, which
:func:`repho_ros.formats.load_any` hands to the world-frame estimate. What the override leaves open is
estimated (``--up`` alone: the floor height still comes from the feet; ``--floor`` alone: up is
estimated).

* ``--up X,Y,Z``: the up direction (against gravity) in the camera frame (OpenCV axes: a level camera
  has up ``0,-1,0``); normalised.
* ``--floor H``: the camera is ``H`` metres above the floor.
* ``--extrinsics FILE.json``: the camera pose in a gravity-aligned world, as BEHAVE's calibration
  ``config.json`` gives a Kinect's pose: ``rotation`` (9 numbers row-major, or 3x3) and ``translation``
  (3, metres) with ``p_world = rotation @ p_camera + translation``. Optional ``up`` (that world's up
  axis, default ``[0, 0, 1]``) and ``floor_m`` (the floor's coordinate along ``up``, default 0).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repho_ros.errors import InputError
from repho_ros.formats.transform import check_rigid, rigid


@dataclass
class WorldOverride:
    """What the user fixed about the world frame (all optional).

    Attributes:
        up: (3,) unit up direction in the source (camera) frame, or None.
        camera_height_m: the source origin's height above the floor [m], or None.
        extrinsics: (4, 4) world-from-camera transform of a gravity-aligned world, or None.
        world_up: (3,) that world's up axis. world_floor_m: the floor's coordinate along it [m].
        source: where the override came from (for messages).
    """

    up: np.ndarray | None = None
    camera_height_m: float | None = None
    extrinsics: np.ndarray | None = None
    world_up: np.ndarray | None = None
    world_floor_m: float = 0.0
    source: str = "command line"

    @property
    def empty(self) -> bool:
        return self.up is None and self.camera_height_m is None and self.extrinsics is None

    def up_and_floor(self, source: str = "<sequence>") -> tuple[np.ndarray | None, float | None] | None:
        """(up (3,) or None, floor height ``up . x`` on the floor or None) in the source frame; None if empty."""
        if self.empty:
            return None
        if self.extrinsics is not None:
            rot, t = self.extrinsics[:3, :3], self.extrinsics[:3, 3]
            a = np.array([0.0, 0.0, 1.0]) if self.world_up is None else np.asarray(self.world_up, float)
            a = a / np.linalg.norm(a)
            return rot.T @ a, float(self.world_floor_m - a @ t)
        floor = None if self.camera_height_m is None else -float(self.camera_height_m)
        return self.up, floor

    def describe(self) -> str:
        if self.extrinsics is not None:
            return f"extrinsics ({self.source})"
        given = [n for n, v in (("up", self.up), ("floor", self.camera_height_m)) if v is not None]
        return (
            "given "
            + " and ".join(given)
            + f" ({self.source}); "
            + (
                "floor from the feet"
                if self.camera_height_m is None
                else "up from the cues"
                if self.up is None
                else "nothing estimated"
            )
        )


def parse_up(text: str, source: str = "--up") -> np.ndarray:
    """``"X,Y,Z"`` -> unit (3,) vector; InputError if not three finite numbers with a length."""
    try:
        v = np.array([float(x) for x in str(text).replace(" ", "").split(",")], float)
    except ValueError:
        raise InputError(source, f"expected three numbers X,Y,Z, got {text!r}") from None
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise InputError(source, f"expected three finite numbers X,Y,Z not all zero, got {text!r}")
    return v / np.linalg.norm(v)


def _vector(data: dict, key: str, size: int, path: str) -> np.ndarray:
    try:
        v = np.asarray(data[key], float).reshape(-1)
    except KeyError:
        raise InputError(path, f"missing key (present: {sorted(data)})", key) from None
    except (TypeError, ValueError):
        raise InputError(path, f"expected {size} numbers", key) from None
    if v.size != size or not np.isfinite(v).all():
        raise InputError(path, f"expected {size} finite numbers, got {v.size}", key)
    return v


def load_extrinsics(path: str | Path) -> WorldOverride:
    """Read a BEHAVE-calibration-style extrinsics JSON (see the module doc); InputError naming the file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(p, "extrinsics file not found")
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(p, f"not readable JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(p, "expected a JSON object with 'rotation' and 'translation'")
    rot = _vector(data, "rotation", 9, str(p)).reshape(3, 3)
    t = _vector(data, "translation", 3, str(p))
    try:
        mat = check_rigid(rigid(rot, t), str(p), tol=1e-4)
    except InputError as exc:
        raise InputError(p, exc.problem, "rotation") from None
    up = _vector(data, "up", 3, str(p)) if "up" in data else None
    if up is not None and np.linalg.norm(up) < 1e-9:
        raise InputError(p, "the up axis must not be zero", "up")
    floor = float(_vector(data, "floor_m", 1, str(p))[0]) if "floor_m" in data else 0.0
    return WorldOverride(extrinsics=mat, world_up=up, world_floor_m=floor, source=str(p))


def override_from_values(
    up: str = "",
    floor_m: float | None = None,
    extrinsics: str = "",
    source: str = "command line",
    names: tuple[str, str, str] = ("--up", "--floor", "--extrinsics"),
) -> WorldOverride | None:
    """A :class:`WorldOverride` from option values (empty / None = not given), or None.

    ``names`` are the option (or parameter) names of up, floor and extrinsics used in messages."""
    if extrinsics:
        if up or floor_m:
            raise InputError(source, f"give either {names[2]} or {names[0]}/{names[1]}, not both", names[2])
        return load_extrinsics(extrinsics)
    if floor_m is not None and (not np.isfinite(floor_m) or floor_m <= 0):
        raise InputError(
            source, f"the floor is the camera's height above it and must be > 0 m, got {floor_m}", names[1]
        )
    out = WorldOverride(
        up=parse_up(up, names[0]) if up else None,
        camera_height_m=None if floor_m is None else float(floor_m),
        source=source,
    )
    return None if out.empty else out


def add_world_frame_arguments(parser: argparse.ArgumentParser, group=None) -> None:
    """Add ``--up``, ``--floor`` and ``--extrinsics`` (camera-frame inputs only) to ``group`` of ``parser``
    (default: a group of their own)."""
    g = group or parser.add_argument_group(
        "world frame of camera-frame inputs (default: estimated from the feet, body, object and camera roll)"
    )
    g.add_argument(
        "--up",
        default="",
        metavar="X,Y,Z",
        help="up direction in the camera frame (OpenCV axes; a level camera has 0,-1,0)",
    )
    g.add_argument("--floor", type=float, default=None, metavar="H", help="the camera is H metres above the floor")
    g.add_argument(
        "--extrinsics",
        default="",
        metavar="FILE.json",
        help="camera pose in a gravity-aligned world: rotation (3x3) and translation (3) as in BEHAVE's "
        "calibration config.json, optional up axis and floor_m",
    )


def override_from_args(args: argparse.Namespace) -> WorldOverride | None:
    """The override the parsed ``--up/--floor/--extrinsics`` give, or None."""
    return override_from_values(
        getattr(args, "up", ""), getattr(args, "floor", None), getattr(args, "extrinsics", ""), "command line"
    )
