"""SR-B / SR-F (paper Sec. 4.2) and the object jerk.

* SR-B: 1 when every frame was rolled out successfully (no termination), else 0.
* SR-F: length of the longest run of consecutive successful frames / sequence length. Runs shorter
  than ``min_seconds`` (2 s; ``frames / fps < min_seconds``) are ignored, i.e. give 0 — except a run
  covering the whole sequence, which always counts (so a short, fully successful sequence has
  SR-B = SR-F = 1).
* ObjJerk: third finite difference of every object vertex position,
  ``|x[t+3] - 3 x[t+2] + 3 x[t+1] - x[t]| * fps^3`` [m/s^3], averaged over vertices; one value per
  4-frame stencil, attributed to its first frame ``t``.
"""

from __future__ import annotations

import numpy as np

from repho_ros.errors import InputError


def longest_run(mask: np.ndarray) -> tuple[int, int]:
    """(start, length) of the longest run of True in a (T,) mask; (0, 0) when there is none."""
    m = np.asarray(mask, bool)
    if not m.any():
        return 0, 0
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    i = int(np.argmax(stops - starts))
    return int(starts[i]), int(stops[i] - starts[i])


def counted_run_frames(valid_mask: np.ndarray, fps: float, min_seconds: float = 2.0) -> int:
    """Frames of the longest successful run that SR-F counts (0 when the run is too short)."""
    m = np.asarray(valid_mask, bool).reshape(-1)
    _, length = longest_run(m)
    if length == len(m) or length / float(fps) >= min_seconds - 1e-9:
        return length
    return 0


def success_rates(valid_mask: np.ndarray, fps: float, min_seconds: float = 2.0) -> dict[str, float]:
    """``{"SR-B": 0 or 1, "SR-F": ratio in [0, 1]}`` of a (T,) per-frame success mask."""
    m = np.asarray(valid_mask)
    if m.ndim != 1 or len(m) == 0:
        raise InputError("valid_mask", f"expected a non-empty (T,) mask, got shape {m.shape}")
    if not fps > 0:
        raise InputError("fps", f"fps must be positive, got {fps}")
    m = m.astype(bool)
    return {"SR-B": float(m.all()), "SR-F": counted_run_frames(m, fps, min_seconds) / len(m)}


def object_jerk(rot: np.ndarray, trans_m: np.ndarray, scale: float, vertices: np.ndarray, fps: float) -> np.ndarray:
    """Mean vertex jerk [m/s^3] per stencil.

    Args:
        rot: (T, 3, 3) world-from-object rotations; trans_m: (T, 3); scale: template scale.
        vertices: (V, 3) template vertices.
        fps: frame rate [Hz].
    Returns:
        (T - 3,) mean over vertices of the jerk norm for frames t..t+3 (empty when T < 4).
    """
    if len(rot) < 4:
        return np.zeros(0)
    d3r = rot[3:] - 3 * rot[2:-1] + 3 * rot[1:-2] - rot[:-3]
    d3t = trans_m[3:] - 3 * trans_m[2:-1] + 3 * trans_m[1:-2] - trans_m[:-3]
    out = np.empty(len(d3r))
    v = scale * np.asarray(vertices, np.float64)
    for s in range(0, len(d3r), 256):
        j = np.matmul(v[None], np.swapaxes(d3r[s : s + 256], 1, 2)) + d3t[s : s + 256, None, :]
        out[s : s + 256] = np.linalg.norm(j, axis=-1).mean(axis=1)
    return out * float(fps) ** 3
