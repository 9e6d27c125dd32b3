"""Exact nearest-point queries against a fixed point set, compiled (numba, single-threaded).

:class:`PointTree` is a balanced kd-tree over P points (P ~ 1024 object surface points): index
ranges are halved at their median along the widest axis of their bounding box down to leaves of at
most ``LEAF_SIZE`` points, and every node keeps the tight bounding box of its points, so a query
skips a subtree as soon as that box is farther than the best point found. The answer is the exact
nearest point (the same as ``scipy.spatial.cKDTree.query``, except which of several exactly
equidistant points is returned). The plain-numpy reference is
:class:`repho_ros.sim.kinematics.SurfaceQuery` (cKDTree).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Most points in a leaf.
LEAF_SIZE = 8


class PointTree:
    """Balanced kd-tree over points (P, 3).

    Attributes (M nodes, node 0 the root):
        pts: (P, 3) the points in leaf order; ``index``: (P,) their rows in the input.
        boxes: (M, 6) bounding box of each node's points (low x y z, high x y z).
        nodes: (M, 4) int64: children left, right (-1 at leaves) and the node's range start, end in ``pts``.
    """

    def __init__(self, points: np.ndarray, leaf_size: int = LEAF_SIZE):
        points = np.ascontiguousarray(points, np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 1:
            raise ValueError(f"PointTree needs points (P >= 1, 3), got {points.shape}")
        order = np.arange(points.shape[0])
        lo, hi, left, right, start, end = [], [], [], [], [], []

        def build(s: int, e: int) -> int:
            node = len(lo)
            p = points[order[s:e]]
            lo.append(p.min(0))
            hi.append(p.max(0))
            left.append(-1)
            right.append(-1)
            start.append(s)
            end.append(e)
            if e - s > leaf_size:
                axis = int(np.argmax(hi[node] - lo[node]))
                order[s:e] = order[s:e][np.argsort(p[:, axis], kind="stable")]
                mid = (s + e) // 2
                left[node] = build(s, mid)
                right[node] = build(mid, e)
            return node

        build(0, points.shape[0])
        self.index = order
        self.pts = np.ascontiguousarray(points[order])
        self.boxes = np.ascontiguousarray(np.concatenate([np.array(lo), np.array(hi)], 1))
        self.nodes = np.ascontiguousarray(np.stack([left, right, start, end], 1).astype(np.int64))

    @property
    def arrays(self) -> tuple:
        """The arrays the compiled queries take, in their order (pts, index, boxes, nodes)."""
        return self.pts, self.index, self.boxes, self.nodes

    def query(self, q: np.ndarray) -> np.ndarray:
        """Rows (Q,) of the input points nearest to query points (Q, 3)."""
        q = np.ascontiguousarray(q, np.float64).reshape(-1, 3)
        out = np.empty(q.shape[0], np.int64)
        query_many(*self.arrays, q, out)
        return out


@njit(cache=True, inline="always")
def _box_d2(boxes, node, x, y, z):
    """Squared distance [m^2] from (x, y, z) to the bounding box of ``node`` (0 inside)."""
    tx = max(boxes[node, 0] - x, 0.0, x - boxes[node, 3])
    ty = max(boxes[node, 1] - y, 0.0, y - boxes[node, 4])
    tz = max(boxes[node, 2] - z, 0.0, z - boxes[node, 5])
    return tx * tx + ty * ty + tz * tz


@njit(cache=True, inline="always")
def nearest(pts, index, boxes, nodes, x, y, z, stack, stack_d2):
    """Input row of the point nearest to (x, y, z), scanning leaves nearest-box first.

    ``stack`` (>= depth + 1,) int64 and ``stack_d2`` (same,) float64: scratch (see :func:`scratch`).
    """
    best, best_k = np.inf, 0
    sp = 0
    stack[0], stack_d2[0] = 0, 0.0
    while sp >= 0:
        node, bound = stack[sp], stack_d2[sp]
        sp -= 1
        if bound >= best:
            continue
        while nodes[node, 0] >= 0:  # walk down, pushing the farther child if it may still hold a nearer point
            a, b = nodes[node, 0], nodes[node, 1]
            da, db = _box_d2(boxes, a, x, y, z), _box_d2(boxes, b, x, y, z)
            if db < da:
                a, b, da, db = b, a, db, da
            if db < best:
                sp += 1
                stack[sp], stack_d2[sp] = b, db
            if da >= best:
                node = -1
                break
            node = a
        if node < 0:
            continue
        for k in range(nodes[node, 2], nodes[node, 3]):
            dx, dy, dz = pts[k, 0] - x, pts[k, 1] - y, pts[k, 2] - z
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < best:
                best, best_k = d2, k
    return index[best_k]


@njit(cache=True)
def scratch():
    """Stack scratch for :func:`nearest` (enough for any balanced tree of < 2^60 leaves)."""
    return np.empty(64, np.int64), np.empty(64)


@njit(cache=True)
def query_many(pts, index, boxes, nodes, q, out):
    """Rows ``out`` (Q,) of the points nearest to query points q (Q, 3)."""
    stack, stack_d2 = scratch()
    for i in range(q.shape[0]):
        out[i] = nearest(pts, index, boxes, nodes, q[i, 0], q[i, 1], q[i, 2], stack, stack_d2)


@njit(cache=True, inline="always")
def surface_vector(tree, obj_pos, obj_rot, q, out, stack, stack_d2):
    """Vector ``out`` (3,) [m, world frame] from query point ``q`` (3,) [m] to its nearest object point.

    tree: ``(pts, index, boxes, nodes, points_m)``, the :attr:`PointTree.arrays` of the tree over
    ``points_m`` (P, 3), the object-frame points; obj_pos (3,) [m], obj_rot (3, 3) world from object. Same arithmetic as
    :meth:`SurfaceQuery.vectors`: the query is taken
    into the object frame (``R^T (q - t)``), the difference to the nearest point back to the world.
    """
    pts, index, boxes, nodes, points_m = tree
    ux, uy, uz = q[0] - obj_pos[0], q[1] - obj_pos[1], q[2] - obj_pos[2]
    lx = ux * obj_rot[0, 0] + uy * obj_rot[1, 0] + uz * obj_rot[2, 0]
    ly = ux * obj_rot[0, 1] + uy * obj_rot[1, 1] + uz * obj_rot[2, 1]
    lz = ux * obj_rot[0, 2] + uy * obj_rot[1, 2] + uz * obj_rot[2, 2]
    k = nearest(pts, index, boxes, nodes, lx, ly, lz, stack, stack_d2)
    ex, ey, ez = points_m[k, 0] - lx, points_m[k, 1] - ly, points_m[k, 2] - lz
    for a in range(3):
        out[a] = ex * obj_rot[a, 0] + ey * obj_rot[a, 1] + ez * obj_rot[a, 2]


@njit(cache=True)
def surface_vectors(pts, index, boxes, nodes, points_m, query_world, obj_pos, obj_rot, out):
    """Vectors ``out`` (N, Q, 3) [m] from query points (N, Q, 3) to their nearest object points, objects
    posed by obj_pos (N, 3) [m], obj_rot (N, 3, 3)."""
    stack, stack_d2 = scratch()
    tree = (pts, index, boxes, nodes, points_m)
    for n in range(query_world.shape[0]):
        for i in range(query_world.shape[1]):
            surface_vector(tree, obj_pos[n], obj_rot[n], query_world[n, i], out[n, i], stack, stack_d2)
