"""Estimate gravity and the floor of a sequence given in a camera frame, and map it into the world.

Real reconstructions (VisTracker, BEHAVE, InterCap) live in the Kinect colour camera frame
(OpenCV: x right, y down, z forward) and the camera is tilted, so gravity is not axis aligned.

Up is fused from cues, each weighted by how far it can be trusted (:mod:`world_cues`): the soles of
planted feet (static, low, not lifted), the floor plane through the places the feet plant, the
body's vertical in upright frames, the bottom face of the object resting on the floor, and the prior
that a Kinect has small roll. A robust (Huber-weighted) fusion down-weights a cue that disagrees with
the others; the fused estimate carries a confidence, and a low confidence or a disagreement warns
once, naming the file.

The floor follows the built-in skeleton's feet: it is the median over frames of the lowest sole
corner of the feet on the floor (bottom faces of the foot boxes, ``repho_ros.body.geometry``), taken
in upright frames when there are enough of them, so the simulated humanoid stands on it in the
frames that start most clips.
A subject whose legs differ from the built-in skeleton has its true floor elsewhere by that
difference; the object cue and the feet agree on up regardless.

World frame built from the fit: +Z = up, the floor is z = 0, +X = the camera's x axis laid flat
(so the camera looks along +Y), origin on the floor below the first valid frame's pelvis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.config import doc_field
from repho_ros.data.sequence import WORLD_CONVENTION, HOISequence
from repho_ros.errors import InputError
from repho_ros.formats.checks import warn
from repho_ros.formats.transform import rigid, transform_sequence
from repho_ros.formats.world_cues import (
    Cue,
    body_cue,
    direction_cue,
    feet_cue,
    foot_plane_cue,
    foot_samples,
    planted_feet,
    roll_cue,
)
from repho_ros.formats.world_object import object_cue
from repho_ros.formats.world_override import WorldOverride


@dataclass
class WorldFrameConfig:
    """Settings of the floor / up-direction estimate."""

    planted_speed_mps: float = doc_field(0.15, "a foot slower than this (smoothed sole centre) may be planted [m/s]")
    smooth_s: float = doc_field(0.2, "window of the running median smoothing foot and object tracks [s]")
    lift_band_m: float = doc_field(
        0.015, "a foot this much higher than the other (beyond their usual difference) is lifted [m]"
    )
    high_band_m: float = doc_field(0.08, "a foot this far above its own low level is not on the floor [m]")
    low_quantile: float = doc_field(0.05, "quantile of a foot's smoothed heights taken as its low level")
    contact_band_m: float = doc_field(
        0.03, "without planted feet: feet this close above the lowest level count as on the floor [m]"
    )
    min_planted: int = doc_field(
        5, "fewest samples (planted foot-frames, upright frames, resting object frames) a cue needs"
    )
    correlated_s: float = doc_field(0.5, "samples closer in time than this count as one independent sample [s]")
    foot_bias_deg: float = doc_field(0.5, "systematic error floor of the planted-sole direction [deg]")
    body_sigma_deg: float = doc_field(4.0, "trust in the upright body's vertical (people lean) [deg]")
    head_sigma_deg: float = doc_field(
        20.0,
        "trust in the mean ankles-to-head direction, the fallback when nothing else tells up (too few frames) [deg]",
    )
    object_bias_deg: float = doc_field(
        2.0, "systematic error floor of the resting object's bottom face; 0 ignores the object [deg]"
    )
    camera_roll_sigma_deg: float = doc_field(
        6.0, "trust in a level camera x axis (small Kinect roll); 0 ignores it [deg]"
    )
    min_height_sigma_m: float = doc_field(0.005, "floor points' height noise is taken as at least this [m]")
    upright_knee_deg: float = doc_field(20.0, "upright frames bend neither knee more than this [deg]")
    upright_trunk_deg: float = doc_field(25.0, "upright frames keep the trunk within this of the legs' line [deg]")
    object_static_mps: float = doc_field(0.05, "the object rests when its smoothed centre is slower [m/s]")
    object_floor_band_m: float = doc_field(0.1, "... and its lowest point within this of the floor [m]")
    object_face_deg: float = doc_field(20.0, "object faces within this of facing down form its bottom [deg]")
    object_face_band_m: float = doc_field(0.02, "... and lie within this above its lowest point [m]")
    object_min_face_m2: float = doc_field(0.004, "least bottom face area for an object cue [m^2]")
    huber_chi: float = doc_field(2.0, "a cue off the fused up by more than this many of its sigmas is down-weighted")
    disagree_chi: float = doc_field(3.0, "... and by more than this many it is reported as disagreeing")
    up_sd_ok_deg: float = doc_field(2.0, "up uncertainty at which the confidence has fallen to 0.61 [deg]")
    floor_sd_ok_m: float = doc_field(0.02, "floor uncertainty at which the confidence has fallen to 0.61 [m]")
    warn_below: float = doc_field(0.5, "warn (one line naming the file) when the confidence is below this")
    iterations: int = doc_field(4, "rounds of select planted feet -> fuse cues")
    origin: str = doc_field("first_pelvis", "world origin on the floor below: first_pelvis, mean_pelvis or camera")


@dataclass
class FloorFit:
    """The estimated floor, in the source frame.

    Attributes:
        up: (3,) unit up direction (against gravity).
        floor_height_m: floor plane ``{x : up . x = floor_height_m}``; the source origin (the camera)
            is ``-floor_height_m`` above the floor.
        residual_m: robust spread (1.4826 MAD) over frames of the lowest sole corner about the floor [m].
        num_points: frames behind the floor height.
        spread_m: (2,) RMS extent of the planted sole centres along the floor's two axes [m].
        body_up: (3,) the body's mean ankles-to-head direction (decides which side is up).
        up_sd_deg: posterior standard deviation of ``up`` [deg] (its weakest direction).
        confidence: in [0, 1]; below ``WorldFrameConfig.warn_below`` the estimate warns.
        cues: per cue name, {up, sigma_deg, weight, off_sigmas, off_deg, count}.
        disagreeing: names of cues off the fused up by more than ``disagree_chi`` sigmas.
        planted_fraction: fraction of foot-frames found planted (0: fell back to the lowest feet).
    """

    up: np.ndarray
    floor_height_m: float
    residual_m: float
    num_points: int
    spread_m: np.ndarray
    body_up: np.ndarray = field(default_factory=lambda: np.zeros(3))
    up_sd_deg: float = 0.0
    confidence: float = 1.0
    cues: dict = field(default_factory=dict)
    disagreeing: list = field(default_factory=list)
    planted_fraction: float = 1.0


def fuse_cues(
    cues: list[Cue], prior: np.ndarray, huber_chi: float, rounds: int = 4
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Robustly fused up (3,) towards ``prior``, per-cue weights (C,), chi = sqrt(n^T A n) (C,) and the
    weighted information matrix (3, 3)."""
    w = np.ones(len(cues))
    n = prior / np.linalg.norm(prior)
    total = np.eye(3) * 1e-9
    for _ in range(rounds):
        total = sum((wi * c.info for wi, c in zip(w, cues)), np.eye(3) * 1e-9)
        _, vecs = np.linalg.eigh(total)
        n = vecs[:, 0] if vecs[:, 0] @ prior >= 0 else -vecs[:, 0]
        chi = np.array([np.sqrt(max(float(n @ c.info @ n), 0.0)) for c in cues])
        w = np.where(chi > huber_chi, huber_chi / np.maximum(chi, 1e-12), 1.0)
    chi = np.array([np.sqrt(max(float(n @ c.info @ n), 0.0)) for c in cues])
    return n, w, chi, total


