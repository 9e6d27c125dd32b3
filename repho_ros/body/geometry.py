"""Collision shapes of the built-in humanoid, and a body surface sampled on them.

One list of shapes serves both the MuJoCo model (``repho_ros.sim``) and the surface points used by
the contact/penetration metrics, so the two agree. Shapes are given in each joint's local frame
(canonical Y-up rest frame, see ``skeleton.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND, Skeleton


@dataclass(frozen=True)
class Shape:
    """One primitive attached to a joint's body.

    Attributes:
        body: joint index (0..51).
        kind: ``"capsule"``, ``"sphere"`` or ``"box"``.
        p0: (3,) capsule start, sphere/box centre, metres in the body frame.
        p1: (3,) capsule end (ignored for sphere/box).
        size: radius for capsule/sphere; (3,) half extents for a box.
    """

    body: int
    kind: str
    p0: tuple
    p1: tuple
    size: tuple


def _cap(body, a, b, r):
    return Shape(body, "capsule", tuple(np.round(a, 5)), tuple(np.round(b, 5)), (r,))


def build_shapes(skel: Skeleton) -> list[Shape]:
    """The humanoid's primitives (InterMimic-like: capsules, sphere pelvis/head, box feet/palms)."""
    off = skel.offsets_m
    shapes: list[Shape] = [Shape(0, "sphere", (0.0, -0.01, -0.01), (0, 0, 0), (0.095,))]
    for hip, knee, ankle, foot in ((1, 4, 7, 10), (2, 5, 8, 11)):
        shapes.append(_cap(hip, 0.08 * off[knee], 0.88 * off[knee], 0.065))
        shapes.append(_cap(knee, 0.06 * off[ankle], 0.88 * off[ankle], 0.05))
        # The foot box spans heel to toe base; its sole is 9 cm below the ankle joint.
        fz = off[foot][2]
        shapes.append(
            Shape(
                ankle,
                "box",
                (off[foot][0] * 0.5, -0.055, 0.5 * (fz - 0.06)),
                (0, 0, 0),
                (0.045, 0.035, 0.5 * (fz + 0.06)),
            )
        )
        toe_bottom = -0.09 - off[foot][1]
        shapes.append(
            Shape(
                foot,
                "box",
                (0.0, 0.5 * toe_bottom + 0.005, 0.03),
                (0, 0, 0),
                (0.045, 0.5 * abs(toe_bottom) + 0.005, 0.03),
            )
        )
    shapes.append(_cap(3, (-0.065, 0.05, -0.005), (0.065, 0.05, -0.005), 0.08))
    shapes.append(_cap(6, (-0.07, 0.04, 0.0), (0.07, 0.04, 0.0), 0.085))
    shapes.append(_cap(9, (-0.08, 0.09, -0.01), (0.08, 0.09, -0.01), 0.08))
    shapes.append(_cap(12, 0.1 * off[15], 0.9 * off[15], 0.05))
    shapes.append(Shape(15, "sphere", (0.0, 0.09, 0.015), (0, 0, 0), (0.1,)))
    for collar, sh, elbow, wrist in ((13, 16, 18, 20), (14, 17, 19, 21)):
        shapes.append(_cap(collar, 0.25 * off[sh], 0.8 * off[sh], 0.05))
        shapes.append(_cap(sh, 0.1 * off[elbow], 0.9 * off[elbow], 0.048))
        shapes.append(_cap(elbow, 0.05 * off[wrist], 0.92 * off[wrist], 0.04))
        sign = 1.0 if wrist == 20 else -1.0
        shapes.append(Shape(wrist, "box", (sign * 0.05, -0.005, 0.0), (0, 0, 0), (0.05, 0.016, 0.042)))
    for hand in (LEFT_HAND[1:], RIGHT_HAND[1:]):
        for j in hand:
            children = skel.children(j)
            if children:
                end = off[children[0]]
            else:  # fingertip: extend along the parent bone direction
                d = off[j] / max(np.linalg.norm(off[j]), 1e-9)
                end = 0.02 * d
            shapes.append(_cap(j, 0.1 * end, 0.9 * end, 0.0095 if j % 3 else 0.0085))
    return shapes


def shape_area(s: Shape) -> float:
    """Surface area [m^2] of a primitive."""
    if s.kind == "sphere":
        return 4 * np.pi * s.size[0] ** 2
    if s.kind == "capsule":
        r, length = s.size[0], float(np.linalg.norm(np.subtract(s.p1, s.p0)))
        return 4 * np.pi * r**2 + 2 * np.pi * r * length
    hx, hy, hz = s.size
    return 8 * (hx * hy + hy * hz + hx * hz)


def shape_volume(s: Shape) -> float:
    """Volume [m^3] of a primitive."""
    if s.kind == "sphere":
        return 4.0 / 3.0 * np.pi * s.size[0] ** 3
    if s.kind == "capsule":
        r, length = s.size[0], float(np.linalg.norm(np.subtract(s.p1, s.p0)))
        return 4.0 / 3.0 * np.pi * r**3 + np.pi * r**2 * length
    return 8.0 * float(np.prod(s.size))


