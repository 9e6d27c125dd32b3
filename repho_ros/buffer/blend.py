"""Blending of simulator states, and the ramp weights that splice a segment into a tracking target.

The buffer knows states only as flat arrays in the HOI model's layout (``repho_ros.sim.model``):
``qpos`` (nq,) = pelvis position (0:3), pelvis quaternion (3:7, w x y z), hinge angles (7 : nq-7) [rad],
object position (nq-7 : nq-4), object quaternion (nq-4 : nq); ``qvel`` (nv,) is blended linearly.
Blending interpolates positions linearly, hinge angles along the wrapped difference, and quaternions
by normalised linear interpolation in the same hemisphere (exact enough for the nearby states it
is used on: a segment and the target it replaces at the same frame).
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import wrap_angle


def quaternion_columns(nq: int) -> tuple[slice, slice]:
    """The pelvis and object quaternion columns of a ``qpos`` with ``nq`` entries."""
    return slice(3, 7), slice(nq - 4, nq)


def blend_qpos(a: np.ndarray, b: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """States (n, nq) from ``a`` (w = 0) to ``b`` (w = 1); ``w`` scalar or (n,)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    nq = a.shape[-1]
    w = np.broadcast_to(np.asarray(w, np.float64), a.shape[:-1])[..., None]
    out = a + w * (b - a)
    hinges = slice(7, nq - 7)
    out[..., hinges] = a[..., hinges] + w * wrap_angle(b[..., hinges] - a[..., hinges])
    for q in quaternion_columns(nq):
        qa, qb = a[..., q], b[..., q]
        sign = np.where((qa * qb).sum(-1, keepdims=True) < 0, -1.0, 1.0)
        mixed = qa + w * (sign * qb - qa)
        out[..., q] = mixed / np.linalg.norm(mixed, axis=-1, keepdims=True)
    return out


def blend_qvel(a: np.ndarray, b: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """Velocities (n, nv) from ``a`` (w = 0) to ``b`` (w = 1), linearly."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    w = np.broadcast_to(np.asarray(w, np.float64), a.shape[:-1])[..., None]
    return a + w * (b - a)


def ramp_weights(first: int, last: int, num_frames: int, blend_frames: int) -> np.ndarray:
    """(last - first + 1,) weights of a segment covering frames ``first..last`` of a ``num_frames`` clip.

    1 inside; over the ``blend_frames`` frames at each end that is not a clip end, the weight rises
    ``1/(B+1), 2/(B+1), ..., B/(B+1)`` (B = ``blend_frames``), so the spliced target moves from the
    old one to the segment in equal steps. A segment shorter than both ramps gets the lower of the
    two ramps at each frame.
    """
    n = last - first + 1
    w = np.ones(n)
    b = max(int(blend_frames), 0)
    if b == 0:
        return w
    steps = np.arange(1, n + 1, dtype=np.float64) / (b + 1)
    if first > 0:
        w = np.minimum(w, steps)
    if last < num_frames - 1:
        w = np.minimum(w, steps[::-1])
    return np.clip(w, 0.0, 1.0)
