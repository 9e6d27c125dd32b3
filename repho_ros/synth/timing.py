"""Smooth timing for the generator: minimum-jerk keyframe tracks, pose blending and walking steps.

All times are in seconds; a track is sampled on the frame times ``t_s`` (T,). Between two keys a
value moves along the minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` (zero velocity and
acceleration at each key), so keyed motions start and stop smoothly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.data.rotations import matrix_to_quat, quat_to_matrix


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile of a normalised time ``s`` (clipped to [0, 1])."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def segment_weights(key_times: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Key segment index i (T,) and min-jerk weight w (T,) so a value is ``v[i] + w (v[i+1] - v[i])``.

    Before the first key ``(0, 0)``; after the last ``(n - 2, 1)``. Keys may repeat a time (a jump).
    """
    kt = np.asarray(key_times, float)
    if kt.size < 2:
        return np.zeros(len(t_s), int), np.zeros(len(t_s))
    i = np.clip(np.searchsorted(kt, t_s, side="right") - 1, 0, kt.size - 2)
    span = kt[i + 1] - kt[i]
    s = np.where(span > 0, (t_s - kt[i]) / np.where(span > 0, span, 1.0), 1.0)
    return i, min_jerk(s)


def track(keys: list[tuple[float, object]], t_s: np.ndarray) -> np.ndarray:
    """Values (T, ...) of keyframes ``[(time_s, value), ...]`` (times non-decreasing) on ``t_s``."""
    times = np.array([k[0] for k in keys], float)
    vals = np.array([np.asarray(k[1], float) for k in keys])
    if len(keys) == 1:
        return np.repeat(vals[:1], len(t_s), axis=0)
    i, w = segment_weights(times, t_s)
    w = w.reshape((-1,) + (1,) * (vals.ndim - 1))
    return vals[i] + w * (vals[i + 1] - vals[i])