def _sample_shape(s: Shape, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n points (n, 3) and outward normals (n, 3) uniformly on one primitive's surface."""
    if s.kind == "sphere":
        nrm = rng.normal(size=(n, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        return np.asarray(s.p0) + s.size[0] * nrm, nrm
    if s.kind == "capsule":
        a, b, r = np.asarray(s.p0), np.asarray(s.p1), s.size[0]
        axis = b - a
        length = np.linalg.norm(axis)
        u = axis / max(length, 1e-9)
        tmp = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
        v = np.cross(u, tmp)
        v /= np.linalg.norm(v)
        w = np.cross(u, v)
        cyl_frac = (2 * np.pi * r * length) / shape_area(s)
        on_cyl = rng.random(n) < cyl_frac
        nrm = rng.normal(size=(n, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        phi = rng.random(n) * 2 * np.pi
        radial = np.cos(phi)[:, None] * v + np.sin(phi)[:, None] * w
        t = rng.random(n)[:, None]
        end = np.where((nrm @ u)[:, None] > 0, b, a)
        pts = np.where(on_cyl[:, None], a + t * axis + r * radial, end + r * nrm)
        nrms = np.where(on_cyl[:, None], radial, nrm)
        return pts, nrms
    half = np.asarray(s.size)
    areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
    face_axis = rng.choice(3, size=n, p=areas / areas.sum())
    sign = rng.choice([-1.0, 1.0], size=n)
    local = (rng.random((n, 3)) * 2 - 1) * half
    local[np.arange(n), face_axis] = sign * half[face_axis]
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), face_axis] = sign
    return np.asarray(s.p0) + local, nrm


@dataclass(frozen=True)
class BodySurface:
    """Points sampled on the humanoid's shapes, in their joints' local frames.

    Attributes:
        joint: (P,) joint index each point is attached to.
        local_pos_m: (P, 3) point position in that joint's frame.
        local_normal: (P, 3) outward unit normal in that joint's frame.
        is_hand: (P,) True for points on wrists and fingers.
    """

    joint: np.ndarray
    local_pos_m: np.ndarray
    local_normal: np.ndarray
    is_hand: np.ndarray

    def world(self, joint_pos_m: np.ndarray, joint_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posed points. joint_pos_m (..., 52, 3), joint_rot (..., 52, 3, 3) -> (..., P, 3) x2."""
        rot = joint_rot[..., self.joint, :, :]
        pts = np.einsum("...pij,pj->...pi", rot, self.local_pos_m) + joint_pos_m[..., self.joint, :]
        nrm = np.einsum("...pij,pj->...pi", rot, self.local_normal)
        return pts, nrm


def sample_body_surface(skel: Skeleton, num_points: int = 3000, seed: int = 0) -> BodySurface:
    """Sample ``num_points`` on the body shapes, area-weighted, with a fixed ``seed``.

    Points that fall inside another shape of the body are kept (they matter little for
    distance metrics and keep the sampling simple and deterministic).
    """
    rng = np.random.default_rng(seed)
    shapes = build_shapes(skel)
    areas = np.array([shape_area(s) for s in shapes])
    counts = np.maximum(1, np.round(num_points * areas / areas.sum()).astype(int))
    joint, pos, nrm = [], [], []
    for s, n in zip(shapes, counts):
        p, q = _sample_shape(s, int(n), rng)
        joint.append(np.full(int(n), s.body))
        pos.append(p)
        nrm.append(q)
    joint_arr = np.concatenate(joint)
    hand = set(LEFT_HAND) | set(RIGHT_HAND)
    return BodySurface(joint_arr, np.concatenate(pos), np.concatenate(nrm), np.isin(joint_arr, sorted(hand)))


def total_volume(skel: Skeleton) -> float:
    """Sum of shape volumes [m^3] (overlaps counted twice), for setting a density."""
    return float(sum(shape_volume(s) for s in build_shapes(skel)))


def mass_points(skel: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's mass as one point per shape, at uniform density (as ``repho_ros.sim`` builds it).

    Returns ``(joint (S,), local_centre_m (S, 3), mass_share (S,))``: each shape's joint, its centroid in
    that joint's frame, and its share of the total volume (sums to 1).
    """
    shapes = build_shapes(skel)
    vol = np.array([shape_volume(s) for s in shapes])
    centre = np.array([np.asarray(s.p0) if s.kind != "capsule" else 0.5 * np.add(s.p0, s.p1) for s in shapes])
    return np.array([s.body for s in shapes]), centre, vol / vol.sum()


def centre_of_mass(skel: Skeleton, joint_pos_m: np.ndarray, joint_rot: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass (..., 3) [m] of posed joints: joint_pos_m (..., 52, 3), joint_rot (..., 52, 3, 3)."""
    joint, centre, share = mass_points(skel)
    pts = np.einsum("...sij,sj->...si", joint_rot[..., joint, :, :], centre) + joint_pos_m[..., joint, :]
    return np.einsum("...si,s->...i", pts, share)
