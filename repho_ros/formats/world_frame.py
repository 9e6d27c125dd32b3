"""Estimate gravity and the floor of a sequence given in a camera frame, and map it into the world.

Real reconstructions (VisTracker, BEHAVE, InterCap) live in the Kinect colour camera frame
(OpenCV: x right, y down, z forward) and the camera is tilted, so gravity is not axis aligned.
The floor is found from the feet: over the sequence, the soles of the feet that touch the floor
all lie on one plane. Per frame and foot the corners of the built-in foot boxes (heel and toe,
``repho_ros.body.geometry``) within ``sole_band_m`` of that foot's lowest corner form its sole;
feet whose sole is within ``contact_band_m`` of the lowest level seen over the sequence are on
the floor. A plane fitted to those sole points (a few rounds, trimming outliers) gives the up
direction and the floor height. The body's own up direction (ankles -> head) starts the fit,
decides which side of the plane is up and, weakly weighted, fixes directions the floor points
cannot (e.g. a person standing still on one foot).

World frame built from the fit: +Z = up, the floor is z = 0, +X = the camera's x axis laid flat
(so the camera looks along +Y), origin on the floor below the first valid frame's pelvis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repho_ros.body.geometry import build_shapes
from repho_ros.body.skeleton import Skeleton
from repho_ros.config import doc_field
from repho_ros.data.sequence import WORLD_CONVENTION, HOISequence
from repho_ros.errors import InputError
from repho_ros.formats.transform import rigid, transform_sequence

_FOOT_BODIES = ((7, 10), (8, 11))  # (ankle, toes) of the left and right foot
_HEAD, _ANKLES = 15, (7, 8)


@dataclass
class WorldFrameConfig:
    """Settings of the floor / up-direction estimate."""

    sole_band_m: float = doc_field(0.015, "per frame, foot-box corners this close above a foot's lowest "
                                          "corner form its sole [m]")
    contact_band_m: float = doc_field(0.03, "a sole this close above the lowest sole level of the sequence "
                                            "counts as standing on the floor [m]")
    low_quantile: float = doc_field(0.05, "quantile of the per-frame sole heights taken as the lowest level")
    prior_weight_m2: float = doc_field(1e-4, "weight of the body up direction in the plane fit (as a variance, "
                                             "[m^2]); only matters where the floor points are degenerate")
    between_frame_weight: float = doc_field(0.25, "weight in [0, 1] of the spread between frames in the plane "
                                                 "fit (1: plain fit over all frames; lower trusts each frame's "
                                                 "foot layout more than the body's path)")
    trim_sigmas: float = doc_field(3.0, "floor points beyond this many robust sigmas off the plane are dropped")
    min_trim_m: float = doc_field(0.005, "never drop floor points closer to the plane than this [m]")
    iterations: int = doc_field(4, "rounds of select points -> fit plane -> trim")
    origin: str = doc_field("first_pelvis", "world origin on the floor below: first_pelvis, mean_pelvis or camera")


@dataclass
class FloorFit:
    """The estimated floor, in the source frame.

    Attributes:
        up: (3,) unit up direction (against gravity).
        floor_height_m: floor plane ``{x : up . x = floor_height_m}``; the source origin (the camera)
            is ``-floor_height_m`` above the floor.
        residual_m: RMS distance of the used sole points to the plane [m].
        num_points: sole points used in the final fit.
        spread_m: (2,) RMS extent of those points along the plane's two in-plane axes [m].
        body_up: (3,) the body's mean up direction (the prior).
    """

    up: np.ndarray
    floor_height_m: float
    residual_m: float
    num_points: int
    spread_m: np.ndarray
    body_up: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _foot_corners(skel: Skeleton) -> list[list[tuple[int, np.ndarray]]]:
    """Per foot, (body, (8, 3) local corners) of its boxes."""
    boxes = {s.body: s for s in build_shapes(skel) if s.kind == "box"}
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    out = []
    for bodies in _FOOT_BODIES:
        out.append([(b, np.asarray(boxes[b].p0) + signs * np.asarray(boxes[b].size)) for b in bodies])
    return out


def _sole_points(seq: HOISequence, skel: Skeleton, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Foot-box corners (F, 2, 16, 3) of the chosen frames, body up directions (F, 3), pelvis (F, 3)."""
    pos, rot = skel.forward_kinematics(seq.human.pose_aa[frames], seq.human.trans_m[frames])
    feet = []
    for foot in _foot_corners(skel):
        pts = [np.einsum("fij,cj->fci", rot[:, b], corners) + pos[:, b, None, :] for b, corners in foot]
        feet.append(np.concatenate(pts, axis=1))
    body_up = pos[:, _HEAD] - pos[:, list(_ANKLES)].mean(axis=1)
    return np.stack(feet, axis=1), body_up, pos[:, 0]


def _fit_plane(points: np.ndarray, frame: np.ndarray, prior: np.ndarray, weight: float,
               between: float) -> tuple[np.ndarray, float]:
    """Unit normal (3,) (towards ``prior``) and offset of the plane best fitting ``points`` (N, 3).

    The scatter is split into the part within each frame (``frame`` (N,) ids) and the part between
    the frames' means; ``between`` in [0, 1] weighs the latter (1: an ordinary plane fit; 0: only
    the feet's layout within each frame counts, immune to per-frame translation errors).
    """
    centre = points.mean(axis=0)
    ids, inv, counts = np.unique(frame, return_inverse=True, return_counts=True)
    means = np.zeros((len(ids), 3))
    np.add.at(means, inv, points)
    means /= counts[:, None]
    within = points - means[inv]
    across = (means - centre) * np.sqrt(counts)[:, None]
    cov = (within.T @ within + between * across.T @ across) / len(points)
    cov = cov + weight * (np.eye(3) - np.outer(prior, prior))
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, 0]
    if n @ prior < 0:
        n = -n
    return n, float(n @ centre)


