"""Object pose clean-up of a kinematic reference before it is simulated.

Monocular reconstructions put the object a few centimetres into the floor and tilt a resting object
by tens of degrees. Started from such a frame, the simulation ejects a sunken object and topples a
tilted box before the policy can act. The corrections, each switchable in ``SimConfig``, make the
reference's object poses physically possible while changing nothing for a clean sequence:

* ``object_above_floor``: a pose whose lowest surface point is below the floor (z = 0) is raised
  until that point is on the floor.
* ``settle_resting_object``: a pose whose lowest point is below ``resting_clearance_m`` (or below
  ``unsupported_object_max_m`` while no hand is near it: nothing holds it up) is turned, by the smallest
  rotation, into the nearest of the mesh's stable resting poses (``trimesh``) and put on the floor; its
  heading is kept.
* ``carry_seat_min_height_m``: first, an object in the air is moved onto the two hands that hold it up,
  and rests where they pick it up and put it down (:mod:`repho_ros.sim.rigid_hold`).
"""

from __future__ import annotations

import mujoco
import numpy as np
import trimesh

from repho_ros.data.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quat,
    quat_to_matrix,
    rotation_between_vectors,
)
from repho_ros.sim.kinematics import lowest_point_z
from repho_ros.sim.rigid_hold import seat_in_hands, true_spells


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
    if cfg.carry_seat_min_height_m > 0:
        out, _ = seat_in_hands(hoi, out)
    o = hoi.obj_qpos.start
    quat = out[:, o + 3 : o + 7] / np.linalg.norm(out[:, o + 3 : o + 7], axis=1, keepdims=True)
    rot = quat_to_matrix(quat)

    low = lowest_point_z(hoi.obj.points_m, out[:, o : o + 3], rot)
    if cfg.object_above_floor:
        out[:, o + 2] += np.maximum(0.0, -low)
        low = np.maximum(low, 0.0)
    rest = low < cfg.resting_clearance_m
    if cfg.settle_resting_object and cfg.unsupported_object_max_m > 0 and cfg.hold_untouched_object_m > 0:
        rest |= (low < cfg.unsupported_object_max_m) & untouched_frames(hoi, out)
    if cfg.settle_resting_object and rest.any():
        before_pos, before_rot = out[:, o : o + 3].copy(), rot.copy()
        down = stable_down_directions(mesh, scale)
        for a, b in true_spells(rest):
            rot[a:b] = settle_rotations(rot[a:b], down)
            out[a:b, o + 3 : o + 7] = matrix_to_quat(rot[a:b])
        out[rest, o + 2] -= lowest_point_z(hoi.obj.points_m, out[rest, o : o + 3], rot[rest])  # onto the floor
        out[rest] = push_out_of_body(hoi, out[rest])
        frames = int(round(cfg.settle_blend_s * cfg.control_hz))
        if cfg.hold_untouched_object_m > 0:
            out, rot = hold_untouched(hoi, out, rot, rest, frames)
        pos, rot = fade_corrections(before_pos, before_rot, out[:, o : o + 3], rot, rest, frames)
        out[:, o : o + 3] = pos
        out[:, o + 3 : o + 7] = matrix_to_quat(rot)
        if cfg.object_above_floor:  # a faded frame may dip below the floor
            out[:, o + 2] += np.maximum(0.0, -lowest_point_z(hoi.obj.points_m, pos, rot))
    return out


def untouched_frames(hoi, qpos: np.ndarray) -> np.ndarray:
    """(T,) bool: both hands farther than ``hoi.cfg.hold_untouched_object_m`` from the object surface."""
    from repho_ros.sim.kinematics import SurfaceQuery, hand_distances, state_from_qpos

    st = state_from_qpos(hoi, qpos, np.zeros((len(qpos), hoi.nv)))
    joints = list(hoi.obs_joints)
    d = SurfaceQuery(hoi.obj.points_m).vectors(st.body_pos[:, joints], st.obj_pos, st.obj_rot)
    return (hand_distances(d, hoi.obs_joints) > hoi.cfg.hold_untouched_object_m).all(1)


