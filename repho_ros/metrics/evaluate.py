"""``evaluate(gt, pred)``: the paper's metric suite for one reconstruction of one sequence."""

from __future__ import annotations

import numpy as np

from repho_ros.data.sequence import HOISequence
from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.frames import compute_frame_metrics
from repho_ros.metrics.totals import totals_from_frames


def evaluate(
    gt: HOISequence, pred: HOISequence, cfg: MetricsConfig | None = None, frame_mask: np.ndarray | None = None
) -> dict:
    """Metrics of ``pred`` against ``gt``.

    Args:
        gt: ground truth (its ``valid`` marks registered frames).
        pred: reconstruction with the same frame count and fps (its ``valid`` is its success mask).
        cfg: thresholds and sample counts (paper defaults).
        frame_mask: optional (T,) bool; the 3D metrics use ``gt.valid & pred.valid & frame_mask``
            (e.g. the intersection with another method's successful frames).
    Returns:
        ``{"CD-H", "CD-O", "ContRate-h", "ContDist-h", "ContDist-w", "Pen", "ObjFloat", "ObjJerk",
        "SR-B", "SR-F"}`` -> float or None (undefined); cm, ratios in [0, 1], m/s^3.
    Raises:
        InputError: mismatched frame counts/fps, a bad mask, or an open object mesh.
    """
    cfg = cfg or MetricsConfig()
    return totals_from_frames(compute_frame_metrics(gt, pred, cfg), frame_mask, cfg).result()
