"""IntKeep: whether the reconstruction's object does what the person did with it.

A reconstruction can keep its frames valid (SR-F) while the object is left behind: a box that tips
over and stays on the floor while the person lifts empty hands is within InterMimic's 0.5 m object
error of a 25 cm lift. IntKeep is the share of the ground truth's *interaction frames* in which the
reconstruction keeps the interaction:

* interaction frames: the GT object is held up (its lowest point higher than
  ``MetricsConfig.interaction_lift_m``) or moves (its centre faster than ``interaction_speed_mps``,
  central differences): lifted, carried, pushed or dragged; and the frames where the reconstruction's
  object is held up or moves (a box knocked over after it was put down moves while the GT's rests);
* kept: the reconstructed object is in the same support state (not on the floor, lowest point below
  ``ground_contact_m``, while the GT's is held up; not held up while the GT's is on the floor) and its
  centre is within ``interaction_keep_m`` of the GT's (world frame, no alignment).
"""

from __future__ import annotations

import numpy as np


def interaction_frames(lowest_z_m: np.ndarray, centre_m: np.ndarray, fps: float, cfg) -> np.ndarray:
    """(T,) bool: an object is held up or moving. ``lowest_z_m`` (T,) [m], ``centre_m`` (T, 3) [m]."""
    centre = np.asarray(centre_m, np.float64)
    speed = np.zeros(len(centre))
    if len(centre) >= 3:
        speed[1:-1] = np.linalg.norm(centre[2:] - centre[:-2], axis=1) * float(fps) / 2.0
    return (np.asarray(lowest_z_m) > cfg.interaction_lift_m) | (speed > cfg.interaction_speed_mps)


def kept_frames(
    gt_lowest_z_m: np.ndarray, pred_lowest_z_m: np.ndarray, gt_centre_m: np.ndarray, pred_centre_m: np.ndarray, cfg
) -> np.ndarray:
    """(T,) bool: the reconstruction's object is in the GT's support state and near its centre (see above)."""
    gt_up = np.asarray(gt_lowest_z_m) > cfg.interaction_lift_m
    gt_down = np.asarray(gt_lowest_z_m) <= cfg.ground_contact_m
    pred_up = np.asarray(pred_lowest_z_m) > cfg.interaction_lift_m
    pred_down = np.asarray(pred_lowest_z_m) <= cfg.ground_contact_m
    same_support = ~(gt_up & pred_down) & ~(gt_down & pred_up)
    near = np.linalg.norm(np.asarray(pred_centre_m) - np.asarray(gt_centre_m), axis=1) <= cfg.interaction_keep_m
    return same_support & near