def clearance_shift(hoi, qpos: np.ndarray, clearance_m: float, passes: int = 4, max_shift_m: float = 0.1) -> np.ndarray:
    """Horizontal shift (3,) [m] that keeps one object pose, shared by states (T, nq), at least
    ``clearance_m`` from every human geom except the hands and arms (a PD-tracked leg sweeping past a resting box
    within millimetres knocks it over); each pass moves it away from the closest geom (``mj_geomDistance``,
    bounding spheres prefilter the pairs), at most ``max_shift_m`` in all."""
    m = hoi.model
    data = mujoco.MjData(m)
    o = hoi.obj_qpos.start
    obj = np.flatnonzero(m.geom_bodyid == hoi.obj_body_id)
    from repho_ros.sim.grasp import ARM_CHAINS

    arms = {int(hoi.body_ids[j]) for chain in ARM_CHAINS for j in chain}
    hands = {int(g) for side in hoi.hand_geom_ids for g in side}
    body = [
        g
        for g in range(m.ngeom)
        if m.geom_bodyid[g] not in (0, hoi.obj_body_id) and g not in hands and int(m.geom_bodyid[g]) not in arms
    ]
    shift, fromto = np.zeros(3), np.zeros(6)
    root = int(hoi.body_ids[0])
    for _ in range(passes):
        worst = (clearance_m, None)
        for q in qpos:
            data.qpos[:] = q
            data.qpos[o : o + 3] += shift
            mujoco.mj_kinematics(m, data)
            for g in body:
                for k in obj:
                    gap = np.linalg.norm(data.geom_xpos[g] - data.geom_xpos[k]) - m.geom_rbound[g] - m.geom_rbound[k]
                    if gap >= worst[0]:
                        continue
                    dist = mujoco.mj_geomDistance(m, data, int(g), int(k), clearance_m, fromto)
                    if dist < worst[0]:  # inside: away from the body's vertical axis (the pelvis)
                        away = fromto[3:] - fromto[:3] if dist > 0 else data.xpos[hoi.obj_body_id] - data.xpos[root]
                        worst = (dist, away)
        if worst[1] is None:
            break
        away = np.array([worst[1][0], worst[1][1], 0.0])
        step = (clearance_m - worst[0]) * away / max(np.linalg.norm(away), 1e-9)
        shift = shift + step
        if np.linalg.norm(shift) > max_shift_m:
            return shift * max_shift_m / np.linalg.norm(shift)
    return shift


