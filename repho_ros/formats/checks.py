"""Input checks shared by the real-format readers: keys, shapes, finiteness, rotations, frame grids.

Every problem raises one :class:`repho_ros.errors.InputError` (or warns with :class:`FormatWarning`)
naming the file, the key and what is wrong.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from repho_ros.data.rotations import project_to_so3
from repho_ros.errors import InputError

#: Frobenius deviation from the nearest rotation beyond which a matrix is reported (then projected).
ROTATION_WARN_TOL = 1e-3
#: Beyond this deviation (or with det <= 0) a matrix is not a rotation at all: an error.
ROTATION_ERROR_TOL = 0.5


class FormatWarning(UserWarning):
    """Suspicious but usable input (repaired on load); the message names file, key and problem."""


def warn(source: str | os.PathLike, key: str | None, problem: str) -> None:
    """Issue a :class:`FormatWarning` worded like an :class:`InputError`."""
    where = f"{source}" + (f" [{key}]" if key else "")
    warnings.warn(f"{where}: {problem}", FormatWarning, stacklevel=3)


def require(data: Mapping, key: str, source: str | os.PathLike) -> np.ndarray:
    """``data[key]`` as an array, or an InputError naming the missing key and the keys present."""
    if key not in data:
        raise InputError(source, f"missing key (present: {sorted(map(str, data.keys()))})", key)
    return np.asarray(data[key])


def as_float(arr: np.ndarray, key: str, source: str | os.PathLike) -> np.ndarray:
    """Float64 copy of a numeric array; InputError if it is not numeric."""
    try:
        return np.array(arr, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(source, f"expected numbers, got dtype {np.asarray(arr).dtype}", key) from None


def check_shape(
    arr: np.ndarray,
    trailing: tuple[int, ...],
    key: str,
    source: str | os.PathLike,
    num_frames: int | None = None,
    count_key: str | None = None,
) -> np.ndarray:
    """Check ``arr`` is (T, *trailing); with ``num_frames`` also check T (a frame-count mismatch)."""
    expected = ("T",) + tuple(trailing)
    if arr.ndim != len(expected) or tuple(arr.shape[1:]) != tuple(trailing):
        raise InputError(source, f"expected shape ({', '.join(map(str, expected))}), got {arr.shape}", key)
    if num_frames is not None and arr.shape[0] != num_frames:
        other = f" but {count_key} has {num_frames}" if count_key else f", expected {num_frames}"
        raise InputError(source, f"frame count mismatch: {arr.shape[0]} frames{other}", key)
    return arr


def frame_array(
    data: Mapping,
    key: str,
    source: str | os.PathLike,
    trailing: tuple[int, ...],
    num_frames: int | None = None,
    count_key: str | None = None,
) -> np.ndarray:
    """``data[key]`` as a float64 (T, *trailing) array (:func:`require`, :func:`as_float`, :func:`check_shape`)."""
    return check_shape(as_float(require(data, key, source), key, source), trailing, key, source, num_frames, count_key)


def frame_names(data: Mapping, key: str, source: str | os.PathLike, num_frames: int, count_key: str) -> np.ndarray:
    """``data[key]`` flattened to (T,) frame names, with T ``num_frames`` (the length of ``count_key``)."""
    names = require(data, key, source).reshape(-1)
    if len(names) != num_frames:
        raise InputError(source, f"frame count mismatch: {len(names)} frames but {count_key} has {num_frames}", key)
    return names


def check_finite(arr: np.ndarray, key: str, source: str | os.PathLike, rows: np.ndarray | None = None) -> None:
    """InputError naming the first non-finite entry among the checked ``rows`` (all by default)."""
    bad = ~np.isfinite(arr)
    if rows is not None:
        bad = bad & np.asarray(rows, bool).reshape((-1,) + (1,) * (arr.ndim - 1))
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(source, f"non-finite value {arr[first]} at index {first} (frame {first[0]})", key)


def finite_rows(arr: np.ndarray) -> np.ndarray:
    """(T,) True where every entry of row t is finite."""
    return np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)


def repair_rotations(
    mats: np.ndarray, key: str, source: str | os.PathLike, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Project (T, 3, 3) matrices onto SO(3); warn beyond :data:`ROTATION_WARN_TOL`.

    Only the checked ``rows`` (valid frames) can warn or fail: a matrix there with det <= 0 or a
    deviation beyond :data:`ROTATION_ERROR_TOL` is an InputError. Unchecked rows are projected
    silently.

    Returns:
        rotations (T, 3, 3) and usable (T,) bool: False for unchecked rows that are non-finite or not
        rotations at all (identity is returned there; callers hold such frames).
    """
    mats = np.array(mats, dtype=np.float64)
    rows = np.ones(mats.shape[0], bool) if rows is None else np.asarray(rows, bool)
    ok = finite_rows(mats)
    out = np.tile(np.eye(3), (mats.shape[0], 1, 1))
    dev, dets = np.zeros(mats.shape[0]), np.ones(mats.shape[0])
    if ok.any():
        out[ok], dev[ok] = project_to_so3(mats[ok])
        dets[ok] = np.linalg.det(mats[ok])
    checked = rows & ok
    not_rot = ~ok | (dets <= 1e-6) | (dev > ROTATION_ERROR_TOL)
    broken = checked & not_rot
    if broken.any():
        t = int(np.argmax(broken))
        raise InputError(
            source,
            f"frame {t} is not a rotation matrix (det {dets[t]:.3g}, distance to the nearest rotation {dev[t]:.3g})",
            key,
        )
    loose = checked & (dev > ROTATION_WARN_TOL)
    if loose.any():
        t = int(np.argmax(np.where(loose, dev, -1.0)))
        warn(
            source,
            key,
            f"{int(loose.sum())} non-orthonormal rotation matrices (worst: frame {t}, Frobenius "
            f"distance {dev[t]:.3g} > {ROTATION_WARN_TOL}); projected to SO(3)",
        )
    out[not_rot] = np.eye(3)
    return out, ~not_rot


