"""Procedural object templates with BEHAVE / InterCap names and BEHAVE-like sizes.

Every template is a union of simple parts (axis-aligned boxes, one sphere or one cylinder) in
metres, turned into a closed, watertight triangle mesh and mean-centred (vertex mean at the
origin, as BEHAVE's object parameters expect). Box unions are meshed exactly on the grid of their
face planes, so overlapping or touching boxes give one manifold surface without a boolean library.
The parts also give an analytic signed distance (:func:`template_sdf`), which the generator and the
tests use instead of slower mesh queries.

Template axes: x = width, y = depth, z = up when the object stands as intended.
Masses and densities are the simulator's business.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import trimesh

from repho_ros.errors import UnknownObjectError

#: The 20 BEHAVE objects.
BEHAVE_OBJECT_NAMES: tuple[str, ...] = (
    "backpack",
    "basketball",
    "boxlarge",
    "boxlong",
    "boxmedium",
    "boxsmall",
    "boxtiny",
    "chairblack",
    "chairwood",
    "keyboard",
    "monitor",
    "plasticcontainer",
    "stool",
    "suitcase",
    "tablesmall",
    "tablesquare",
    "toolbox",
    "trashbin",
    "yogaball",
    "yogamat",
)
#: The 10 InterCap objects, in their ``objNN`` order.
INTERCAP_OBJECT_NAMES: tuple[str, ...] = (
    "suitcase",
    "skateboard",
    "soccerball",
    "umbrella",
    "racket",
    "toolbox",
    "chair",
    "fantabottle",
    "cup",
    "stool",
)
#: Every BEHAVE and InterCap object name (27 unique). All of them have a procedural template here
#: (``OBJECT_NAMES``); the generator's kinds use the boxes, stool, chairs, balls, toolbox and suitcase.
KNOWN_OBJECT_NAMES: tuple[str, ...] = tuple(sorted(set(BEHAVE_OBJECT_NAMES) | set(INTERCAP_OBJECT_NAMES)))


@dataclass(frozen=True)
class Part:
    """One primitive of a template, in the template frame [m].

    Attributes:
        kind: ``"box"``, ``"sphere"`` or ``"cylinder"``.
        centre: (3,) centre.
        half: (3,) half extents for a box; (r, r, r) for a sphere; for a cylinder the half length
            on its ``axis`` entry and the radius on the other two.
        axis: a cylinder's axis (0 = x, 1 = y, 2 = z).
    """

    kind: str
    centre: tuple
    half: tuple
    axis: int = 2


@dataclass(frozen=True)
class Template:
    """A procedural object: its parts and its closed mesh (both mean-centred)."""

    name: str
    parts: tuple[Part, ...]
    mesh: trimesh.Trimesh

    @property
    def extents_m(self) -> np.ndarray:
        """(3,) bounding-box size [m]."""
        return np.asarray(self.mesh.extents, dtype=np.float64)


def _box(lo, hi) -> Part:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Part("box", tuple((lo + hi) / 2), tuple((hi - lo) / 2))


def _grounded_box(size, z0=0.0, xy=(0.0, 0.0)) -> Part:
    """A box of ``size`` (3,) whose bottom is at ``z0``, centred at ``xy``."""
    sx, sy, sz = size
    return _box((xy[0] - sx / 2, xy[1] - sy / 2, z0), (xy[0] + sx / 2, xy[1] + sy / 2, z0 + sz))


def _legs(width, depth, height, leg, inset=0.0) -> list[Part]:
    """Four square legs of side ``leg`` from z = 0 to ``height`` under a width x depth top."""
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx = sx * (width / 2 - inset - leg / 2)
            cy = sy * (depth / 2 - inset - leg / 2)
            out.append(_grounded_box((leg, leg, height), 0.0, (cx, cy)))
    return out


def _handle(top_z, span, post=0.025, height=0.045, bar=0.025, y=0.0) -> list[Part]:
    """A carrying handle (two posts and a bar) standing on a top face at ``top_z``."""
    posts = [_grounded_box((post, post, height), top_z, (s * span / 2, y)) for s in (-1, 1)]
    grip = _grounded_box((span + post, bar, bar), top_z + height, (0.0, y))
    return posts + [grip]


def _specs() -> dict[str, list[Part]]:
    """Parts of every template, before centring."""
    chair_seat_h, chair_w = 0.46, 0.44
    wood_chair = _legs(chair_w, chair_w, chair_seat_h - 0.03, 0.035) + [
        _grounded_box((chair_w, chair_w, 0.03), chair_seat_h - 0.03),
        _grounded_box((chair_w, 0.03, 0.45), chair_seat_h, (0.0, -chair_w / 2 + 0.015)),
    ]
    return {
        "backpack": [_grounded_box((0.32, 0.16, 0.44)), _grounded_box((0.26, 0.06, 0.26), 0.04, (0.0, 0.11))],
        "basketball": [Part("sphere", (0.0, 0.0, 0.0), (0.12,) * 3)],
        "boxlarge": [_grounded_box((0.56, 0.44, 0.46))],
        "boxlong": [_grounded_box((0.24, 0.22, 0.78))],
        "boxmedium": [_grounded_box((0.42, 0.32, 0.30))],
        "boxsmall": [_grounded_box((0.32, 0.25, 0.22))],
        "boxtiny": [_grounded_box((0.22, 0.16, 0.13))],
        "chairblack": [
            _grounded_box((0.56, 0.56, 0.05)),
            _grounded_box((0.07, 0.07, 0.38), 0.05),
            _grounded_box((0.50, 0.48, 0.08), 0.43),
            _grounded_box((0.48, 0.06, 0.55), 0.51, (0.0, -0.21)),
        ],
        "chairwood": wood_chair,
        "chair": wood_chair,
        "keyboard": [_grounded_box((0.44, 0.14, 0.025)), _grounded_box((0.44, 0.03, 0.01), 0.025, (0.0, 0.055))],
        "monitor": [
            _grounded_box((0.22, 0.18, 0.02)),
            _grounded_box((0.04, 0.03, 0.14), 0.02, (0.0, -0.04)),
            _grounded_box((0.55, 0.04, 0.34), 0.12, (0.0, -0.02)),
        ],
        "plasticcontainer": [_grounded_box((0.50, 0.36, 0.28)), _grounded_box((0.52, 0.38, 0.02), 0.28)],
        "stool": _legs(0.36, 0.36, 0.42, 0.035, inset=0.02) + [_grounded_box((0.36, 0.36, 0.04), 0.42)],
        "suitcase": [_grounded_box((0.42, 0.24, 0.62))] + _handle(0.62, 0.14),
        "tablesmall": _legs(0.50, 0.50, 0.47, 0.04) + [_grounded_box((0.50, 0.50, 0.03), 0.47)],
        "tablesquare": _legs(0.80, 0.80, 0.70, 0.05, inset=0.03) + [_grounded_box((0.80, 0.80, 0.04), 0.70)],
        "toolbox": [_grounded_box((0.40, 0.20, 0.20))] + _handle(0.20, 0.16, height=0.05),
        "trashbin": [Part("cylinder", (0.0, 0.0, 0.20), (0.15, 0.15, 0.20))],
        "yogaball": [Part("sphere", (0.0, 0.0, 0.0), (0.32,) * 3)],
        "yogamat": [Part("cylinder", (0.0, 0.0, 0.075), (0.31, 0.075, 0.075), axis=0)],
        "skateboard": [_grounded_box((0.80, 0.21, 0.015), 0.085)]
        + [_grounded_box((0.06, 0.05, 0.04), 0.045, (s * 0.27, 0.0)) for s in (-1, 1)]
        + [_grounded_box((0.20, 0.05, 0.05), 0.0, (s * 0.27, 0.0)) for s in (-1, 1)],
        "soccerball": [Part("sphere", (0.0, 0.0, 0.0), (0.11,) * 3)],
        "umbrella": [
            _grounded_box((0.03, 0.03, 0.12)),
            _grounded_box((0.015, 0.015, 0.85), 0.12),
            _grounded_box((0.07, 0.07, 0.55), 0.30),
        ],
        "racket": [
            _grounded_box((0.03, 0.025, 0.20)),
            _grounded_box((0.03, 0.02, 0.08), 0.20),
            _grounded_box((0.24, 0.02, 0.30), 0.28),
        ],
        "fantabottle": [Part("cylinder", (0.0, 0.0, 0.125), (0.04, 0.04, 0.125))],
        "cup": [Part("cylinder", (0.0, 0.0, 0.05), (0.045, 0.045, 0.05))],
    }


def union_of_boxes_mesh(parts: list[Part]) -> trimesh.Trimesh:
    """Closed triangle mesh of the union of axis-aligned boxes.

    The space is cut by every box face plane into a grid of cells; a cell is solid if its centre lies
    in any box, and each face between a solid and an empty cell becomes two outward-facing triangles.
    Vertices are grid points, so neighbouring faces share edges exactly (watertight, no T-junctions).
    """
    lo = np.array([np.subtract(p.centre, p.half) for p in parts])
    hi = np.array([np.add(p.centre, p.half) for p in parts])
    grid = [np.unique(np.round(np.concatenate([lo[:, a], hi[:, a]]), 9)) for a in range(3)]
    mids = [0.5 * (g[1:] + g[:-1]) for g in grid]
    cx, cy, cz = np.meshgrid(*mids, indexing="ij")
    centres = np.stack([cx, cy, cz], -1)
    solid = np.zeros(cx.shape, bool)
    for a, b in zip(lo, hi):
        solid |= np.all((centres > a) & (centres < b), axis=-1)
    padded = np.pad(solid, 1)
    shape = tuple(len(g) for g in grid)
    quads = []
    for axis in range(3):
        b_ax, c_ax = (axis + 1) % 3, (axis + 2) % 3
        lower = np.take(padded, range(0, padded.shape[axis] - 1), axis=axis)
        upper = np.take(padded, range(1, padded.shape[axis]), axis=axis)
        sl = [slice(1, -1)] * 3
        sl[axis] = slice(None)
        lower, upper = lower[tuple(sl)], upper[tuple(sl)]
        for sign, mask in ((1, lower & ~upper), (-1, upper & ~lower)):
            for idx in np.argwhere(mask):
                plane = idx[axis]
                corners = []
                for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    g = [0, 0, 0]
                    g[axis], g[b_ax], g[c_ax] = plane, idx[b_ax] + du, idx[c_ax] + dv
                    corners.append(np.ravel_multi_index(g, shape))
                quads.append(corners if sign > 0 else corners[::-1])
    quads = np.array(quads, dtype=np.int64)
    faces = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    used, inverse = np.unique(faces, return_inverse=True)
    gi = np.array(np.unravel_index(used, shape)).T
    verts = np.stack([grid[a][gi[:, a]] for a in range(3)], -1)
    return trimesh.Trimesh(verts, inverse.reshape(-1, 3), process=False)


def _part_mesh(part: Part) -> trimesh.Trimesh:
    if part.kind == "sphere":
        sub = 4 if part.half[0] > 0.2 else 3
        mesh = trimesh.creation.icosphere(subdivisions=sub, radius=part.half[0])
    else:  # cylinder
        axis = part.axis
        radius = float(np.delete(np.asarray(part.half), axis)[0])
        mesh = trimesh.creation.cylinder(radius=radius, height=2 * part.half[axis], sections=32)
        # proper rotations taking the cylinder's z axis onto x or y (winding stays outward)
        to_axis = {0: [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], 1: [[1, 0, 0], [0, 0, 1], [0, -1, 0]], 2: np.eye(3)}[axis]
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices) @ np.asarray(to_axis, float).T, mesh.faces, process=False)
    return trimesh.Trimesh(np.asarray(mesh.vertices) + np.asarray(part.centre), mesh.faces, process=False)


def _build(name: str, parts: list[Part]) -> Template:
    if all(p.kind == "box" for p in parts):
        mesh = union_of_boxes_mesh(parts)
    elif len(parts) == 1:
        mesh = _part_mesh(parts[0])
    else:
        raise ValueError(f"template {name}: only box unions or a single round part are supported")
    mean = np.asarray(mesh.vertices).mean(axis=0)
    verts = np.asarray(mesh.vertices) - mean
    centred = tuple(Part(p.kind, tuple(np.subtract(p.centre, mean)), p.half, p.axis) for p in parts)
    return Template(name, centred, trimesh.Trimesh(verts, mesh.faces, process=False))


@cache
def _template_cached(name: str) -> Template:
    specs = _specs()
    if name not in specs:
        raise UnknownObjectError(
            "repho_ros.synth.objects", f"unknown object {name!r}; known: {', '.join(OBJECT_NAMES)}", "object"
        )
    return _build(name, specs[name])


#: Names with a procedural template (every BEHAVE and InterCap name).
OBJECT_NAMES: tuple[str, ...] = tuple(sorted(_specs()))


def template(name: str) -> Template:
    """The procedural template of ``name`` (parts and mesh; shared, do not modify)."""
    return _template_cached(str(name))


def make_object(name: str) -> trimesh.Trimesh:
    """A fresh copy of the mean-centred, watertight template mesh of ``name`` [m].

    Raises:
        UnknownObjectError: ``name`` has no template; the message lists the known names.
    """
    mesh = template(name).mesh
    return trimesh.Trimesh(np.array(mesh.vertices), np.array(mesh.faces), process=False)


def parts_sdf(parts: tuple[Part, ...], points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of points (..., 3) in the template frame to the union of ``parts``.

    Negative inside. Exact outside; inside a union of overlapping parts it is the depth in the
    deepest single part (a lower bound of the true depth). Spheres and cylinders are the ideal
    shapes (their meshes lie within 1 mm inside them).
    """
    p = np.asarray(points, dtype=np.float64)
    best = np.full(p.shape[:-1], np.inf)
    for part in parts:
        q = p - np.asarray(part.centre)
        if part.kind == "sphere":
            d = np.linalg.norm(q, axis=-1) - part.half[0]
        else:
            if part.kind == "box":
                e = np.abs(q) - np.asarray(part.half)
            else:  # cylinder: a 2-D box in (radial, axial)
                ax = part.axis
                radial = np.linalg.norm(np.delete(q, ax, axis=-1), axis=-1)
                r = float(np.delete(np.asarray(part.half), ax)[0])
                e = np.stack([radial - r, np.abs(q[..., ax]) - part.half[ax]], -1)
            outside = np.linalg.norm(np.maximum(e, 0.0), axis=-1)
            d = outside + np.minimum(e.max(axis=-1), 0.0)
        best = np.minimum(best, d)
    return best


def template_sdf(name: str, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] (negative inside) of template-frame points (..., 3) to object ``name``."""
    return parts_sdf(template(name).parts, points)


def is_procedural_mesh(name: str, mesh: trimesh.Trimesh) -> bool:
    """True when ``mesh`` is exactly the procedural template of ``name`` (so :func:`template_sdf` applies)."""
    if name not in OBJECT_NAMES:
        return False
    ref = template(name).mesh
    v = np.asarray(mesh.vertices)
    return v.shape == ref.vertices.shape and np.allclose(v, ref.vertices, atol=1e-9, rtol=0.0)