def fit_floor(seq: HOISequence, cfg: WorldFrameConfig | None = None, skeleton: Skeleton | None = None,
              source: str = "<sequence>") -> FloorFit:
    """Estimate the up direction and floor height of ``seq`` (any frame) from its feet.

    Uses the valid frames (all frames if none is valid). Raises :class:`InputError` naming
    ``source`` when no frame has a foot near the floor level or the body has no clear up direction.
    """
    cfg = cfg or WorldFrameConfig()
    skel = skeleton or Skeleton.mean_shape()
    frames = np.flatnonzero(np.asarray(seq.valid, bool))
    if len(frames) == 0:
        frames = np.arange(seq.num_frames)
    corners, body_up, _ = _sole_points(seq, skel, frames)
    mean_up = body_up.mean(axis=0)
    if np.linalg.norm(mean_up) < 0.2:
        raise InputError(source, "cannot tell up from down: the body's head-to-ankle direction averages to "
                                 f"{np.linalg.norm(mean_up):.2f} m over the sequence", "human")
    prior = mean_up / np.linalg.norm(mean_up)
    up = prior
    flat = corners.reshape(-1, 3)
    frame_id = np.repeat(np.arange(len(frames)), corners.shape[1] * corners.shape[2])
    keep = np.ones(len(flat), bool)
    height = 0.0
    for _ in range(max(1, cfg.iterations)):
        h = corners @ up  # (F, 2, 16)
        foot_min = h.min(axis=2)
        level = np.quantile(foot_min, cfg.low_quantile)
        on_floor = foot_min < level + cfg.contact_band_m
        sole = (h - foot_min[..., None] < cfg.sole_band_m) & on_floor[..., None]
        sel = sole.reshape(-1) & keep
        if sel.sum() < 3:
            raise InputError(source, "too few foot points near the floor to fit a plane", "human")
        up, height = _fit_plane(flat[sel], frame_id[sel], prior, cfg.prior_weight_m2, cfg.between_frame_weight)
        resid = flat @ up - height
        mad = 1.4826 * np.median(np.abs(resid[sel]))
        keep = (np.abs(resid) <= max(cfg.trim_sigmas * mad, cfg.min_trim_m)) | ~sel
    pts = flat[sel]
    resid = pts @ up - height
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    spread = np.sqrt(np.mean(((pts - pts.mean(axis=0)) @ vt[:2].T) ** 2, axis=0))
    return FloorFit(up, height, float(np.sqrt(np.mean(resid**2))), int(len(pts)), spread, prior)


def world_from_floor(fit: FloorFit, origin_src: np.ndarray) -> np.ndarray:
    """(4, 4) world-from-source transform: z = ``fit.up``, x = source x laid flat, origin on the floor
    below ``origin_src`` (3,)."""
    z = fit.up / np.linalg.norm(fit.up)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-3:  # camera x points along gravity: use its z axis instead
        x = np.array([0.0, 0.0, 1.0]) - z[2] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z])  # rows: world axes in source coordinates
    o = np.asarray(origin_src, float)
    o = o - (z @ o - fit.floor_height_m) * z
    return rigid(rot, -rot @ o)


def estimate_world_frame(seq: HOISequence, cfg: WorldFrameConfig | None = None, skeleton: Skeleton | None = None,
                         source: str = "<sequence>") -> HOISequence:
    """Map a sequence given in a camera (source) frame into the project world (Z up, floor z = 0).

    Args:
        seq: sequence in the source frame (its ``world_from_source`` is normally identity).
        cfg: estimate settings.
        skeleton: body used for the feet (default: the built-in mean shape).
        source: file name for error messages.
    Returns:
        A new sequence in the world; ``world_from_source`` holds the estimated transform (composed
        with the input's), ``meta['world_frame']`` the fit (up in the source, floor height, residual).
    """
    cfg = cfg or WorldFrameConfig()
    skel = skeleton or Skeleton.mean_shape()
    fit = fit_floor(seq, cfg, skel, source)
    valid = np.flatnonzero(np.asarray(seq.valid, bool))
    valid = valid if len(valid) else np.arange(seq.num_frames)
    pelvis = seq.human.trans_m[valid] + skel.pelvis_rest_m
    if cfg.origin == "first_pelvis":
        origin = pelvis[0]
    elif cfg.origin == "mean_pelvis":
        origin = pelvis.mean(axis=0)
    elif cfg.origin == "camera":
        origin = np.zeros(3)
    else:
        raise InputError("WorldFrameConfig", f"unknown origin {cfg.origin!r}; use first_pelvis, mean_pelvis or "
                                             "camera", "origin")
    mat = world_from_floor(fit, origin)
    out = transform_sequence(seq, mat, skel, convention=WORLD_CONVENTION)
    out.meta = dict(out.meta)
    out.meta["world_frame"] = {
        "method": "feet_floor_plane", "up_in_source": [float(v) for v in fit.up],
        "floor_height_m": fit.floor_height_m, "residual_m": fit.residual_m, "num_points": fit.num_points,
        "spread_m": [float(v) for v in fit.spread_m], "origin": cfg.origin,
    }
    return out
