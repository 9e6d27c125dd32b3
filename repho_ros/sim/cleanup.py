"""Object pose clean-up of a kinematic reference before it is simulated.

Monocular reconstructions put the object a few centimetres into the floor and tilt a resting object
by tens of degrees. Started from such a frame, the simulation ejects a sunken object and topples a
tilted box before the policy can act. Two corrections, both switchable in ``SimConfig``, make the
reference's object poses physically possible while changing nothing for a clean sequence:

* ``object_above_floor``: a pose whose lowest surface point is below the floor (z = 0) is raised
  until that point is on the floor.
* ``settle_resting_object``: a pose whose lowest point is below ``resting_clearance_m`` is turned, by
  the smallest rotation, into the nearest of the mesh's stable resting poses (``trimesh``) and put on
  the floor; its heading is kept.
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

from repho_ros.data.rotations import matrix_to_quat, quat_to_matrix, rotation_between_vectors
from repho_ros.sim.kinematics import lowest_point_z


def stable_down_directions(mesh: trimesh.Trimesh, scale: float) -> np.ndarray:
    """Unit directions (S, 3), in the object frame, that point down in each stable resting pose."""
    scaled = trimesh.Trimesh(np.asarray(mesh.vertices) * float(scale), np.asarray(mesh.faces), process=False)
    transforms, _ = trimesh.poses.compute_stable_poses(scaled, n_samples=1, threshold=0.0)
    down = np.stack([t[:3, :3].T @ np.array([0.0, 0.0, -1.0]) for t in transforms])
    return down / np.linalg.norm(down, axis=1, keepdims=True)


def settle_rotations(rot: np.ndarray, down_dirs: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) of one resting spell turned, each by the smallest rotation, so that one
    stable down direction (of ``down_dirs`` (S, 3), object frame) points straight down; the heading is
    kept. The direction is the one nearest to straight down over the whole spell, so the object does
    not flip between resting poses from frame to frame."""
    world_down = np.einsum("tij,sj->tsi", rot, down_dirs)  # (T, S, 3)
    best = int(np.argmax(-world_down[..., 2].sum(0)))
    current = world_down[:, best]
    turn = np.stack([rotation_between_vectors(v, np.array([0.0, 0.0, -1.0])) for v in current])
    return turn @ rot


def clean_object_poses(hoi, qpos: np.ndarray, mesh: trimesh.Trimesh, scale: float) -> np.ndarray:
    """A copy of reference states (T, nq) with the object poses corrected as the module describes.

    Args:
        hoi: the HOIModel (its ``cfg`` holds the switches, ``obj.points_m`` the surface sample).
        qpos: (T, nq) states. mesh, scale: the object's template mesh and scale (stable poses).
    """
    cfg, out = hoi.cfg, np.array(qpos, dtype=np.float64)
    o = hoi.obj_qpos.start
    quat = out[:, o + 3:o + 7] / np.linalg.norm(out[:, o + 3:o + 7], axis=1, keepdims=True)
    rot = quat_to_matrix(quat)

    low = lowest_point_z(hoi.obj.points_m, out[:, o:o + 3], rot)
    if cfg.object_above_floor:
        out[:, o + 2] += np.maximum(0.0, -low)
        low = np.maximum(low, 0.0)
    rest = low < cfg.resting_clearance_m
    if cfg.settle_resting_object and rest.any():
        down = stable_down_directions(mesh, scale)
        for a, b in _spells(rest):
            rot[a:b] = settle_rotations(rot[a:b], down)
            out[a:b, o + 3:o + 7] = matrix_to_quat(rot[a:b])
        out[rest, o + 2] -= lowest_point_z(hoi.obj.points_m, out[rest, o:o + 3], rot[rest])  # onto the floor
        out[rest] = push_out_of_body(hoi, out[rest])
    return out


def _spells(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index ranges of the runs of True in a (T,) mask."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def push_out_of_body(hoi, qpos: np.ndarray, iterations: int = 4, max_step_m: float = 0.03,
                     max_shift_m: float = 0.12) -> np.ndarray:
    """States (T, nq) whose object is slid horizontally out of the human geoms it penetrates (per pass
    the horizontal part of the contacts' summed penetration along their normals, at most
    ``max_step_m`` a pass and ``max_shift_m`` in all [m]); a resting object that a noisy reconstruction
    put around the feet would otherwise be kicked away at the first step."""
    m = hoi.model
    data = mujoco.MjData(m)
    out = np.array(qpos, dtype=np.float64)
    o, ob = hoi.obj_qpos.start, hoi.obj_body_id
    for i in range(len(out)):
        start = out[i, o:o + 3].copy()
        for _ in range(iterations):
            data.qpos[:] = out[i]
            mujoco.mj_fwdPosition(m, data)
            shift = np.zeros(3)
            for k in range(data.ncon):
                c = data.contact[k]
                b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
                if ob not in (b1, b2) or 0 in (b1, b2) or c.dist >= 0:
                    continue
                normal = c.frame[:3] * (1.0 if b2 == ob else -1.0)  # the frame normal points from geom1 to geom2
                shift += -c.dist * normal
            shift[2] = 0.0
            size = np.linalg.norm(shift)
            if size < 1e-4:
                break
            moved = out[i, o:o + 3] + shift * min(1.0, max_step_m / size) - start
            out[i, o:o + 3] = start + moved * min(1.0, max_shift_m / max(np.linalg.norm(moved), 1e-12))
    return out
