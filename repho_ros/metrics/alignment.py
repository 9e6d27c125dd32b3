"""Similarity (Umeyama) alignment of a reconstruction onto the ground truth over frame windows.

Window rule (as VisTracker's evaluation): frame ``t`` is aligned with the similarity transform
``y ~ s R x + t`` fitted, by least squares over corresponding points, on frames
``t, t+1, ..., t+w-1`` — truncated at the end of the contiguous run of alignable frames that holds
``t`` (a frame is alignable when both GT and reconstruction are valid). One transform per frame;
windows overlap (a sliding window). Points: the body points and, when GT and reconstruction share
the template, the object samples (otherwise the body points alone).

The fit needs only per-frame sums (count, sum x, sum y, sum y x^T, sum |x|^2), so window sums come
from cumulative sums and every window costs one 3x3 SVD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PointStats:
    """Per-frame sufficient statistics of point pairs (x: reconstruction, y: ground truth).

    Attributes:
        n: (T,) pair counts; sx, sy: (T, 3) sums; syx: (T, 3, 3) sum of y x^T; sxx: (T,) sum |x|^2.
    """

    n: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    syx: np.ndarray
    sxx: np.ndarray

    @staticmethod
    def of(x: np.ndarray, y: np.ndarray) -> PointStats:
        """Statistics of pairs x, y: (T, N, 3) each."""
        return PointStats(
            np.full(x.shape[0], float(x.shape[1])),
            x.sum(1),
            y.sum(1),
            np.matmul(np.swapaxes(y, 1, 2), x),
            np.square(x).sum(axis=(1, 2)),
        )

    def __add__(self, other: PointStats) -> PointStats:
        return PointStats(
            self.n + other.n, self.sx + other.sx, self.sy + other.sy, self.syx + other.syx, self.sxx + other.sxx
        )

    @staticmethod
    def concat(parts: list[PointStats]) -> PointStats:
        return PointStats(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("n", "sx", "sy", "syx", "sxx")))

    def window_sums(self, start: np.ndarray, stop: np.ndarray) -> PointStats:
        """Sums over frames [start[i], stop[i]) for each i."""

        def win(a):
            c = np.concatenate([np.zeros((1,) + a.shape[1:]), np.cumsum(a, axis=0)])
            return c[stop] - c[start]

        return PointStats(win(self.n), win(self.sx), win(self.sy), win(self.syx), win(self.sxx))


def window_bounds(alignable: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame window [start, stop) (T,) each; empty (start == stop) where a frame is not alignable."""
    ok = np.asarray(alignable, bool)
    t = len(ok)
    idx = np.arange(t)
    # end of the run holding each frame: next non-alignable index at or after t
    nxt = np.where(~ok, idx, t)
    run_end = np.minimum.accumulate(nxt[::-1])[::-1]
    stop = np.where(ok, np.minimum(idx + max(int(window), 1), run_end), idx)
    return idx, stop


def similarity_from_stats(st: PointStats) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares similarity per entry: scale (K,), rotation (K, 3, 3), translation (K, 3).

    Minimises sum |y - (s R x + t)|^2 (Umeyama 1991). Entries with no points get the identity.
    """
    n = np.maximum(st.n, 1e-300)
    mx, my = st.sx / n[:, None], st.sy / n[:, None]
    cov = st.syx / n[:, None, None] - np.einsum("ki,kj->kij", my, mx)
    var_x = st.sxx / n - np.einsum("ki,ki->k", mx, mx)
    u, d, vt = np.linalg.svd(cov)
    sign = np.sign(np.linalg.det(u) * np.linalg.det(vt))
    sign[sign == 0] = 1.0
    corr = np.ones_like(d)
    corr[:, 2] = sign
    rot = np.einsum("kij,kj,kjl->kil", u, corr, vt)
    scale = np.einsum("kj,kj->k", d, corr) / np.where(var_x > 0, var_x, 1.0)
    empty = st.n <= 0
    rot[empty], scale[empty] = np.eye(3), 1.0
    trans = my - scale[:, None] * np.einsum("kij,kj->ki", rot, mx)
    trans[empty] = 0.0
    return scale, rot, trans


def umeyama(x: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (s, R (3, 3), t (3,)) that best maps points x (N, 3) onto y (N, 3)."""
    s, r, t = similarity_from_stats(PointStats.of(np.asarray(x, float)[None], np.asarray(y, float)[None]))
    return float(s[0]), r[0], t[0]
