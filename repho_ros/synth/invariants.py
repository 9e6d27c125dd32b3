"""The physical invariants a generated ground-truth sequence must meet, measured geometrically.

Used by the generator to pick a variant of a motion that passes, and by the tests. All lengths [m].
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.geometry import BodySurface
from repho_ros.data.sequence import HOISequence
from repho_ros.synth.contacts import body_points, default_surface, object_sdf

#: Limits from the issue: hand contact while holding, human-object penetration, object on the floor
#: when not held, foot slide while planted; and no body part through the floor [m].
LIMITS = {
    "hand_gap_m": 0.01,
    "penetration_m": 0.01,
    "floor_error_m": 0.005,
    "foot_slide_m": 0.02,
    "body_below_floor_m": 0.01,
}
#: A foot whose lowest point is below this height counts as planted [m].
PLANTED_Z_M = 0.002
_FEET = ((7, 10), (8, 11))


def mask_of(segments: list, num_frames: int) -> np.ndarray:
    """(T,) bool from ``[[start, stop), ...]`` frame runs."""
    m = np.zeros(num_frames, bool)
    for a, b in segments:
        m[int(a) : int(b)] = True
    return m


def foot_slide(points_m: np.ndarray, joint: np.ndarray) -> tuple[float, float]:
    """Largest horizontal drift [m] of a foot within one planted run, and the lowest foot point [m].

    Args:
        points_m: (T, P, 3) body surface points of consecutive frames; joint: (P,) their joints.
    """
    slide, lowest = 0.0, np.inf
    for foot in _FEET:
        sel = np.isin(joint, foot)
        pts = points_m[:, sel]
        z = pts[..., 2].min(axis=1)
        lowest = min(lowest, float(z.min()))
        planted = np.concatenate([[0], (z < PLANTED_Z_M).astype(int), [0]])
        edges = np.nonzero(np.diff(planted))[0]
        for a, b in zip(edges[::2], edges[1::2]):
            c = pts[a:b, :, :2].mean(axis=1)
            slide = max(slide, float(np.linalg.norm(c - c[0], axis=1).max()))
    return slide, lowest


def measure(seq: HOISequence, stride: int = 1, surface: BodySurface | None = None) -> dict:
    """Invariant measurements of a generated sequence (uses ``hold_segments`` / ``support_segments``).

    Returns a dict: ``penetration_m`` (deepest body point inside the object over all frames),
    ``hand_gap_m`` (worst over holding frames of the nearer-of-each-hand's surface distance, counted
    per hand among the meta's ``hold_hands`` (default both; 0 = left, 1 = right); inside counts as 0),
    ``floor_error_m`` (worst |lowest object point| while supported),
    ``foot_slide_m``, ``lowest_foot_m`` (lowest foot point, should be ~0) and ``body_below_floor_m``.
    Frames are subsampled by ``stride`` except for the foot slide, which needs consecutive frames.
    """
    surface = surface or default_surface()
    t = seq.num_frames
    idx = np.arange(0, t, max(1, int(stride)))
    pts_all = body_points(seq, None, surface)
    sdf = object_sdf(seq.obj, pts_all[idx], idx)
    hold = mask_of(seq.meta.get("hold_segments", []), t)[idx]
    support = mask_of(seq.meta.get("support_segments", []), t)
    hands = [np.isin(surface.joint, (20,) + tuple(range(22, 37))), np.isin(surface.joint, (21,) + tuple(range(37, 52)))]
    holders = [hands[int(k)] for k in seq.meta.get("hold_hands", (0, 1))]
    gaps = np.stack([np.maximum(sdf[:, h].min(axis=1), 0.0) for h in holders], -1)
    lowz = seq.obj.vertices()[..., 2].min(axis=1)
    slide, lowest = foot_slide(pts_all, surface.joint)
    return {
        "penetration_m": float(np.maximum(0.0, -sdf.min())),
        "hand_gap_m": float(gaps[hold].max()) if hold.any() else 0.0,
        "floor_error_m": float(np.abs(lowz[support]).max()) if support.any() else 0.0,
        "foot_slide_m": slide,
        "lowest_foot_m": lowest,
        "body_below_floor_m": float(max(0.0, -pts_all[..., 2].min())),
    }


def passes(report: dict, margin: float = 0.8, reach_error_m: float = 0.0) -> bool:
    """True when every limited measurement is below ``margin`` times its limit and the IK reached
    every target (``reach_error_m`` from the sequence meta below 1 mm)."""
    return reach_error_m < 1e-3 and all(report[k] < margin * v for k, v in LIMITS.items())


def badness(report: dict, reach_error_m: float = 0.0) -> float:
    """How far past the limits a report is (0 when within them), for choosing the best variant."""
    return float(sum(max(0.0, report[k] / v - 0.8) for k, v in LIMITS.items()) + 100.0 * reach_error_m)
