"""Per-frame contact, penetration and support terms (paper Sec. 4.2), from the object's SDF.

Distances are signed distances of human points to the object surface (negative inside; the dense
limit of "distance to the closest object vertex", see ``sdf.py``). With ``thr`` = 1 cm:

* a human point is *in contact* when ``sdf < thr`` (a point inside the object counts as touching);
  a frame has *hand contact* when any hand point is in contact;
* ContDist: for the points in contact in the GT frame, the mean of ``|sdf|`` of the same points in
  the reconstruction [cm]; hand points only (-h) or the whole body (-w); one value per frame that
  has such points;
* Pen: the deepest human point of the frame, ``max(0, -min sdf)`` [cm];
* support: the object is *on the ground* when its lowest point is below ``ground_contact_m``; it is
  *touching the human* when any human point is in contact; *unsupported* when neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.data.sequence import HOISequence
from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.geometry import ObjectModel
from repho_ros.metrics.sdf import to_template


@dataclass
class ContactFrames:
    """Per-frame results of one chunk of T' frames (see the module docstring).

    Attributes:
        hand_contact_gt, hand_contact_pred: (T',) bool.
        contdist_h_cm, contdist_w_cm: (T',) NaN where the GT frame has no (hand) point in contact.
        pen_cm: (T',) penetration depth of the reconstruction [cm], >= 0.
        human_touch_pred: (T',) bool, the reconstructed object touches the human.
    """

    hand_contact_gt: np.ndarray
    hand_contact_pred: np.ndarray
    contdist_h_cm: np.ndarray
    contdist_w_cm: np.ndarray
    pen_cm: np.ndarray
    human_touch_pred: np.ndarray


def _local(seq: HOISequence, frames: slice, pts: np.ndarray) -> np.ndarray:
    return to_template(pts, seq.obj.rot[frames], seq.obj.trans_m[frames], seq.obj.scale)


def contact_frames(
    gt: HOISequence,
    pred: HOISequence,
    frames: slice,
    body_gt: np.ndarray,
    body_pred: np.ndarray,
    is_hand: np.ndarray,
    model_gt: ObjectModel,
    model_pred: ObjectModel,
    cfg: MetricsConfig,
) -> ContactFrames:
    """Contact/penetration terms of frames ``frames``; body_gt, body_pred: (T', P, 3) posed points [m]."""
    thr = float(cfg.contact_thresh_m)
    t, p = body_gt.shape[:2]
    local_gt, local_pred = _local(gt, frames, body_gt), _local(pred, frames, body_pred)
    touch_gt = model_gt.sdf.below(local_gt.reshape(-1, 3), thr / gt.obj.scale).reshape(t, p)
    approx_pred = model_pred.sdf.interpolate(local_pred.reshape(-1, 3))
    touch_pred = model_pred.sdf.below(local_pred.reshape(-1, 3), thr / pred.obj.scale, approx_pred).reshape(t, p)
    depth_m = -pred.obj.scale * model_pred.sdf.frame_min(local_pred, approx_pred)
    # ContDist needs the exact reconstruction distance of every GT-contact point, near or far.
    dist_pred = np.zeros((t, p))
    if touch_gt.any():
        dist_pred[touch_gt] = pred.obj.scale * np.abs(model_pred.sdf.signed_distance(local_pred[touch_gt]))

    def mean_cm(sel: np.ndarray) -> np.ndarray:
        cnt = sel.sum(axis=1)
        tot = np.where(sel, dist_pred, 0.0).sum(axis=1)
        return np.where(cnt > 0, 100.0 * tot / np.maximum(cnt, 1), np.nan)

    hand = np.asarray(is_hand, bool)
    return ContactFrames(
        hand_contact_gt=touch_gt[:, hand].any(axis=1),
        hand_contact_pred=touch_pred[:, hand].any(axis=1),
        contdist_h_cm=mean_cm(touch_gt & hand[None, :]),
        contdist_w_cm=mean_cm(touch_gt),
        pen_cm=100.0 * depth_m,
        human_touch_pred=touch_pred.any(axis=1),
    )
