"""Chamfer distance as VisTracker computes it: the sum of the two directional mean nearest-neighbour
distances between point sets, x100 to cm.

``CD(A, B) = mean_a min_b |a - b| + mean_b min_a |b - a|``.

Object point sets are the same template samples under two similarity poses, so their nearest
neighbours are found in the template frame with one KD-tree per template (distances scale with the
pose's scale factor); body point sets get a KD-tree per frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def chamfer_cm(a: np.ndarray, b: np.ndarray) -> float:
    """Chamfer distance [cm] between point sets a (N, 3) and b (M, 3) in metres."""
    da, _ = cKDTree(b).query(a)
    db, _ = cKDTree(a).query(b)
    return 100.0 * float(da.mean() + db.mean())


def _to_template(points: np.ndarray, scale: float, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Inverse of ``x -> scale * rot @ p + trans`` for points (N, 3)."""
    return ((points - trans) @ rot) / scale


def posed_chamfer_cm(points_a: np.ndarray, tree_a: cKDTree, pose_a: tuple, points_b: np.ndarray, tree_b: cKDTree,
                     pose_b: tuple) -> float:
    """Chamfer distance [cm] between two posed template sample sets.

    Args:
        points_a, points_b: (N, 3) / (M, 3) template samples; tree_a, tree_b: their KD-trees.
        pose_a, pose_b: (scale, rot (3, 3), trans (3,)) world-from-template similarity [m].
    """
    sa, ra, ta = pose_a
    sb, rb, tb = pose_b
    world_a = sa * points_a @ ra.T + ta
    world_b = sb * points_b @ rb.T + tb
    d_ab, _ = tree_b.query(_to_template(world_a, sb, rb, tb))
    d_ba, _ = tree_a.query(_to_template(world_b, sa, ra, ta))
    return 100.0 * float(sb * d_ab.mean() + sa * d_ba.mean())