def slerp_matrices(r0: np.ndarray, r1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation of rotations (T, 3, 3) with weights (T,) in [0, 1]."""
    q0, q1 = matrix_to_quat(r0), matrix_to_quat(r1)
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    w = np.asarray(w, float)[..., None]
    small = sin < 1e-6
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / np.where(small, 1.0, sin))
    b = np.where(small, w, np.sin(w * theta) / np.where(small, 1.0, sin))
    return quat_to_matrix(a * q0 + b * q1)


def blend_anchors(
    keys: list[tuple[float, str]],
    anchors: dict[str, tuple[np.ndarray, np.ndarray]],
    t_s: np.ndarray,
    ref_m: np.ndarray | None = None,
    moving: tuple[str, ...] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Blend per-frame poses named by keyframes.

    Args:
        keys: ``[(time_s, anchor_name), ...]``; between two keys the pose moves from one anchor to the
            next with min-jerk timing.
        anchors: name -> (positions (T, 3), rotations (T, 3, 3)), each already per frame (an anchor
            attached to a moving object moves with it).
        ref_m: optional (T, 3) reference point (e.g. the shoulders). Between an anchor named in
            ``moving`` and one that is not, positions are blended relative to it: the moving one
            relative to the current reference, the other relative to the reference at its key time.
            Blending two points that are both within reach of the reference keeps the result within
            reach (the reach is a ball). Other segments blend in the world.
        moving: anchor names that move with the reference.
    Returns:
        positions (T, 3) and rotations (T, 3, 3).
    """
    names = [k[1] for k in keys]
    if len(keys) == 1:
        return anchors[names[0]][0].copy(), anchors[names[0]][1].copy()
    times = np.array([k[0] for k in keys])
    i, w = segment_weights(times, t_s)
    pos = np.empty((len(t_s), 3))
    rot = np.empty((len(t_s), 3, 3))
    rows = np.arange(len(t_s))
    key_frame = np.clip(np.searchsorted(t_s, times - 1e-9), 0, len(t_s) - 1)
    for seg in np.unique(i):
        sel = rows[i == seg]
        (pa, ra), (pb, rb) = anchors[names[seg]], anchors[names[seg + 1]]
        ws = w[sel][:, None]
        if ref_m is None or (names[seg] in moving) == (names[seg + 1] in moving):
            pos[sel] = pa[sel] + ws * (pb[sel] - pa[sel])
        else:
            ref = ref_m[sel]
            ra_ = ref if names[seg] in moving else ref_m[key_frame[seg]]
            rb_ = ref if names[seg + 1] in moving else ref_m[key_frame[seg + 1]]
            pos[sel] = ref + (1 - ws) * (pa[sel] - ra_) + ws * (pb[sel] - rb_)
        rot[sel] = slerp_matrices(ra[sel], rb[sel], w[sel])
    return pos, rot


def cruise_profile(s: np.ndarray, ramp: float = 0.25) -> np.ndarray:
    """Progress in [0, 1] of a move that ramps its speed up and down smoothly over ``ramp`` of the time.

    The speed is a min-jerk rise over [0, ramp], constant, and a mirrored fall; peak speed is
    ``1 / (1 - ramp)`` (vs 1.875 for a single min-jerk move), which keeps walking steps even.
    """
    s = np.clip(np.asarray(s, float), 0.0, 1.0)

    def rise_integral(x):  # integral of min_jerk(u / ramp) du from 0 to x, for x in [0, ramp]
        u = np.clip(x / ramp, 0.0, 1.0)
        return ramp * (2.5 * u**4 - 3.0 * u**5 + u**6)

    total = 1.0 - ramp
    up = rise_integral(np.minimum(s, ramp))
    flat = np.clip(s - ramp, 0.0, 1.0 - 2 * ramp)
    down_x = np.clip(1.0 - s, 0.0, ramp)
    down = 0.5 * ramp - rise_integral(down_x)
    return (up + flat + np.where(s > 1.0 - ramp, down, 0.0)) / total


@dataclass
class Steps:
    """Foot placements of a straight walk in the person's frame.

    Attributes:
        ankle_f_m: (T, 2) forward coordinate of each ankle [m].
        ankle_lift_m: (T, 2) ankle height above its standing height [m].
        stance: (T, 2) bool, the foot is planted.
    """

    ankle_f_m: np.ndarray
    ankle_lift_m: np.ndarray
    stance: np.ndarray


def walk(
    t_s: np.ndarray,
    window_s: tuple[float, float],
    distance_m: float,
    num_steps: int,
    start_f_m: float,
    lead_foot: int,
    lift_m: float = 0.07,
    swing_share: float = 0.8,
) -> tuple[np.ndarray, Steps]:
    """A straight walk: pelvis progress and alternating flat-footed steps.

    Args:
        t_s: (T,) frame times.
        window_s: (start, end) of the walk [s] (a phase of :func:`phase_schedule`).
        distance_m: forward distance [m].
        num_steps: steps (>= 2); the last two bring both feet to ``start_f_m + distance_m``.
        start_f_m: forward coordinate of both ankles before the walk [m].
        lead_foot: 0 = left foot first, 1 = right.
        lift_m: swing foot clearance [m].
        swing_share: fraction of each step slot the swing takes (the rest is double support).
    Returns:
        pelvis forward offset (T,) [m] (0 before, distance after) and the :class:`Steps`.
    """
    start_s, duration_s = window_s[0], window_s[1] - window_s[0]
    n = max(2, int(num_steps))
    slot = duration_s / n
    progress = lambda t: distance_m * cruise_profile((np.asarray(t) - start_s) / duration_s)  # noqa: E731
    ankle = np.full((len(t_s), 2), float(start_f_m))
    lift = np.zeros((len(t_s), 2))
    stance = np.ones((len(t_s), 2), bool)
    last = [float(start_f_m), float(start_f_m)]
    for k in range(n):
        foot = (lead_foot + k) % 2
        t0 = start_s + (k + 0.5 * (1 - swing_share)) * slot
        t1 = t0 + swing_share * slot
        if k >= n - 2:
            land = start_f_m + distance_m
        else:
            land = start_f_m + float(progress(start_s + (k + 1.5) * slot))
        s = (t_s - t0) / (t1 - t0)
        during, after = (t_s >= t0) & (t_s <= t1), t_s > t1
        ankle[during, foot] = last[foot] + min_jerk(s[during]) * (land - last[foot])
        ankle[after, foot] = land
        lift[during, foot] = lift_m * np.sin(np.pi * s[during]) ** 2
        stance[during, foot] = False
        last[foot] = land
    return progress(t_s), Steps(ankle, lift, stance)


def schedule_phases(names_durations: list[tuple[str, float]], max_total_s: float) -> dict[str, tuple[float, float]]:
    """Phase name -> (start, end) [s], compressed uniformly if the total exceeds ``max_total_s``."""
    total = sum(d for _, d in names_durations)
    k = min(1.0, max_total_s / total)
    out, t = {}, 0.0
    for name, d in names_durations:
        out[name] = (t, t + d * k)
        t += d * k
    return out


def clip_frame_count(phases: dict[str, tuple[float, float]], fps: float, max_s: float, last: str = "idle1") -> int:
    """Frames [count] of a clip that ends with phase ``last`` of ``phases`` (name -> (start, end) [s]), at most
    ``max_s`` seconds long at ``fps``."""
    return min(int(np.floor(phases[last][1] * fps)) + 1, int(np.floor(max_s * fps + 1e-9)))


def phase_schedule(
    rng: np.random.Generator, tempo: float, phases: list[tuple[str, object]], fps: float, max_s: float
) -> tuple[dict[str, tuple[float, float]], np.ndarray]:
    """Draw the phases of a clip that ends with phase ``idle1``, and its frame times.

    Args:
        phases: ``[(name, duration), ...]`` in order; a duration is a range ``(lo, hi)`` [s], drawn
            uniformly from ``rng`` (in list order) and scaled by ``tempo``, or a number [s] used as it is.
    Returns:
        phase name -> (start, end) [s] (see :func:`schedule_phases`) and the frame times ``t_s`` (T,) [s]
        (see :func:`clip_frame_count`).
    """
    durations = [(name, tempo * rng.uniform(*d) if isinstance(d, tuple) else float(d)) for name, d in phases]
    ph = schedule_phases(durations, max_s)
    return ph, np.arange(clip_frame_count(ph, fps, max_s)) / fps


def phase_ranges(text: str) -> list[tuple[str, tuple[float, float]]]:
    """Phases written ``"name low-high, ..."`` (duration ranges [s]) as ``[(name, (low, high)), ...]``, the
    input of :func:`phase_schedule`."""
    out = []
    for item in text.split(","):
        name, span = item.split()
        low, high = span.split("-")
        out.append((name, (float(low), float(high))))
    return out