def _floor_height(fs, down: np.ndarray, up: np.ndarray, min_count: int) -> tuple[float, float, int]:
    """Median over frames of the lowest sole corner of the feet on the floor (upright frames when there are
    enough), its robust spread and the number of frames.

    The lowest corner is what the simulated foot touches the floor with: a typical frame then starts with
    its feet on the floor, not in it. (A reconstruction's foot tilt jitter puts that corner a few
    millimetres below the sole's centre.)"""
    low = np.where(down, (fs.sole @ up).min(axis=2), np.inf).min(axis=1)  # (F,)
    has = np.isfinite(low)
    use = has & fs.upright
    if use.sum() < min_count:
        use = has
    h = low[use]
    med = float(np.median(h))
    return med, float(1.4826 * np.median(np.abs(h - med))), int(len(h))


def _low_feet(fs, up: np.ndarray, cfg: WorldFrameConfig) -> np.ndarray:
    """(F, 2) feet whose lowest sole corner is within ``contact_band_m`` of the low level (no planted feet)."""
    low = (fs.sole @ up).min(axis=2)
    return low < np.quantile(low, cfg.low_quantile) + cfg.contact_band_m


def fit_floor(
    seq: HOISequence,
    cfg: WorldFrameConfig | None = None,
    skeleton: Skeleton | None = None,
    source: str = "<sequence>",
    up_given: np.ndarray | None = None,
) -> FloorFit:
    """Estimate the up direction and floor height of ``seq`` (any frame) from its cues.

    Uses the valid frames (all frames if none is valid). With ``up_given`` (3,) only the floor height
    is estimated. Raises :class:`InputError` naming ``source`` when the body has no clear up direction
    or no foot is near the floor.
    """
    cfg = cfg or WorldFrameConfig()
    skel = skeleton or Skeleton.mean_shape()
    frames = np.flatnonzero(np.asarray(seq.valid, bool))
    if len(frames) == 0:
        frames = np.arange(seq.num_frames)
    times = np.asarray(seq.frame_times_s, float)[frames]
    fs = foot_samples(
        seq.human.pose_aa[frames], seq.human.trans_m[frames], times, skel, cfg.upright_knee_deg, cfg.upright_trunk_deg
    )
    mean_up = fs.head_up.mean(axis=0)
    if np.linalg.norm(mean_up) < 0.2:
        raise InputError(
            source,
            "cannot tell up from down: the body's head-to-ankle direction averages to "
            f"{np.linalg.norm(mean_up):.2f} m over the sequence",
            "human",
        )
    prior = mean_up / np.linalg.norm(mean_up)
    if up_given is not None:
        prior = np.asarray(up_given, float) / np.linalg.norm(up_given)
    up = prior
    cues: list[Cue] = []
    w = chi = np.zeros(0)
    total = np.eye(3)
    planted = down = np.zeros(fs.centre.shape[:2], bool)
    fell_back = False
    for _ in range(max(1, cfg.iterations)):
        down, planted = planted_feet(fs, up, cfg)
        fell_back = planted.sum() < cfg.min_planted
        if fell_back:
            planted = _low_feet(fs, up, cfg)
        if down.sum() < cfg.min_planted:
            down = planted
        if planted.sum() < 1:
            raise InputError(source, "no foot near the floor to place it", "human")
        if up_given is not None:
            break
        floor, _, _ = _floor_height(fs, down, up, cfg.min_planted)
        cues = [
            c
            for c in (
                direction_cue("head", prior, cfg.head_sigma_deg, len(frames)),
                feet_cue(fs, planted, up, cfg),
                body_cue(fs, up, cfg),
                foot_plane_cue(fs, planted, up, cfg),
                roll_cue(cfg.camera_roll_sigma_deg),
                object_cue(seq.obj, frames, times, up, floor, cfg),
            )
            if c is not None
        ]
        up, w, chi, total = fuse_cues(cues, prior, cfg.huber_chi)
    floor, residual, count = _floor_height(fs, down, up, cfg.min_planted)
    pts = fs.centre[down]
    pts = pts - pts.mean(axis=0)
    flat = pts - np.outer(pts @ up, up)
    _, _, vt = np.linalg.svd(flat, full_matrices=False)
    spread = np.sqrt(np.mean((flat @ vt[:2].T) ** 2, axis=0)) if len(pts) > 1 else np.zeros(2)
    if up_given is not None:
        up_sd, disagree, info = 0.0, [], {}
    else:
        lam = np.linalg.eigvalsh(total)
        up_sd = float(np.degrees(1.0 / np.sqrt(max(lam[1] - lam[0], 1e-12))))
        disagree = [c.name for c, x in zip(cues, chi) if x > cfg.disagree_chi]
        # off_sigmas: how far the fused up is from what the cue wants, in the cue's sigmas; off_deg the
        # same as an angle (for the roll prior: the camera roll the fused up implies)
        info = {
            c.name: {
                "up": [float(v) for v in c.up],
                "sigma_deg": c.sigma_deg,
                "weight": float(wi),
                "off_sigmas": float(x),
                "off_deg": float(x * c.sigma_deg),
                "count": c.count,
            }
            for c, wi, x in zip(cues, w, chi)
        }
    n_eff = max(1.0, count / max(1.0, cfg.correlated_s * seq.fps))
    floor_sd = residual / np.sqrt(n_eff)
    conf = float(np.exp(-0.5 * (up_sd / cfg.up_sd_ok_deg) ** 2) * np.exp(-0.5 * (floor_sd / cfg.floor_sd_ok_m) ** 2))
    if disagree:
        conf *= 0.5
    if fell_back:  # feet that never stand still: a sliding reconstruction
        conf *= 0.8
    frac = 0.0 if fell_back else float(planted.mean())
    return FloorFit(up, floor, residual, count, spread, prior, up_sd, conf, info, disagree, frac)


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


