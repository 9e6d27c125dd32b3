"""The cues to gravity in a sequence given in a camera frame, each with how far it can be trusted.

Every cue is a quadratic form on the unit up direction ``n``: its cost is ``n^T A n`` with an
information matrix ``A`` (1/rad^2) whose null direction is the up it votes for. A direction cue ``u``
of angular standard deviation ``sigma`` has ``A = (I - u u^T) / sigma^2``; a plane fit has the scatter
of its points over their height variance; the camera roll prior has ``A = x x^T / sigma^2``. Adding
the forms and taking the eigenvector of the smallest eigenvalue fuses them (:mod:`world_frame`).

Cues (all from the built-in skeleton's forward kinematics and the object template):

* ``feet``: the soles of feet while they are planted. A planted foot is flat on the floor, so its
  heel box's up axis is the floor's normal; this holds for any leg length, unlike a plane through
  both feet, which tilts when the subject's legs differ from the built-in skeleton.
* ``foot_plane``: the sole centres of planted feet over the sequence, one height offset per foot;
  informative only when the feet plant at places spread over the floor (steps).
* ``body``: the body's rest-pose vertical in upright frames (legs straight, trunk over the legs).
* ``object``: the bottom face of the object while it rests on the floor.
* ``camera_roll``: a Kinect is mounted with small roll, so up is near-perpendicular to the camera's
  x axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.body.geometry import build_shapes
from repho_ros.body.skeleton import Skeleton

_ANKLES, _TOES, _KNEES, _HIPS = (7, 8), (10, 11), (4, 5), (1, 2)
_NECK, _HEAD = 12, 15
#: Joints whose rest layout defines the body's vertical (pelvis, legs, spine, neck).
_TRUNK_AND_LEGS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 12)


@dataclass
class Cue:
    """One cue: its information matrix (3, 3) [1/rad^2], the up it votes for (3,), its angular standard
    deviation [deg] (inf for a degenerate cue), and how many samples it used."""

    name: str
    info: np.ndarray
    up: np.ndarray
    sigma_deg: float
    count: int


@dataclass
class FootSamples:
    """Per valid frame (F) and foot (2) quantities of the built-in skeleton in the source frame.

    Attributes:
        sole: (F, 2, 8, 3) bottom corners of the heel and toe boxes [m].
        centre: (F, 2, 3) mean of those corners [m].
        normal: (F, 2, 3) heel box up axis (sole normal of a flat foot).
        times_s: (F,) frame times [s].
        upright: (F,) legs straight and trunk over the legs.
        body_up: (F, 3) rest-pose vertical of trunk and legs (Kabsch fit).
        head_up: (F, 3) ankles -> head vector [m] (decides which way is up).
    """

    sole: np.ndarray
    centre: np.ndarray
    normal: np.ndarray
    times_s: np.ndarray
    upright: np.ndarray
    body_up: np.ndarray
    head_up: np.ndarray


def direction_cue(name: str, up: np.ndarray, sigma_deg: float, count: int) -> Cue:
    u = np.asarray(up, float) / np.linalg.norm(up)
    info = (np.eye(3) - np.outer(u, u)) / np.radians(sigma_deg) ** 2
    return Cue(name, info, u, float(sigma_deg), int(count))


def _bottom_corners(skel: Skeleton) -> list[list[tuple[int, np.ndarray]]]:
    """Per foot, (body, (4, 3) local bottom corners) of its heel and toe boxes."""
    boxes = {s.body: s for s in build_shapes(skel) if s.kind == "box"}
    signs = np.array([[i, -1, k] for i in (-1, 1) for k in (-1, 1)], float)
    return [
        [(b, np.asarray(boxes[b].p0) + signs * np.asarray(boxes[b].size)) for b in (a, t)]
        for a, t in zip(_ANKLES, _TOES)
    ]


def _kabsch_up(rest: np.ndarray, posed: np.ndarray) -> np.ndarray:
    """(F, 3) rotation of the best rigid fit rest (J, 3) -> posed (F, J, 3) applied to the canonical y axis."""
    a = rest - rest.mean(axis=0)
    b = posed - posed.mean(axis=1, keepdims=True)
    h = np.einsum("ji,fjk->fik", a, b)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    corr = np.ones((len(d), 3))
    corr[:, 2] = d
    rot = np.einsum("fji,fj,fkj->fik", vt, corr, u)  # V diag(1,1,d) U^T
    return rot[:, :, 1]


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1) / np.maximum(na * nb, 1e-12), -1, 1)))


def foot_samples(
    pose_aa: np.ndarray,
    trans_m: np.ndarray,
    times_s: np.ndarray,
    skel: Skeleton,
    upright_knee_deg: float,
    upright_trunk_deg: float,
) -> FootSamples:
    """Forward kinematics of the chosen frames (pose_aa (F, 52, 3), trans_m (F, 3)) -> :class:`FootSamples`."""
    pos, rot = skel.forward_kinematics(pose_aa, trans_m)
    soles = []
    for foot in _bottom_corners(skel):
        pts = [np.einsum("fij,cj->fci", rot[:, b], c) + pos[:, b, None, :] for b, c in foot]
        soles.append(np.concatenate(pts, axis=1))
    sole = np.stack(soles, axis=1)
    normal = rot[:, list(_ANKLES)][..., 1]
    knee = np.stack(
        [_angle_deg(pos[:, k] - pos[:, h], pos[:, a] - pos[:, k]) for h, k, a in zip(_HIPS, _KNEES, _ANKLES)], axis=1
    )
    legs = pos[:, list(_HIPS)].mean(axis=1) - pos[:, list(_ANKLES)].mean(axis=1)
    trunk = pos[:, _NECK] - pos[:, 0]
    upright = (knee.max(axis=1) < upright_knee_deg) & (_angle_deg(legs, trunk) < upright_trunk_deg)
    body_up = _kabsch_up(skel.rest_joints()[list(_TRUNK_AND_LEGS)], pos[:, list(_TRUNK_AND_LEGS)])
    head_up = pos[:, _HEAD] - pos[:, list(_ANKLES)].mean(axis=1)
    return FootSamples(sole, sole.mean(axis=2), normal, np.asarray(times_s, float), upright, body_up, head_up)


def moving_median(x: np.ndarray, half: int) -> np.ndarray:
    """Centred running median along axis 0 (window ``2 half + 1``; the end values repeat beyond the ends)."""
    if half <= 0 or len(x) < 3:
        return x.copy()
    pad = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)])
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1, axis=0)
    return np.median(win, axis=-1)


def foot_speed(centre: np.ndarray, times_s: np.ndarray, half: int) -> np.ndarray:
    """(F, 2) speed [m/s] of each foot's smoothed sole centre, by central differences ``half`` frames apart."""
    smooth = moving_median(centre, half)
    n = len(times_s)
    lo = np.clip(np.arange(n) - half, 0, n - 1)
    hi = np.clip(np.arange(n) + half, 0, n - 1)
    dt = np.maximum(times_s[hi] - times_s[lo], 1e-6)
    return np.linalg.norm(smooth[hi] - smooth[lo], axis=-1) / dt[:, None]


