"""``visualization_msgs/MarkerArray`` of one frame so Foxglove / RViz show the scene.

Markers (namespace ``repho``, frame ``world``): id 0 LINE_LIST of the 51 bones (parent -> child
joint), id 1 SPHERE_LIST of the 52 joints, id 2 TRIANGLE_LIST of the object mesh in its template
frame with the marker pose = the object pose and ``scale`` = the object scale. Colours: kinematic
blue, refined green (``color`` argument).
"""

from __future__ import annotations

import numpy as np

from msg_adapters.human import header, pose_dict
from repho_ros.body.skeleton import PARENTS
from repho_ros.data.rotations import matrix_to_quat

LINE_LIST, SPHERE_LIST, TRIANGLE_LIST = 5, 7, 11
COLORS = {"kinematic": (0.2, 0.4, 1.0, 1.0), "refined": (0.1, 0.8, 0.2, 1.0), "ground_truth": (0.6, 0.6, 0.6, 1.0)}
#: Colour (r, g, b, a) of the object mesh.
OBJECT_COLOR = (0.9, 0.6, 0.2, 0.8)


def _point(p: np.ndarray) -> dict:
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def _color(rgba: tuple) -> dict:
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def template_triangles(vertices: np.ndarray, faces: np.ndarray) -> list[dict]:
    """The TRIANGLE_LIST point list (3 points per face) of a template mesh; compute once per sequence."""
    tri = np.asarray(vertices, float)[np.asarray(faces).reshape(-1)]
    return [_point(p) for p in tri]


def markers_msg(
    joints_m: np.ndarray,
    obj_rot: np.ndarray,
    obj_trans_m: np.ndarray,
    obj_scale: float,
    triangles: list[dict],
    stamp_ns: int,
    color: tuple = COLORS["kinematic"],
) -> dict:
    """One frame's MarkerArray dict.

    Args:
        joints_m: (52, 3) joint world positions [m].
        obj_rot, obj_trans_m: object pose (3, 3), (3,) [m].
        obj_scale: template scale.
        triangles: from :func:`template_triangles`.
        stamp_ns: frame stamp [ns].
    """
    ident = pose_dict(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    bones = []
    for j in range(1, len(PARENTS)):
        bones += [_point(joints_m[PARENTS[j]]), _point(joints_m[j])]
    # (type, pose, scale (x, y, z), colour, points) of the markers with ids 0, 1, 2
    markers = [
        (LINE_LIST, ident, (0.01, 0.0, 0.0), color, bones),
        (SPHERE_LIST, ident, (0.025, 0.025, 0.025), color, [_point(p) for p in joints_m]),
        (
            TRIANGLE_LIST,
            pose_dict(np.asarray(obj_trans_m, float), matrix_to_quat(obj_rot)),
            (obj_scale, obj_scale, obj_scale),
            OBJECT_COLOR,
            triangles,
        ),
    ]
    hdr = header(stamp_ns)
    return {
        "markers": [
            {
                "header": hdr,
                "ns": "repho",
                "action": 0,
                "frame_locked": False,
                "id": marker_id,
                "type": marker_type,
                "pose": pose,
                "scale": _point(scale),
                "color": _color(rgba),
                "points": points,
            }
            for marker_id, (marker_type, pose, scale, rgba, points) in enumerate(markers)
        ]
    }
