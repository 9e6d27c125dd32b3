"""Grasp retargeting of a kinematic reference: hands put on the object they hold, pressing into it.

A monocular reconstruction leaves the hands of a person carrying a box centimetres off its surface
(up to 14 cm on the bundled noisy lift_box clip), and even an exact reference only touches the
object: PD tracking of a pose that merely touches a free object cannot hold it up, because friction
needs a normal force. :func:`snap_hands_to_object` therefore moves each holding hand's arm
(collar, shoulder, elbow hinges; damped least squares on the point's Jacobian) so that the hand's
closest joint lands ``squeeze_m`` inside the nearest surface point. The reference then says what a
person carrying the object does: hands on it, squeezing. The hinge offsets are smoothed over time so
the PD targets do not jump when a grasp starts or ends.

A hand holds the object at frame t when :func:`repho_ros.sim.reference.reference_contacts` says so
(touching, or near while the object is off the floor), and also in the ``lead_frames`` before a
holding spell starts (the hand reaches the object before it moves). Switches in ``SimConfig``
(``grasp_snap``, ``grasp_squeeze_m``, ``grasp_lead_s``, ``grasp_smooth_frames``, ``grasp_max_reach_m``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from repho_ros.body.skeleton import LEFT_HAND, RIGHT_HAND

#: Arm chains moved by the snap: (collar, shoulder, elbow) per side (SMPL joint indices).
ARM_CHAINS = ((13, 16, 18), (14, 17, 19))
HANDS = (LEFT_HAND, RIGHT_HAND)


def _chain_hinges(hoi, chain) -> tuple[np.ndarray, np.ndarray]:
    """(dof addresses, qpos addresses) of the hinges of the bodies of a chain."""
    m = hoi.model
    bodies = {int(hoi.body_ids[j]) for j in chain}
    ids = [j for j in range(m.njnt) if int(m.jnt_bodyid[j]) in bodies and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return np.array([m.jnt_dofadr[j] for j in ids], np.int64), np.array([m.jnt_qposadr[j] for j in ids], np.int64)


def dilate_backward(mask: np.ndarray, frames: int) -> np.ndarray:
    """(T, K) bool mask with every run of True extended ``frames`` rows earlier."""
    out = np.array(mask, bool)
    for k in range(1, int(frames) + 1):
        out[:-k] |= mask[k:]
    return out


def close_gaps(mask: np.ndarray, frames: int) -> np.ndarray:
    """(T,) bool ``mask`` with every run of False of at most ``frames`` rows between two True rows set True.

    E.g. ``[1, 0, 0, 1, 0, 0, 0]`` with frames 2 gives ``[1, 1, 1, 1, 0, 0, 0]``.
    """
    out = np.array(mask, bool)
    on = np.flatnonzero(out)
    for a, b in zip(on[:-1], on[1:]):
        if 1 < b - a <= frames + 1:
            out[a:b] = True
    return out


def smooth_rows(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average (T, D) over ``width`` rows (edges padded by repetition); width <= 1: a copy."""
    values = np.asarray(values, np.float64)
    if width <= 1:
        return values.copy()
    half = width // 2
    padded = np.concatenate([np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], width - 1 - half, 0)])
    csum = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(padded, 0)])
    return (csum[width:] - csum[:-width]) / width


def closest_hand_point(model: mujoco.MjModel, data: mujoco.MjData, hand_geoms, obj_geoms, reach_m: float):
    """The closest (or deepest) hand-object geom pair of the posed ``data``, by ``mj_geomDistance``.

    Returns ``(signed distance [m], unit direction (3,) from the hand toward the object, hand point (3,),
    hand geom)`` or None when no hand geom is within ``reach_m`` (bounding spheres prefilter the pairs).
    """
    fromto = np.zeros(6)
    best = None
    for g in hand_geoms:
        for o in obj_geoms:
            gap = np.linalg.norm(data.geom_xpos[g] - data.geom_xpos[o]) - model.geom_rbound[g] - model.geom_rbound[o]
            if gap > reach_m:
                continue
            dist = mujoco.mj_geomDistance(model, data, int(g), int(o), reach_m, fromto)
            if dist < reach_m and (best is None or dist < best[0]):
                best = (float(dist), fromto.copy(), int(g))
    if best is None:
        return None
    dist, ft, g = best
    towards = ft[3:] - ft[:3]
    size = np.linalg.norm(towards)
    if dist <= 0 or size < 1e-6:  # inside: head for the object's centre
        towards = data.xpos[model.geom_bodyid[obj_geoms[0]]] - ft[:3]
        size = np.linalg.norm(towards)
    return dist, towards / max(size, 1e-12), ft[:3].copy(), g