def planted_feet(fs: FootSamples, up: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(F, 2) feet on the floor (not lifted above the other foot, not far above their low level) and
    (F, 2) feet planted (on the floor and slow).

    A foot counts as lifted when it is more than ``cfg.lift_band_m`` higher than the other foot after
    removing the usual height difference of the two feet (the subject's legs may differ a little), taken
    over the frames where both feet are slow and near their own low levels (a foot held up for long
    must not become the usual).
    Feet on the floor give its height (a reconstruction's depth drift moves planted feet, so speed
    would select biased frames); planted feet give its direction.
    """
    half = max(1, int(round(cfg.smooth_s * frame_rate(fs.times_s) / 2)))
    slow = foot_speed(fs.centre, fs.times_s, half) < cfg.planted_speed_mps
    height = moving_median(fs.sole @ up, half).min(axis=2)  # (F, 2) lowest sole corner, smoothed
    low = np.quantile(height, cfg.low_quantile, axis=0)  # (2,) each foot's own low level
    both = slow.all(axis=1) & (height < low + cfg.lift_band_m).all(axis=1)
    diff = height[:, 0] - height[:, 1]
    usual = float(np.median(diff[both])) if both.sum() >= 3 else float(low[0] - low[1])
    rel = diff - usual
    lifted = np.stack([rel > cfg.lift_band_m, rel < -cfg.lift_band_m], axis=1)
    down = ~lifted & (height < low + cfg.high_band_m)
    return down, down & slow


def frame_rate(times_s: np.ndarray) -> float:
    """Frames per second from frame times (T,) [s] (their median spacing; 30 for a single frame)."""
    if len(times_s) < 2:
        return 30.0
    return float(1.0 / max(np.median(np.diff(times_s)), 1e-6))


def robust_mean_direction(
    samples: np.ndarray, init: np.ndarray, iterations: int = 5, scale_floor_deg: float = 0.5
) -> tuple[np.ndarray, float, int]:
    """IRLS (Tukey biweight) mean of unit vectors (N, 3) near ``init``.

    Returns the mean direction, the robust per-sample spread [deg] and the number of inliers.
    """
    u = np.asarray(init, float) / np.linalg.norm(init)
    s = samples / np.linalg.norm(samples, axis=1, keepdims=True)
    w = np.ones(len(s))
    spread = 90.0
    for _ in range(iterations):
        m = (w[:, None] * s).sum(axis=0)
        if np.linalg.norm(m) < 1e-9:
            break
        u = m / np.linalg.norm(m)
        ang = _angle_deg(s, u[None])
        spread = max(1.4826 * float(np.median(ang)) / 1.18, scale_floor_deg)  # 2-D Rayleigh median -> sigma
        c = 4.685 * spread
        w = np.where(ang < c, (1 - (ang / c) ** 2) ** 2, 0.0)
    return u, spread, int((w > 0).sum())


def feet_cue(fs: FootSamples, planted: np.ndarray, init: np.ndarray, cfg) -> Cue | None:
    """Mean sole normal of planted feet; its sigma combines the sample spread over the independent samples
    and ``cfg.foot_bias_deg``."""
    normals = fs.normal[planted]
    if len(normals) < cfg.min_planted:
        return None
    u, spread, n = robust_mean_direction(normals, init)
    n_eff = max(1.0, n / max(1.0, cfg.correlated_s * frame_rate(fs.times_s)))
    sigma = float(np.sqrt(spread**2 / n_eff + cfg.foot_bias_deg**2))
    return direction_cue("feet", u, sigma, n)


def body_cue(fs: FootSamples, init: np.ndarray, cfg) -> Cue | None:
    """Mean rest-pose vertical of upright frames, trusted to ``cfg.body_sigma_deg``."""
    samples = fs.body_up[fs.upright]
    if len(samples) < cfg.min_planted:
        return None
    u, _, n = robust_mean_direction(samples, init)
    return direction_cue("body", u, cfg.body_sigma_deg, n)


def foot_plane_cue(fs: FootSamples, planted: np.ndarray, up: np.ndarray, cfg) -> Cue | None:
    """Plane through the planted sole centres with one height offset per foot (trimmed, robust)."""
    rows = []
    for f in range(2):
        pts = fs.centre[planted[:, f], f]
        if len(pts) >= cfg.min_planted:
            rows.append(pts - np.median(pts, axis=0))
    if not rows:
        return None
    pts = np.concatenate(rows)
    h = pts @ up
    sigma_h = max(1.4826 * float(np.median(np.abs(h - np.median(h)))), cfg.min_height_sigma_m)
    keep = np.abs(h - np.median(h)) < 3 * sigma_h
    pts = pts[keep]
    flat = pts - np.outer(pts @ up, up)
    n_eff = max(1.0, len(pts) / max(1.0, cfg.correlated_s * frame_rate(fs.times_s)))
    # the points' horizontal spread against their height noise, counted once per independent sample
    info = flat.T @ flat / len(pts) * n_eff / sigma_h**2
    _, vecs = np.linalg.eigh(pts.T @ pts)
    u = vecs[:, 0] if vecs[:, 0] @ up >= 0 else -vecs[:, 0]
    lam = np.linalg.eigvalsh(info)
    sigma = float(np.degrees(1.0 / np.sqrt(max(lam[1], 1e-12))))
    return Cue("foot_plane", info, u, sigma, int(len(pts)))


def roll_cue(sigma_deg: float) -> Cue | None:
    """Up perpendicular to the camera's x axis, to within ``sigma_deg``."""
    if not sigma_deg or sigma_deg <= 0:
        return None
    x = np.array([1.0, 0.0, 0.0])
    return Cue(
        "camera_roll", np.outer(x, x) / np.radians(sigma_deg) ** 2, np.array([0.0, -1.0, 0.0]), float(sigma_deg), 1
    )