def _describe(fit: FloorFit) -> str:
    parts = [f"confidence {fit.confidence:.2f}", f"up +-{fit.up_sd_deg:.1f} deg"]
    if fit.disagreeing:
        offs = ", ".join(f"{n} {fit.cues[n]['off_deg']:.1f} deg off" for n in fit.disagreeing)
        parts.append(f"cues disagree ({offs})")
    if fit.planted_fraction == 0.0:
        parts.append("no planted feet found, used the lowest feet")
    return "; ".join(parts)


def estimate_world_frame(
    seq: HOISequence,
    cfg: WorldFrameConfig | None = None,
    skeleton: Skeleton | None = None,
    source: str = "<sequence>",
    override: WorldOverride | None = None,
) -> HOISequence:
    """Map a sequence given in a camera (source) frame into the project world (Z up, floor z = 0).

    Args:
        seq: sequence in the source frame (its ``world_from_source`` is normally identity).
        cfg: estimate settings.
        skeleton: body used for the feet (default: the built-in mean shape).
        source: file name for error messages and the warning.
        override: user-given up / floor / camera extrinsics; what it leaves open is estimated.
    Returns:
        A new sequence in the world; ``world_from_source`` holds the transform (composed with the
        input's), ``meta['world_frame']`` the fit (up in the source, floor height, confidence, cues).
    """
    cfg = cfg or WorldFrameConfig()
    skel = skeleton or Skeleton.mean_shape()
    override = override or WorldOverride()
    given = override.up_and_floor(source)
    up_given, floor_given = given if given is not None else (None, None)
    fit = fit_floor(seq, cfg, skel, source, up_given=up_given)
    if floor_given is not None:
        fit.floor_height_m = float(floor_given)
    method = "fused_cues" if given is None else override.describe()
    if given is None and (fit.confidence < cfg.warn_below or fit.disagreeing):
        warn(
            source,
            "world_frame",
            f"the up/floor estimate is uncertain ({_describe(fit)}); check it or give "
            "--up X,Y,Z --floor H or --extrinsics FILE.json",
        )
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
        raise InputError(
            "WorldFrameConfig", f"unknown origin {cfg.origin!r}; use first_pelvis, mean_pelvis or camera", "origin"
        )
    mat = world_from_floor(fit, origin)
    out = transform_sequence(seq, mat, skel, convention=WORLD_CONVENTION)
    out.meta = dict(out.meta)
    out.meta["world_frame"] = {
        "method": method,
        "up_in_source": [float(v) for v in fit.up],
        "floor_height_m": fit.floor_height_m,
        "residual_m": fit.residual_m,
        "num_points": fit.num_points,
        "spread_m": [float(v) for v in fit.spread_m],
        "origin": cfg.origin,
        "confidence": fit.confidence,
        "up_sd_deg": fit.up_sd_deg,
        "cues": fit.cues,
        "disagreeing": list(fit.disagreeing),
    }
    return out
