"""Early-termination rules, pure functions over N worlds; switches in TerminationConfig.

The first five (:data:`STEP_RULES`) are InterMimic's and run inside the step's outcome (kernel and numpy
backends). ``object_kept`` judges the object by what the input reference does with it: while the
reference holds it up (:func:`held_up_frames`), the simulated object must be off the floor and near the
reference's (:func:`object_not_kept`). Without it a policy may survive by leaving a lifted object behind,
since a box left on the floor stays within InterMimic's 0.5 m mean point error of a lift of 20-30 cm.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho_ros.sim.config import TerminationConfig
from repho_ros.sim.kinematics import norm_last
from repho_ros.sim.rewards import interaction_weights

#: The rules the step's outcome computes (kernel and numpy backends), in their flag columns' order.
STEP_RULES = ("root_height", "body_error", "object_error", "interaction", "contact_loss")
#: Every rule, in the order of ``TrackingEnv.last_rule_flags``' columns.
RULES = STEP_RULES + ("object_kept",)
#: The follow tolerance grows by this many robust standard deviations of the reference object's jitter.
FOLLOW_NOISE_STDS = 3.0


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


def held_up_frames(clearance_m: np.ndarray, fps: float, cfg: TerminationConfig) -> np.ndarray:
    """(T,) bool: the frames where the reference holds the object up, from its lowest point's height above
    the floor (T,) [m] in forward time.

    A frame is held up inside a spell of frames with ``clearance_m > cfg.lift_clearance_m``, at least
    ``cfg.lift_margin_s`` from both ends of the spell (a pick-up or put-down is judged by the other
    rules); a spell shorter than twice the margin holds none.
    """
    up = np.asarray(clearance_m, np.float64) > cfg.lift_clearance_m
    margin = int(round(cfg.lift_margin_s * float(fps)))
    out = np.zeros_like(up)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], up.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start > 2 * margin:
            out[start + margin : stop - margin] = True
    return out


def follow_tolerance_m(obj_pos_m: np.ndarray, held: np.ndarray, fps: float, cfg: TerminationConfig) -> float:
    """How far [m] the simulated object's centre may be from the reference's while held up:
    ``cfg.object_follow_m`` plus :data:`FOLLOW_NOISE_STDS` robust standard deviations (1.4826 x the
    median absolute deviation) of the reference centre's jitter about its 0.1 s Gaussian smoothing over the
    held-up frames, so a noisier reconstruction is given more room. ``obj_pos_m`` (T, 3), ``held`` (T,)."""
    held = np.asarray(held, bool)
    if held.sum() < 3:
        return float(cfg.object_follow_m)
    pos = np.asarray(obj_pos_m, np.float64)
    residual = np.linalg.norm(pos - gaussian_filter1d(pos, 0.1 * float(fps), axis=0, mode="nearest"), axis=1)
    r = residual[held]
    robust_std = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return float(cfg.object_follow_m) + FOLLOW_NOISE_STDS * robust_std


def object_not_kept(
    held: np.ndarray, obj_on_floor: np.ndarray, obj_pos_m: np.ndarray, ref_obj_pos_m: np.ndarray, tol_m: float
) -> np.ndarray:
    """(N,) bool: worlds at a held-up reference frame (``held`` (N,) bool) whose object touches the floor
    (``obj_on_floor`` (N,)) or whose centre (N, 3) is farther than ``tol_m`` [m] from the reference's (N, 3)."""
    far = norm_last(np.asarray(obj_pos_m) - np.asarray(ref_obj_pos_m)) > tol_m
    return np.asarray(held, bool) & ((np.asarray(obj_on_floor) > 0.5) | far)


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
    """Each enabled rule of :data:`STEP_RULES`: (N,) bool flags (disabled rules are all False).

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