_FRAME_NAME = re.compile(r"t?(\d+(?:\.\d*)?)$")


def parse_frame_times(names: np.ndarray, key: str, source: str | os.PathLike) -> np.ndarray:
    """Frame names such as ``t0003.033`` (or paths ending in them, or plain numbers) -> seconds (N,)."""
    names = np.asarray(names).reshape(-1)
    if names.dtype.kind in "fiu":
        return as_float(names, key, source)
    out = np.empty(len(names))
    for i, raw in enumerate(names):
        text = raw.decode() if isinstance(raw, bytes) else str(raw)
        m = _FRAME_NAME.search(Path(text.strip().rstrip("/")).name)
        if m is None:
            raise InputError(source, f"frame name {text!r} at index {i} is not like 't0003.033'", key)
        out[i] = float(m.group(1))
    return out


def frame_name(time_s: float) -> str:
    """BEHAVE-style frame name of a time: 3.0333 -> ``t0003.033``."""
    return f"t{time_s:08.3f}"


def frame_grid(times_s: np.ndarray, key: str, source: str | os.PathLike) -> tuple[float, np.ndarray, int]:
    """Place frame times on a regular grid.

    Args:
        times_s: (N,) frame times [s], increasing (names are rounded to ms, so not exactly regular).
    Returns:
        fps (from the whole span; rounded to an integer when within 1 %), index (N,) of each time on the grid from
        ``times_s[0]``, and the grid length T (frames missing from ``times_s`` are grid gaps).
    """
    times_s = np.asarray(times_s, float)
    if len(times_s) < 2:
        raise InputError(source, f"need at least 2 frames, got {len(times_s)}", key)
    dt = np.diff(times_s)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise InputError(
            source,
            f"frame times not strictly increasing at index {i + 1} ({times_s[i]:.4f} s then {times_s[i + 1]:.4f} s)",
            key,
        )
    steps = np.maximum(np.round(dt / np.median(dt)), 1.0)  # frame steps per gap (names are ms-rounded)
    fps = float(steps.sum() / (times_s[-1] - times_s[0]))
    if abs(fps - round(fps)) < 0.01 * fps:
        fps = float(round(fps))
    idx_f = (times_s - times_s[0]) * fps
    idx = np.round(idx_f).astype(np.int64)
    off = np.abs(idx_f - idx)
    if off.max() > 0.25:
        warn(source, key, f"irregular frame times (up to {off.max():.2f} frames off a {fps:g} fps grid)")
    if np.any(np.diff(idx) <= 0):
        i = int(np.argmax(np.diff(idx) <= 0))
        raise InputError(source, f"two frames fall on one {fps:g} fps slot (index {i + 1})", key)
    length = int(idx[-1]) + 1
    if length > 4 * len(times_s):
        raise InputError(
            source,
            f"frame times span {length} frames at {fps:g} fps but only {len(times_s)} "
            f"are present; the times look corrupt",
            key,
        )
    return fps, idx, length


def hold_missing(arr: np.ndarray, present: np.ndarray) -> np.ndarray:
    """Fill rows where ``present`` (T,) is False with the previous present row (the next at the start)."""
    present = np.asarray(present, bool)
    if present.all() or not present.any():
        return arr
    idx = np.arange(len(present))
    prev = np.maximum.accumulate(np.where(present, idx, -1))
    first = int(np.argmax(present))
    src = np.where(prev >= 0, prev, first)
    return arr[src]


def on_grid(values: np.ndarray, slots: np.ndarray, present: np.ndarray, length: int) -> np.ndarray:
    """Rows (N, ...) ``values`` placed at grid rows ``slots`` (N,) of a (length, ...) array; rows where
    ``present`` (length,) is False hold a present one (:func:`hold_missing`)."""
    out = np.zeros((length,) + values.shape[1:])
    out[slots] = values
    return hold_missing(out, present)


def text_value(value, default: str | None = None) -> str | None:
    """A 0-d/1-element array, bytes or str as str (None -> default)."""
    if value is None:
        return default
    arr = np.asarray(value)
    if arr.size == 0:
        return default
    item = arr.reshape(-1)[0] if arr.ndim else arr.item()
    return item.decode() if isinstance(item, bytes) else str(item)


def gender_value(value, source: str | os.PathLike, key: str = "gender") -> str:
    """Normalise a gender field to male / female / neutral (unknown text warns and gives neutral)."""
    text = (text_value(value, "neutral") or "neutral").strip().lower()
    if text not in ("male", "female", "neutral"):
        warn(source, key, f"unknown gender {text!r}; using 'neutral'")
        return "neutral"
    return text
