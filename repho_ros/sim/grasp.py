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


def arm_offsets(
    hoi,
    data: mujoco.MjData,
    qpos: np.ndarray,
    holding: np.ndarray,
    depth_m: float,
    reach_m: float,
    iterations: int = 4,
    damping_m: float = 0.05,
) -> np.ndarray:
    """Hinge offsets (nv,) of one state that bring each holding hand to touch the object ``depth_m`` deep.

    The hand's closest (or deepest) geom point is moved along the hand-to-object direction by the arm
    hinges (damped least squares) until its signed distance is ``-depth_m``.

    Args:
        data: scratch MjData of ``hoi.model`` (overwritten). qpos: (nq,) state.
        holding: (2,) bool, left / right hand holds. reach_m: hands farther than this are left alone.
    """
    m = hoi.model
    jacp = np.zeros((3, m.nv))
    q = np.array(qpos, np.float64)
    obj_geoms = np.flatnonzero(m.geom_bodyid == hoi.obj_body_id)
    for side in np.flatnonzero(holding):
        dofs, adrs = _chain_hinges(hoi, ARM_CHAINS[side])
        for _ in range(iterations):
            data.qpos[:] = q
            mujoco.mj_kinematics(m, data)
            mujoco.mj_comPos(m, data)
            found = closest_hand_point(m, data, hoi.hand_geom_ids[side], obj_geoms, reach_m)
            if found is None:
                break
            dist, towards, point, g = found
            move = (dist + depth_m) * towards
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
    hold = dilate_backward(np.asarray(holding, bool), int(round(cfg.grasp_lead_s * fps)))
    data = mujoco.MjData(hoi.model)
    offsets = np.zeros((len(qpos), hoi.model.nv))
    for t in np.flatnonzero(hold.any(1)):
        offsets[t] = arm_offsets(hoi, data, qpos[t], hold[t], cfg.grasp_touch_depth_m, cfg.grasp_max_reach_m)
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