def ray_to_object(model: mujoco.MjModel, data: mujoco.MjData, obj_geoms, start: np.ndarray, direction: np.ndarray):
    """First hit of the ray ``start + s * direction`` (unit direction, s >= 0) on the object's mesh geoms of
    the posed ``data``: ``(point (3,), unit surface normal (3,) facing the ray's start)``, or None."""
    best, normal = None, np.zeros(3)
    for g in obj_geoms:
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        s = mujoco.mj_rayMesh(model, data, int(g), start, direction, normal)
        if s >= 0 and (best is None or s < best[0]):
            n = normal / max(np.linalg.norm(normal), 1e-12)
            best = (s, -n if n @ direction > 0 else n)
    if best is None:
        return None
    return start + best[0] * direction, best[1].copy()


def centred_grip_points(hoi, data: mujoco.MjData, obj_geoms, min_facing: float = 0.7) -> list | None:
    """Where a two-handed grip of the posed ``data`` meets the object: per hand (left, right) the surface
    point (3,) and outward normal (3,) hit by the line through the wrists, moved parallel through the
    object's centre at the wrists' mean height (kept in the middle 60 % of the object's height). A hit
    whose normal is less than ``min_facing`` (cosine) along that line (the top of a tilted box) is
    taken again with the line through the centre itself. None when the object is not a mesh or a ray
    misses."""
    m = hoi.model
    wl, wr = (data.xpos[int(hoi.body_ids[h[0]])] for h in HANDS)
    axis = wl - wr
    length = np.linalg.norm(axis)
    if length < 1e-6:
        return None
    axis = axis / length
    body = hoi.obj_body_id
    centre = data.xpos[body].copy()
    points_z = (data.xmat[body].reshape(3, 3) @ hoi.obj.points_m.T)[2] + centre[2]
    lo, hi = float(points_z.min()), float(points_z.max())
    at_wrists = centre.copy()
    at_wrists[2] = np.clip(0.5 * (wl[2] + wr[2]), lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo))
    far = 2.0 * float(np.max(m.geom_rbound[obj_geoms])) + length  # from outside the object
    hits = []
    for sign in (1.0, -1.0):
        hit = ray_to_object(m, data, obj_geoms, at_wrists + sign * far * axis, -sign * axis)
        if hit is None or abs(hit[1] @ axis) < min_facing:
            hit = ray_to_object(m, data, obj_geoms, centre + sign * far * axis, -sign * axis)
        if hit is None:
            return None
        hits.append(hit)
    return hits


def arm_offsets(
    hoi,
    data: mujoco.MjData,
    qpos: np.ndarray,
    holding: np.ndarray,
    depth_m: float,
    reach_m: float,
    iterations: int = 4,
    damping_m: float = 0.05,
    centre: bool = False,
) -> np.ndarray:
    """Hinge offsets (nv,) of one state that bring each holding hand to touch the object ``depth_m`` deep.

    The hand's closest (or deepest) geom point is moved along the hand-to-object direction by the arm
    hinges (damped least squares) until its signed distance is ``-depth_m``. With ``centre`` and both
    hands holding, each palm (the hand's first geom) also slides along the surface, in the plane of the
    surface normal, to the grip point of :func:`centred_grip_points` (taken in the unmoved pose).

    Args:
        data: scratch MjData of ``hoi.model`` (overwritten). qpos: (nq,) state.
        holding: (2,) bool, left / right hand holds. reach_m: hands farther than this are left alone.
    """
    m = hoi.model
    jacp = np.zeros((3, m.nv))
    q = np.array(qpos, np.float64)
    obj_geoms = np.flatnonzero(m.geom_bodyid == hoi.obj_body_id)
    grip = None
    if centre and np.all(holding):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        grip = centred_grip_points(hoi, data, obj_geoms)
    for side in np.flatnonzero(holding):
        dofs, adrs = _chain_hinges(hoi, ARM_CHAINS[side])
        for _ in range(iterations if grip is None else 2 * iterations):
            data.qpos[:] = q
            mujoco.mj_kinematics(m, data)
            mujoco.mj_comPos(m, data)
            found = closest_hand_point(m, data, hoi.hand_geom_ids[side], obj_geoms, reach_m)
            if found is None:
                break
            dist, towards, point, g = found
            move = (dist + depth_m) * towards
            if grip is not None:
                target, normal = grip[side]
                slide = target - data.geom_xpos[hoi.hand_geom_ids[side][0]]
                move = move + slide - (slide @ normal) * normal
            if np.linalg.norm(move) < 1e-3:
                break
            mujoco.mj_jac(m, data, jacp, None, point, int(m.geom_bodyid[g]))
            jac = jacp[:, dofs]
            q[adrs] += jac.T @ np.linalg.solve(jac @ jac.T + damping_m**2 * np.eye(3), move)
    out = np.zeros(m.nv)
    out[hoi.hinge_qvel] = (q - qpos)[hoi.hinge_qpos]
    return out


