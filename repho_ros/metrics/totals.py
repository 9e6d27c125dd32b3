"""Reducing per-frame terms to the paper's numbers, for one sequence or pooled over many.

Each metric is a mean over its own items; pooling sequences adds the sums and the counts, so a data
set's number is the frame-weighted mean over all its sequences' frames:

============ ============================================= =========================================
key          items (within the evaluated frames)           value
============ ============================================= =========================================
CD-H, CD-O   evaluated frames                              mean Chamfer distance [cm]
ContRate-h   frames with GT hand contact                   fraction with reconstructed hand contact
ContDist-h   frames with a GT hand point in contact        mean contact distance [cm]
ContDist-w   frames with any GT body point in contact      mean contact distance [cm]
Pen          frames whose depth exceeds ``pen_min_m``      mean depth [cm]; 0.0 when no frame does
ObjFloat     frames whose GT object is off the ground      fraction with an unsupported object
ObjJerk      4-frame stencils wholly inside the evaluation mean vertex jerk [m/s^3]
SR-B         sequences                                     fraction rolled out without failure
SR-F         all frames of the sequences                   counted longest-run frames / frames
IntKeep      frames where the GT or the output object      fraction where the reconstruction keeps
             is held up or moves                           the interaction (``metrics/interaction.py``)
============ ============================================= =========================================

A value is ``None`` when it has no items (e.g. ContRate-h without GT hand contact). The evaluated
frames are ``alignable & frame_mask``; SR-B / SR-F always use the reconstruction's whole success mask.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repho_ros.errors import InputError
from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.frames import FrameMetrics
from repho_ros.metrics.success import counted_run_frames

#: The metric keys: the paper's, in its order (Table 1 then the success rates), then IntKeep.
METRIC_KEYS = (
    "CD-H",
    "CD-O",
    "ContRate-h",
    "ContDist-h",
    "ContDist-w",
    "Pen",
    "ObjFloat",
    "ObjJerk",
    "SR-B",
    "SR-F",
    "IntKeep",
)
_MEAN_KEYS = METRIC_KEYS[:8] + ("IntKeep",)


@dataclass
class MetricTotals:
    """Sums and counts of every metric; ``+`` pools sequences, :meth:`result` gives the numbers."""

    sums: dict = field(default_factory=lambda: {k: 0.0 for k in _MEAN_KEYS})
    counts: dict = field(default_factory=lambda: {k: 0 for k in _MEAN_KEYS})
    evaluated_frames: int = 0
    sequences: int = 0
    full_successes: int = 0
    counted_run_frames: int = 0
    total_frames: int = 0

    def __add__(self, other: MetricTotals) -> MetricTotals:
        return MetricTotals(
            {k: self.sums[k] + other.sums[k] for k in _MEAN_KEYS},
            {k: self.counts[k] + other.counts[k] for k in _MEAN_KEYS},
            self.evaluated_frames + other.evaluated_frames,
            self.sequences + other.sequences,
            self.full_successes + other.full_successes,
            self.counted_run_frames + other.counted_run_frames,
            self.total_frames + other.total_frames,
        )

    def result(self) -> dict:
        """``{key: float | None}`` for every key of :data:`METRIC_KEYS`."""
        out: dict = {}
        for k in _MEAN_KEYS:
            count = self.counts.get(k, 0)  # totals written before a key existed have none of it
            out[k] = self.sums[k] / count if count else None
        if out["Pen"] is None and self.evaluated_frames:
            out["Pen"] = 0.0
        out["SR-B"] = self.full_successes / self.sequences if self.sequences else None
        out["SR-F"] = self.counted_run_frames / self.total_frames if self.total_frames else None
        return {k: out[k] for k in METRIC_KEYS}


def _check_mask(mask, num_frames: int) -> np.ndarray:
    m = np.asarray(mask)
    if m.shape != (num_frames,):
        raise InputError("frame_mask", f"expected shape ({num_frames},), got {m.shape}")
    if m.dtype != bool and not np.isin(m, (0, 1)).all():
        raise InputError("frame_mask", "expected booleans (or 0/1)")
    return m.astype(bool)


def totals_from_frames(
    fm: FrameMetrics, frame_mask: np.ndarray | None = None, cfg: MetricsConfig | None = None
) -> MetricTotals:
    """Reduce one sequence's per-frame terms over ``alignable & frame_mask``."""
    cfg = cfg or MetricsConfig()
    ev = fm.alignable.copy()
    if frame_mask is not None:
        ev &= _check_mask(frame_mask, fm.num_frames)
    tot = MetricTotals()

    def add(key: str, values: np.ndarray, sel: np.ndarray) -> None:
        sel = sel & np.isfinite(values)
        tot.sums[key] += float(values[sel].sum())
        tot.counts[key] += int(sel.sum())

    add("CD-H", fm.cd_h_cm, ev)
    add("CD-O", fm.cd_o_cm, ev)
    add("ContRate-h", fm.hand_contact_pred.astype(float), ev & fm.hand_contact_gt)
    add("ContDist-h", fm.contdist_h_cm, ev)
    add("ContDist-w", fm.contdist_w_cm, ev)
    add("Pen", fm.pen_cm, ev & (fm.pen_cm > 100.0 * cfg.pen_min_m))
    add("ObjFloat", fm.obj_unsupported.astype(float), ev & fm.obj_air_gt)
    add("IntKeep", fm.interaction_kept.astype(float), ev & fm.interacting)
    if len(fm.jerk):
        stencil = ev[:-3] & ev[1:-2] & ev[2:-1] & ev[3:]
        add("ObjJerk", fm.jerk, stencil)
    tot.evaluated_frames = int(ev.sum())
    tot.sequences = 1
    tot.full_successes = int(fm.pred_valid.all())
    tot.counted_run_frames = counted_run_frames(fm.pred_valid, fm.fps, cfg.sr_min_seconds)
    tot.total_frames = fm.num_frames
    return tot
