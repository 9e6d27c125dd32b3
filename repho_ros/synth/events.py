"""Reconstruction failure events of the noise model: what a monocular HOI reconstruction gets wrong for a
while, not by a little at every frame.

Each event kind has a rate (expected events per second of the frames it can start in, Poisson), a
duration drawn uniformly from a range, and a size; a rate of 0 switches it off and draws nothing from
the generator. Events only change the reconstruction (``out``); the ground truth is read, never written.
Every event changes exactly the frames ``[start, stop)`` it records in ``meta["events"]``.

- ``flip``: the object's pose jumps while a hand occludes it (starts in GT hand-contact frames). An
  object with a 180 deg symmetry (a box, a ball, a stool; :func:`flip_axes`) flips by 180 deg about a
  symmetry axis through its centre, so its surface stays where it was while its orientation is wrong;
  any other object turns by ``flip_jump_rad`` about a random axis and moves by ``flip_jump_m``.
  Abrupt at both ends.
- ``held_drift``: a held object (GT: touched by a hand and off the floor) moves along its camera ray at
  the event's start (the monocular depth error), on the side away from the person, by a distance from
  ``held_drift_m``, eased in and out over ``held_drift_ramp_s``; it stays inside the hold it starts in.
- ``depth_jump``: the person (not the object) moves along the camera ray through the GT root by a
  distance from ``depth_jump_m``, towards or away from the camera; abrupt at both ends.
- ``missing``: a run of frames is invalid (``valid`` False; the caller then holds the last valid
  values); at least one frame stays valid.
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.data.sequence import HOISequence, ObjectMotion
from repho_ros.errors import InputError
from repho_ros.synth.camera import camera_centre
from repho_ros.synth.contacts import object_lowest_z, object_sdf

#: The rate fields of :class:`~repho_ros.synth.noise.NoiseConfig` that switch the events on.
EVENT_RATES = ("flip_rate_hz", "held_drift_rate_hz", "depth_jump_rate_hz", "missing_rate_hz")
#: Its (low, high) range fields of the events.
EVENT_RANGES = (
    "flip_duration_s",
    "held_drift_m",
    "held_drift_duration_s",
    "depth_jump_m",
    "depth_jump_duration_s",
    "missing_duration_s",
)
#: Its scalar size fields of the events (all >= 0).
EVENT_SIZES = ("flip_jump_rad", "flip_jump_m", "flip_symmetry_tol", "held_drift_ramp_s")


def check_events(cfg) -> None:
    """Raise InputError (source ``NoiseConfig``) for a negative or non-finite event size or rate, or a range
    that is not ``(low, high)`` with ``0 <= low <= high``."""
    for key in EVENT_SIZES + EVENT_RATES:
        if not np.isfinite(getattr(cfg, key)) or getattr(cfg, key) < 0:
            raise InputError("NoiseConfig", f"must be a finite number >= 0, got {getattr(cfg, key)}", key)
    for key in EVENT_RANGES:
        span = tuple(getattr(cfg, key))
        if len(span) != 2 or not np.all(np.isfinite(span)) or not 0 <= span[0] <= span[1]:
            raise InputError("NoiseConfig", f"must be a range (low, high) with 0 <= low <= high, got {span}", key)


def runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of the runs of True in ``mask`` (T,)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def event_starts(rng: np.random.Generator, eligible: np.ndarray, rate_hz: float, fps: float) -> np.ndarray:
    """Sorted start frames: Poisson(``rate_hz`` x seconds of ``eligible`` (T,) frames) events, each at a frame
    drawn uniformly among the eligible ones. Nothing is drawn when the rate is 0 or no frame is eligible."""
    frames = np.flatnonzero(eligible)
    if rate_hz <= 0 or not len(frames):
        return np.zeros(0, np.int64)
    count = int(rng.poisson(rate_hz * len(frames) / fps))
    return np.sort(rng.choice(frames, size=count)) if count else np.zeros(0, np.int64)


def _frames(rng: np.random.Generator, span_s: tuple, fps: float) -> int:
    return max(1, int(round(rng.uniform(*span_s) * fps)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def flip_axes(obj: ObjectMotion, tol: float) -> list[np.ndarray]:
    """Template-frame unit axes (principal axes of the surface) about which a 180 deg turn maps the object
    onto itself: every template vertex lands within ``tol`` x the template's largest extent of its surface."""
    mesh = obj.mesh
    v = np.asarray(mesh.vertices, float)
    v = v[:: max(1, len(v) // 2000)]
    centres, area = np.asarray(mesh.triangles_center), np.asarray(mesh.area_faces)
    mean = (centres * area[:, None]).sum(0) / area.sum()
    d = centres - mean
    _, axes = np.linalg.eigh((d * area[:, None]).T @ d)
    extent = float(np.ptp(np.asarray(mesh.vertices), axis=0).max())
    ident = ObjectMotion(obj.name, mesh, np.eye(3)[None], np.zeros((1, 3)), 1.0)
    out = []
    for a in axes.T:
        turned = v @ axis_angle_to_matrix(np.pi * a).T
        if np.abs(object_sdf(ident, turned[None])).max() <= tol * extent:
            out.append(a)
    return out


def _flips(out: HOISequence, touch: np.ndarray, cfg, rng: np.random.Generator) -> list[dict]:
    t, fps = out.num_frames, out.fps
    starts = event_starts(rng, touch.any(axis=1), cfg.flip_rate_hz, fps)
    axes = flip_axes(out.obj, cfg.flip_symmetry_tol) if len(starts) else []
    done = []
    for start in starts.tolist():
        stop = min(t, start + _frames(rng, cfg.flip_duration_s, fps))
        f = slice(start, stop)
        if axes:
            turn = axis_angle_to_matrix(np.pi * axes[int(rng.integers(len(axes)))])
            out.obj.rot[f] = out.obj.rot[f] @ turn  # about the object's own symmetry axis
            angle, shift = np.pi, np.zeros(3)
        else:
            turn = axis_angle_to_matrix(cfg.flip_jump_rad * _unit(rng.standard_normal(3)))
            shift = cfg.flip_jump_m * _unit(rng.standard_normal(3))
            out.obj.rot[f] = turn @ out.obj.rot[f]
            out.obj.trans_m[f] = out.obj.trans_m[f] + shift
            angle = cfg.flip_jump_rad
        record = {"kind": "flip", "start": start, "stop": stop, "angle_rad": angle, "shift_m": shift.tolist()}
        done.append({**record, "symmetric": bool(axes)})
    return done


def _held_drifts(
    out: HOISequence, gt: HOISequence, cam: np.ndarray, touch: np.ndarray, cfg, rng: np.random.Generator
) -> list[dict]:
    t, fps = out.num_frames, out.fps
    held = touch.any(axis=1) & (object_lowest_z(gt) > 0.01)
    hold_end = np.zeros(t, np.int64)
    for a, b in runs_of(held):
        hold_end[a:b] = b
    done = []
    for start in event_starts(rng, held, cfg.held_drift_rate_hz, fps).tolist():
        stop = min(int(hold_end[start]), start + _frames(rng, cfg.held_drift_duration_s, fps))
        dist = float(rng.uniform(*cfg.held_drift_m))
        direction = _unit(gt.obj.trans_m[start] - camera_centre(cam))  # the object's camera ray at the start
        if direction[:2] @ (gt.obj.trans_m[start, :2] - gt.human.trans_m[start, :2]) < 0:
            direction = -direction  # away from the person, not into the body
        n = stop - start
        ramp = max(1, int(round(cfg.held_drift_ramp_s * fps)))
        k = np.arange(n)
        s = np.clip(np.minimum(k + 1, n - k) / ramp, 0.0, 1.0)
        ease = s * s * (3 - 2 * s)  # smoothstep in and out; 1 in the middle
        out.obj.trans_m[start:stop] = out.obj.trans_m[start:stop] + np.outer(dist * ease, direction)
        done.append(
            {"kind": "held_drift", "start": start, "stop": stop, "distance_m": dist, "direction": direction.tolist()}
        )
    return done


def _depth_jumps(out: HOISequence, gt: HOISequence, cam: np.ndarray, cfg, rng: np.random.Generator) -> list[dict]:
    t, fps = out.num_frames, out.fps
    done = []
    for start in event_starts(rng, np.ones(t, bool), cfg.depth_jump_rate_hz, fps).tolist():
        stop = min(t, start + _frames(rng, cfg.depth_jump_duration_s, fps))
        dist = float(rng.uniform(*cfg.depth_jump_m)) * (1.0 if rng.random() < 0.5 else -1.0)
        ray = gt.human.trans_m[start:stop] - camera_centre(cam)
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        out.human.trans_m[start:stop] = out.human.trans_m[start:stop] + dist * ray
        done.append({"kind": "depth_jump", "start": start, "stop": stop, "distance_m": dist})
    return done


def _missing(out: HOISequence, cfg, rng: np.random.Generator) -> list[dict]:
    t, fps = out.num_frames, out.fps
    done = []
    for start in event_starts(rng, np.ones(t, bool), cfg.missing_rate_hz, fps).tolist():
        stop = min(t, start + _frames(rng, cfg.missing_duration_s, fps))
        out.valid[start:stop] = False
        done.append({"kind": "missing", "start": start, "stop": stop})
    if done and not out.valid.any():
        out.valid[0] = True
    return done


def apply_events(
    out: HOISequence, gt: HOISequence, cam: np.ndarray, touch, cfg, rng: np.random.Generator
) -> list[dict]:
    """Apply the failure events of ``cfg`` (a ``NoiseConfig``) to ``out`` in place, in the order flip,
    held_drift, depth_jump, missing; returns one record per event (``kind``, ``start``, ``stop`` and its size).

    Args:
        out: the reconstruction being made (world frame); gt: its ground truth (read only).
        cam: ``camera_from_world`` (4, 4). touch: ``() -> (T, 2) bool`` the hands' GT contact (called only
            when an event needs it).
        rng: the noise's generator (nothing is drawn for a kind whose rate is 0).
    """
    events = []
    if cfg.flip_rate_hz > 0:
        events += _flips(out, touch(), cfg, rng)
    if cfg.held_drift_rate_hz > 0:
        events += _held_drifts(out, gt, cam, touch(), cfg, rng)
    if cfg.depth_jump_rate_hz > 0:
        events += _depth_jumps(out, gt, cam, cfg, rng)
    if cfg.missing_rate_hz > 0:
        events += _missing(out, cfg, rng)
    return events