def snap_hands_to_object(hoi, qpos: np.ndarray, holding: np.ndarray, fps: float) -> np.ndarray:
    """A copy of reference states (T, nq) whose holding hands are on the object (module docstring).

    Args:
        hoi: the HOIModel (``cfg`` holds the grasp settings).
        qpos: (T, nq) states. holding: (T, 2) bool, the hands holding the object (before the lead).
        fps: frame rate [Hz] (for the lead time).
    """
    cfg = hoi.cfg
    qpos = np.array(qpos, np.float64)
    if not cfg.grasp_snap or not np.any(holding):
        return qpos
    lead = int(round(cfg.grasp_lead_s * fps))
    hold = dilate_backward(np.asarray(holding, bool), lead)
    if cfg.grasp_centre_two_hands:
        hold[close_gaps(hold.all(1), lead)] = True
    data = mujoco.MjData(hoi.model)
    offsets = np.zeros((len(qpos), hoi.model.nv))
    for t in np.flatnonzero(hold.any(1)):
        offsets[t] = arm_offsets(
            hoi,
            data,
            qpos[t],
            hold[t],
            cfg.grasp_touch_depth_m,
            cfg.grasp_max_reach_m,
            centre=cfg.grasp_centre_two_hands,
        )
    offsets = smooth_rows(offsets, cfg.grasp_smooth_frames)
    qpos[:, hoi.hinge_qpos] += offsets[:, hoi.hinge_qvel]
    return qpos


def grip_offsets(hoi, qpos: np.ndarray, holding: np.ndarray, fps: float) -> np.ndarray:
    """PD-target offsets (T, nu) [rad] that make the holding hands squeeze the object (module docstring).

    In a two-handed hold each wrist's target moves ``grasp_squeeze_m`` toward the other wrist; a hand
    holding alone moves that far toward the object. Holding frames are ``holding`` (T, 2) extended by
    the lead; the offsets are smoothed like the snap's. Zeros when ``grasp_squeeze_m`` is 0.
    """
    cfg = hoi.cfg
    out = np.zeros((len(qpos), hoi.nu))
    if cfg.grasp_squeeze_m <= 0 or not np.any(holding):
        return out
    hold = dilate_backward(np.asarray(holding, bool), int(round(cfg.grasp_lead_s * fps)))
    m = hoi.model
    data = mujoco.MjData(m)
    jacp = np.zeros((3, m.nv))
    wrists = [int(hoi.body_ids[j]) for j in (LEFT_HAND[0], RIGHT_HAND[0])]
    obj_geoms = np.flatnonzero(m.geom_bodyid == hoi.obj_body_id)
    for t in np.flatnonzero(hold.any(1)):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, data)
        mujoco.mj_comPos(m, data)
        for side in np.flatnonzero(hold[t]):
            if hold[t].all():
                towards = data.xpos[wrists[1 - side]] - data.xpos[wrists[side]]
            else:
                found = closest_hand_point(m, data, hoi.hand_geom_ids[side], obj_geoms, cfg.grasp_max_reach_m)
                if found is None:
                    continue
                towards = found[1]
            dofs, _ = _chain_hinges(hoi, ARM_CHAINS[side])
            mujoco.mj_jacBody(m, data, jacp, None, wrists[side])
            jac = jacp[:, dofs]
            move = cfg.grasp_squeeze_m * towards / max(np.linalg.norm(towards), 1e-12)
            out[t, dofs - hoi.hinge_qvel.start] = jac.T @ np.linalg.solve(jac @ jac.T + 0.05**2 * np.eye(3), move)
    return smooth_rows(out, cfg.grasp_smooth_frames)
