"""Early-termination rules (InterMimic's), pure functions over N worlds; switches in TerminationConfig."""

from __future__ import annotations

import numpy as np

from repho_ros.sim.config import TerminationConfig
from repho_ros.sim.kinematics import norm_last
from repho_ros.sim.rewards import interaction_weights

RULES = ("root_height", "body_error", "object_error", "interaction", "contact_loss")


def root_too_low(root_z_m: np.ndarray, cfg: TerminationConfig) -> np.ndarray:
    """Pelvis height (N,) [m] below ``min_root_height_m`` -> (N,) bool."""
    return root_z_m < cfg.min_root_height_m


def body_error_too_large(pos: np.ndarray, pos_ref: np.ndarray, cfg: TerminationConfig) -> np.ndarray:
    """Mean key-body distance of (N, B, 3) vs reference above ``max_body_error_m`` -> (N,) bool."""
    return norm_last(pos - pos_ref).mean(-1) > cfg.max_body_error_m


def object_error_too_large(points: np.ndarray, points_ref: np.ndarray, cfg: TerminationConfig) -> np.ndarray:
    """Mean distance of object surface points (N, P, 3) vs reference above ``max_object_error_m`` -> (N,) bool."""
    return norm_last(points - points_ref).mean(-1) > cfg.max_object_error_m


def interaction_ratio(
    d: np.ndarray,
    d_ref: np.ndarray,
    min_sq_m2: float,
    floor_m: float,
    w_ref: np.ndarray | None = None,
    den_ref: np.ndarray | None = None,
) -> np.ndarray:
    """Deviation ratio (N,) of joint-object vectors d (N, J, 3) from d_ref.

    ``sum_j w_j |d_j - d_ref_j| / max(sum_j w_j |d_ref_j|, floor_m)`` with the reference weights
    ``w = 1 / max(|d_ref|^2, min_sq_m2)`` normalised: with a hand 2 cm from the object in the reference,
    the ratio passes 2 when the weighted deviation passes 2 * floor_m. ``w_ref`` (N, J) and ``den_ref``
    (N,): the reference weights and ``sum_j w_j |d_ref_j|`` if already known (they depend on the
    reference alone, see :func:`reference_terms`).
    """
    if w_ref is None or den_ref is None:
        w_ref, den_ref = reference_terms(d_ref, min_sq_m2)
    num = (w_ref * norm_last(d - d_ref)).sum(-1)
    return num / np.maximum(den_ref, floor_m)


def reference_terms(d_ref: np.ndarray, min_sq_m2: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference side of :func:`interaction_ratio` for d_ref (..., J, 3): weights (..., J) and
    ``sum_j w_j |d_ref_j|`` (...) [m]."""
    w = interaction_weights(d_ref, min_sq_m2)
    return w, (w * norm_last(d_ref)).sum(-1)


def update_contact_loss(steps_lost: np.ndarray, c: np.ndarray, c_ref: np.ndarray) -> np.ndarray:
    """Consecutive steps (N,) in which some hand with reference contact (c_ref (N, 2)) has none (c)."""
    missing = ((c_ref > 0.5) & (c < 0.5)).any(-1)
    return np.where(missing, steps_lost + 1, 0)


def evaluate(
    cfg: TerminationConfig,
    root_z_m,
    body_pos,
    body_pos_ref,
    obj_points,
    obj_points_ref,
    d,
    d_ref,
    steps_lost,
    interaction_min_sq_m2: float = 0.01,
    d_ref_terms=None,
) -> dict[str, np.ndarray]:
    """Each enabled rule's (N,) bool flags, keyed by :data:`RULES` (disabled rules are all False).

    ``d_ref_terms``: optional ``reference_terms(d_ref, interaction_min_sq_m2)`` of these rows.
    """
    w_ref, den_ref = d_ref_terms if d_ref_terms is not None else (None, None)
    n = np.shape(root_z_m)[0]
    off = np.zeros(n, bool)
    out = {
        "root_height": root_too_low(root_z_m, cfg) if cfg.root_height else off,
        "body_error": body_error_too_large(body_pos, body_pos_ref, cfg) if cfg.body_error else off,
        "object_error": object_error_too_large(obj_points, obj_points_ref, cfg) if cfg.object_error else off,
        "interaction": (
            interaction_ratio(d, d_ref, interaction_min_sq_m2, cfg.interaction_floor_m, w_ref, den_ref)
            > cfg.max_interaction_ratio
        )
        if cfg.interaction
        else off,
        "contact_loss": (np.asarray(steps_lost) > cfg.max_contact_loss_steps) if cfg.contact_loss else off,
    }
    return out