def hold_untouched(hoi, qpos: np.ndarray, rot: np.ndarray, rest: np.ndarray, frames: int):
    """States (T, nq) and object rotations (T, 3, 3) in which the object holds one pose over every run of
    resting frames that no hand is near, and over every resting spell whose first and last frames (medians
    of up to 10) are less than ``hold_max_travel_m`` apart (nothing moves the object there; a
    reconstruction's object wanders by centimetres): the run's median position and its middle frame's
    (settled) rotation, on the floor, slid out of the body by the largest push any of its frames needs and
    then ``untouched_clearance_m`` clear of the body. The difference to neighbouring resting frames that
    keep their own poses fades over ``frames``."""
    o = hoi.obj_qpos.start
    out, rot = np.array(qpos, np.float64), np.array(rot, np.float64)
    still = rest & untouched_frames(hoi, out)
    for a, b in true_spells(rest):  # a spell the object does not travel through rests still as a whole
        k = max(1, min(10, (b - a) // 2))
        travel = np.linalg.norm(
            np.median(out[a : a + k, o : o + 2], axis=0) - np.median(out[b - k : b, o : o + 2], axis=0)
        )
        if travel < hoi.cfg.hold_max_travel_m:
            still[a:b] = True
    settled_pos, settled_rot = out[:, o : o + 3].copy(), rot.copy()
    const_pos, const_rot = settled_pos.copy(), rot.copy()
    for a, b in true_spells(still):
        const_rot[a:b] = rot[(a + b) // 2]
        const_pos[a:b] = np.median(settled_pos[a:b], axis=0)
        const_pos[a:b, 2] -= lowest_point_z(hoi.obj.points_m, const_pos[a : a + 1], const_rot[a : a + 1])[0]
        trial = out[a:b].copy()
        trial[:, o : o + 3], trial[:, o + 3 : o + 7] = const_pos[a:b], matrix_to_quat(const_rot[a:b])
        shifts = push_out_of_body(hoi, trial)[:, o : o + 3] - const_pos[a:b]
        const_pos[a:b] += shifts[int(np.argmax(np.linalg.norm(shifts, axis=1)))]
        trial[:, o : o + 3] = const_pos[a:b]
        const_pos[a:b] += clearance_shift(hoi, trial, hoi.cfg.untouched_clearance_m)
    pos, rot = fade_corrections(settled_pos, settled_rot, const_pos, const_rot, still, frames)
    pos[~rest], rot[~rest] = settled_pos[~rest], settled_rot[~rest]  # only resting frames change here
    out[:, o : o + 3], out[:, o + 3 : o + 7] = pos, matrix_to_quat(rot)
    return out, rot


def fade_corrections(
    pos: np.ndarray, rot: np.ndarray, new_pos: np.ndarray, new_rot: np.ndarray, rest: np.ndarray, frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """Object poses with each resting spell's correction faded out around it.

    Args:
        pos, rot: (T, 3), (T, 3, 3) poses before the correction; new_pos, new_rot: after it (changed on
            ``rest`` frames only). rest: (T,) bool. frames: fade length on each side of a spell.
    Returns:
        (T, 3), (T, 3, 3): ``new_*`` on resting frames; ``k`` frames (1..frames) outside a spell, the
        correction of its nearest frame times ``1 - k / (frames + 1)`` (the larger weight where the fades
        of two spells overlap); elsewhere the original poses.
    """
    out_pos, out_rot = np.array(new_pos, np.float64), np.array(new_rot, np.float64)
    t_total = len(rest)
    weight = np.zeros(t_total)
    for a, b in true_spells(rest):
        for edge, step in ((b - 1, 1), (a, -1)):
            d_rot = matrix_to_axis_angle(new_rot[edge] @ rot[edge].T)
            d_pos = new_pos[edge] - pos[edge]
            for k in range(1, frames + 1):
                t = edge + step * k
                if t < 0 or t >= t_total or rest[t]:
                    break
                w = 1.0 - k / (frames + 1.0)
                if w <= weight[t]:
                    continue
                weight[t] = w
                out_rot[t] = axis_angle_to_matrix(w * d_rot) @ rot[t]
                out_pos[t] = pos[t] + w * d_pos
    return out_pos, out_rot


def push_out_of_body(
    hoi, qpos: np.ndarray, iterations: int = 4, max_step_m: float = 0.03, max_shift_m: float = 0.12
) -> np.ndarray:
    """States (T, nq) whose object is slid horizontally out of the human geoms it penetrates (per pass
    the horizontal part of the contacts' summed penetration along their normals, at most
    ``max_step_m`` a pass and ``max_shift_m`` in all [m]); a resting object that a noisy reconstruction
    put around the feet would otherwise be kicked away at the first step."""
    m = hoi.model
    data = mujoco.MjData(m)
    out = np.array(qpos, dtype=np.float64)
    o, ob = hoi.obj_qpos.start, hoi.obj_body_id
    for i in range(len(out)):
        start = out[i, o : o + 3].copy()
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
            moved = out[i, o : o + 3] + shift * min(1.0, max_step_m / size) - start
            out[i, o : o + 3] = start + moved * min(1.0, max_shift_m / max(np.linalg.norm(moved), 1e-12))
    return out
