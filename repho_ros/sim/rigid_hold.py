"""A lifted object lies in the hands that hold it up, and rests where it is picked up and put down.

Monocular reconstructions estimate the object's depth apart from the hands'. While a person lifts a
box in both hands, the reconstructed box can sit 20-35 cm in front of the hands for a second (a depth
error of the object alone), although nothing but the hands holds it up; the box then rests on the floor
away from where the hands pick it up. A policy that tracks such a reference drops the box or loses the
interaction graph.

:func:`seat_in_hands` places the object in the hands that carry it:

* A frame is *carried* (:func:`carried_frames`) in a run of frames where the object does not rest and
  both hands are within ``carry_seat_reach_m`` of its surface, when that run lifts its lowest point above
  ``SimConfig.carry_seat_min_height_m`` for at least ``carry_min_lift_s``: only the hands can hold it there.
* Rotation (``carry_hold_rotation``, :func:`held_rotations`): over a carry, the object keeps one rotation
  in the hands' frame, the mean of where it lay up to 2 s before the pick-up; after the put-down it lies
  as it was put down.
* Height (``carry_hold_height``, :func:`held_heights`): the object follows the hands' height, with an
  offset that goes linearly from its resting height at the pick-up to its resting height at the put-down
  (not from a resting frame where a hand is farther than ``carry_contact_m`` and the offset is 25 cm from
  the carry's own: there a reconstruction left the object behind, frozen low, as the hands lifted).
* Depth (``carry_hold_depth``, off by default, :func:`held_depths`): the object keeps its distance in
  front of the hands along their horizontal forward axis, from the pick-up to the put-down in the same way.
* Position: in a carried frame the object is translated (horizontally while its height is held) by the
  shift that brings each hand's nearest surface point to within ``ref_contact_m`` of the hand, averaged
  over the two hands (a few Gauss-Newton passes; capped at ``carry_seat_max_shift_m``; a hand already
  touching pulls nothing).
  Between two hands wider apart than the object the shifts across cancel and the object is centred
  between them. The held position and the hands' height it follows are smoothed over
  ``carry_seat_smooth_s`` (a reconstruction's per-frame jitter would shake the object); outside the
  carry the shift fades out over ``carry_fade_s`` (:func:`spread_edge_shifts`).
* Rest (``carry_rest_in_place``, :func:`rest_in_place`): the resting frames before a carry keep the pose
  it picks the object up in, those after it the pose it puts the object down in.

A clean sequence, whose hands are on the object while it is in the air, moves by the hands' own contact
gap and where the smoothing rounds off the lift: 4.8 cm on average for the generator's ground-truth
lift_box, 6.7 cm for carry_box (0.2 s smoothing).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation, Slerp

from repho_ros.data.rotations import matrix_to_quat
from repho_ros.sim.kinematics import SurfaceQuery, hand_columns, lowest_point_z, state_from_qpos


def true_spells(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index ranges of the runs of True in a (T,) mask."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def hand_surface_vectors(query: SurfaceQuery, hand_pos: np.ndarray, obj_pos, obj_rot, columns) -> np.ndarray:
    """(T, 2, 3) vectors [m] from each hand's joint nearest to the object to its nearest surface point.

    Args:
        hand_pos: (T, J, 3) observed joint positions; columns: the (left, right) index arrays into J.
        obj_pos: (T, 3), obj_rot: (T, 3, 3) object poses.
    """
    vec = query.vectors(hand_pos, obj_pos, obj_rot)  # (T, J, 3)
    dist = np.linalg.norm(vec, axis=-1)
    out = []
    for cols in columns:
        best = cols[np.argmin(dist[:, cols], axis=1)]
        out.append(vec[np.arange(len(vec)), best])
    return np.stack(out, axis=1)


def spread_edge_shifts(shift: np.ndarray, carried: np.ndarray, fade: int) -> np.ndarray:
    """(T, 3) shifts [m]: carried frames keep theirs; every other frame gets the horizontal part of the
    nearest carried spell's edge shift, linear between one spell's end and the next one's start when they
    are at most ``2 * fade`` frames apart, else fading to zero over ``fade`` frames on each side
    (``[0, 0, 0, s, s]`` carried at the last two, fade 2 -> ``[0, s/3, 2s/3, s, s]`` horizontally)."""
    out = np.where(carried[:, None], shift, 0.0)
    spells = true_spells(carried)
    flat = np.array(shift, np.float64)
    flat[:, 2] = 0.0
    bounds = [(None, spells[0][0])] + [(e, s) for (_, e), (s, _) in zip(spells[:-1], spells[1:])]
    bounds += [(spells[-1][1], None)] if spells else []
    for end, start in bounds if spells else []:
        lo = 0 if end is None else end
        hi = len(out) if start is None else start
        if end is not None and start is not None and hi - lo <= 2 * fade:
            for k in range(hi - lo):
                w = (k + 1) / (hi - lo + 1)
                out[lo + k] = (1.0 - w) * flat[end - 1] + w * flat[start]
            continue
        for k in range(fade):
            w = 1.0 - (k + 1) / (fade + 1)
            if end is not None and end + k < hi:
                out[end + k] += w * flat[end - 1]
            if start is not None and start - 1 - k >= lo:
                out[start - 1 - k] += w * flat[start]
    return out


def resting_frames(low: np.ndarray, hand_dist: np.ndarray, cfg) -> np.ndarray:
    """(T,) bool: the object rests, its lowest point ``low`` (T,) [m] below ``resting_clearance_m``, or
    below ``unsupported_object_max_m`` while both hands (``hand_dist`` (T, 2) [m]) are farther than
    ``hold_untouched_object_m`` (the same rule as the clean-up's)."""
    untouched = (hand_dist > cfg.hold_untouched_object_m).all(1)
    return (low < cfg.resting_clearance_m) | ((low < cfg.unsupported_object_max_m) & untouched)


def rest_in_place(
    pos: np.ndarray, rot: np.ndarray, carried: np.ndarray, resting: np.ndarray, low: np.ndarray, points_m
) -> tuple[np.ndarray, np.ndarray]:
    """Object poses that rest where a carry picks the object up and puts it down.

    Over each run of resting, uncarried frames that ends where a carry starts, the object takes the
    horizontal position and the rotation of the carry's first frame; over a run that starts where a carry
    ends, those of its last frame; over a run between two carries, a pose that goes linearly (slerp for
    the rotation) from the put-down to the pick-up. Heights keep each frame's lowest point at ``low``.
    Other frames are unchanged. A reconstruction moves a resting box by its depth error, tens of
    centimetres while the person walks up to it; in the simulation nothing moves it.

    Args:
        pos: (T, 3) [m], rot: (T, 3, 3) object poses; carried, resting: (T,) bool; low: (T,) lowest-point
        heights [m] to keep; points_m: (P, 3) object surface points in its own frame [m].
    """
    pos, rot = np.array(pos, np.float64), np.array(rot, np.float64)
    t = len(pos)
    for lo, hi in true_spells(resting & ~carried):
        after, before = lo > 0 and carried[lo - 1], hi < t and carried[hi]
        if not (after or before):
            continue
        if after and before:
            w = (np.arange(lo, hi) - lo + 1.0) / (hi - lo + 1.0)
            ends = Rotation.from_matrix(np.stack([rot[lo - 1], rot[hi]]))
            rot[lo:hi] = Slerp([0.0, 1.0], ends)(w).as_matrix()
            pos[lo:hi, :2] = (1.0 - w[:, None]) * pos[lo - 1, :2] + w[:, None] * pos[hi, :2]
        else:
            k = hi if before else lo - 1
            rot[lo:hi], pos[lo:hi, :2] = rot[k], pos[k, :2]
        pos[lo:hi, 2] = low[lo:hi] - lowest_point_z(points_m, np.zeros((hi - lo, 3)), rot[lo:hi])
    return pos, rot


def carried_frames(low: np.ndarray, hand_dist: np.ndarray, cfg) -> np.ndarray:
    """(T,) bool: the carried frames. A run of frames in which the object does not rest (lowest point
    ``low`` (T,) [m] above ``resting_clearance_m``, and not below ``unsupported_object_max_m`` while both
    hands are farther than ``hold_untouched_object_m``) and both hands (``hand_dist`` (T, 2) [m]) are within
    ``carry_seat_reach_m``, with at least ``carry_min_lift_s`` of frames higher than
    ``carry_seat_min_height_m``: a sustained lift that only the hands can hold. A gap of at most
    ``carry_gap_s`` between two carries in which the object does not rest is carried too: there the
    reconstruction's object left the hands for a moment."""
    resting = resting_frames(low, hand_dist, cfg)
    candidate = ~resting & (hand_dist < cfg.carry_seat_reach_m).all(1)
    need = max(1, int(round(cfg.carry_min_lift_s * cfg.control_hz)))
    carried = np.zeros(len(low), bool)
    for a, b in true_spells(candidate):
        if (low[a:b] > cfg.carry_seat_min_height_m).sum() >= need:
            carried[a:b] = True
    gap = int(round(cfg.carry_gap_s * cfg.control_hz))
    spells = true_spells(carried)
    for (_, end), (start, _) in zip(spells[:-1], spells[1:]):
        if start - end <= gap and not resting[end:start].any():
            carried[end:start] = True
    return carried


def hand_frames(left_m: np.ndarray, right_m: np.ndarray) -> np.ndarray:
    """Rotations (T, 3, 3) whose columns are the hands' frame: x from the left hand (T, 3) [m] to the
    right one, z the world's up made orthogonal to x, y = z cross x."""
    x = right_m - left_m
    x = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-9)
    z = np.array([0.0, 0.0, 1.0]) - x[:, 2:3] * x
    z = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-9)
    return np.stack([x, np.cross(z, x), z], axis=2)


def held_rotations(rot: np.ndarray, frame: np.ndarray, carried: np.ndarray, lookback: int) -> np.ndarray:
    """Object rotations (T, 3, 3) that keep, over each carried spell, one rotation in the hands' frame.

    Spell by spell in time: that rotation is the mean (chordal, ``scipy``) of the world rotations over up
    to ``lookback`` frames before the spell, expressed in the hands' frame at its first frame (the object
    turns with the hands from where it lay); for a spell at the clip's start, the mean of its own
    rotations in the hands' frame. The frames after a spell, up to the next one, are turned by the
    correction of its last frame (the object lies as it was put down). Frames before the first spell keep
    their rotations.

    Args:
        rot: (T, 3, 3) object rotations; frame: (T, 3, 3) hands' frames (:func:`hand_frames`);
        carried: (T,) bool.
    """
    out = np.array(rot, np.float64)
    spells = true_spells(carried)
    for i, (a, b) in enumerate(spells):
        if a > 0:
            rel = frame[a].T @ Rotation.from_matrix(out[max(0, a - lookback) : a]).mean().as_matrix()
        else:
            rel = Rotation.from_matrix(np.swapaxes(frame[a:b], 1, 2) @ out[a:b]).mean().as_matrix()
        held = frame[a:b] @ rel
        end_turn = held[-1] @ out[b - 1].T
        out[a:b] = held
        stop = spells[i + 1][0] if i + 1 < len(spells) else len(out)
        out[b:stop] = end_turn @ out[b:stop]
    return out


#: A resting frame whose hands are away from the object (``unheld``) and whose offset differs from the
#: carry's own mean offset by more than this [m] does not pin the carry: there the reconstruction left
#: the object behind (frozen low while occluded) as the hands lifted, so the hands' height at that frame
#: says nothing about where they hold it.
MAX_EDGE_CHANGE_M = 0.25


def held_offsets(
    inside: np.ndarray, edge: np.ndarray, carried: np.ndarray, resting: np.ndarray, unheld: np.ndarray | None = None
) -> np.ndarray:
    """(T,) offsets held over each carried spell: linear from ``edge`` at the frame before the spell to
    ``edge`` at the frame after it where those frames rest (``resting``), else from or to the mean of
    ``inside`` over the spell. Other frames keep ``inside``. A resting frame marked ``unheld`` pins only
    an ``edge`` within :data:`MAX_EDGE_CHANGE_M` of that mean.

    Args:
        inside, edge: (T,) offsets [m] (``edge``: the offset a resting frame pins); carried, resting,
        unheld: (T,) bool (``unheld`` None: no frame).
    """
    out = np.array(inside, np.float64)

    def pins(k: int, own: float) -> bool:
        if not (0 <= k < len(out) and resting[k]):
            return False
        return unheld is None or not unheld[k] or abs(float(edge[k]) - own) <= MAX_EDGE_CHANGE_M

    for a, b in true_spells(carried):
        own = float(np.mean(inside[a:b]))
        start = edge[a - 1] if pins(a - 1, own) else own
        end = edge[b] if pins(b, own) else own
        w = (np.arange(a, b) - a + 1) / (b - a + 1)
        out[a:b] = (1.0 - w) * start + w * end
    return out


def held_heights(
    z: np.ndarray,
    floor_z: np.ndarray,
    hands_z: np.ndarray,
    carried: np.ndarray,
    resting: np.ndarray,
    unheld: np.ndarray | None = None,
) -> np.ndarray:
    """(T,) object centre heights [m]: over each carried spell, the hands' height ``hands_z`` plus an
    offset that goes linearly from its value at the frame before the spell to its value at the frame
    after it, both taken with the object resting on the floor there (``floor_z``: the centre height at
    which its lowest point touches the floor) when it rests there (``resting``), else the spell's own
    mean offset on that side (:func:`held_offsets`, with its ``unheld`` frames). Other frames keep ``z``.

    Args:
        z, floor_z, hands_z: (T,) heights [m]; carried, resting, unheld: (T,) bool.
    """
    return hands_z + held_offsets(z - hands_z, floor_z - hands_z, carried, resting, unheld)


def held_depths(pos: np.ndarray, mid: np.ndarray, forward: np.ndarray, carried, resting) -> np.ndarray:
    """(T, 3) object positions [m] whose distance in front of the hands, along their horizontal forward
    axis, is held over each carried spell (:func:`held_offsets`: linear from the pick-up to the put-down
    where the object rests there, else the spell's mean). The hands do not let a held object slide along
    their palms; a reconstruction moves it there by 10-20 cm. Other frames and the other two directions
    are kept.

    Args:
        pos: (T, 3) object positions [m]; mid: (T, 3) midpoint of the hands [m]; forward: (T, 3)
            horizontal unit forward axis of the hands' frame (:func:`hand_frames`, column 1);
        carried, resting: (T,) bool.
    """
    depth = np.einsum("ti,ti->t", pos - mid, forward)
    held = held_offsets(depth, depth, carried, resting)
    return pos + (held - depth)[:, None] * forward


def seat_in_hands(hoi, qpos: np.ndarray, passes: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """States (T, nq) with the object moved onto the hands as the module describes, and the (T,) bool
    mask of the carried frames.

    Args:
        hoi: the HOIModel (``cfg`` holds the thresholds, ``obj.points_m`` the surface sample).
        qpos: (T, nq) states.
        passes: Gauss-Newton passes per carried frame.
    """
    cfg, out = hoi.cfg, np.array(qpos, dtype=np.float64)
    o = hoi.obj_qpos.start
    st = state_from_qpos(hoi, out, np.zeros((len(out), hoi.nv)))
    hand_pos = st.body_pos[:, list(hoi.obs_joints)]
    columns = hand_columns(hoi.obs_joints)
    query = SurfaceQuery(hoi.obj.points_m)
    vec = hand_surface_vectors(query, hand_pos, st.obj_pos, st.obj_rot, columns)
    low = lowest_point_z(hoi.obj.points_m, st.obj_pos, st.obj_rot)
    hand_dist = np.linalg.norm(vec, axis=-1)
    carried = carried_frames(low, hand_dist, cfg)
    if not carried.any():
        return out, carried
    sigma = cfg.carry_seat_smooth_s * cfg.control_hz  # frames
    left, right = (hand_pos[:, c].mean(1) for c in columns)
    if sigma > 0:
        left, right = (gaussian_filter1d(h, sigma, axis=0, mode="nearest") for h in (left, right))
    frame = hand_frames(left, right)
    if cfg.carry_hold_rotation:
        lookback = int(round(2.0 * cfg.control_hz))
        obj_rot = held_rotations(st.obj_rot, frame, carried, lookback)
        out[:, o + 3 : o + 7] = matrix_to_quat(obj_rot)
    else:
        obj_rot = st.obj_rot
    base = st.obj_pos.copy()
    base_low = lowest_point_z(hoi.obj.points_m, base, obj_rot)
    at_rest = (base_low < cfg.unsupported_object_max_m) & ~carried
    mid = 0.5 * (left + right)  # smoothed: the hands' per-frame jitter would shake the object
    if cfg.carry_hold_height:
        floor_z = base[:, 2] - base_low  # centre height resting on the floor
        unheld = (hand_dist > cfg.carry_contact_m).any(1)
        base[:, 2] = held_heights(base[:, 2], floor_z, mid[:, 2], carried, at_rest, unheld)
    kept = held_depths(base, mid, frame[:, :, 1], carried, at_rest) if cfg.carry_hold_depth else base
    idx = np.flatnonzero(carried)
    shift = np.zeros((len(out), 3))
    start, rot = kept[idx], obj_rot[idx]  # the depth's move is part of the shift that fades out
    pos = start.copy()
    free = np.array([1.0, 1.0, 0.0 if cfg.carry_hold_height else 1.0])
    for _ in range(passes):
        v = hand_surface_vectors(query, hand_pos[idx], pos, rot, columns)
        gap = np.linalg.norm(v, axis=-1, keepdims=True)
        v = v * np.maximum(0.0, gap - cfg.ref_contact_m) / np.maximum(gap, 1e-12)  # a touching hand pulls nothing
        pos = pos - v.mean(axis=1) * free
        moved = pos - start
        size = np.linalg.norm(moved, axis=1, keepdims=True)
        pos = start + moved * np.minimum(1.0, cfg.carry_seat_max_shift_m / np.maximum(size, 1e-12))
    shift[idx] = pos - base[idx]
    if sigma > 0:
        for a, b in true_spells(carried):
            held = gaussian_filter1d(base[a:b] + shift[a:b], sigma, axis=0, mode="nearest")
            shift[a:b] = held - base[a:b]
    out[:, o : o + 3] = base + spread_edge_shifts(shift, carried, int(round(cfg.carry_fade_s * cfg.control_hz)))
    if cfg.carry_rest_in_place:
        rest = resting_frames(low, hand_dist, cfg)
        pos, rot = rest_in_place(out[:, o : o + 3], obj_rot, carried, rest, low, hoi.obj.points_m)
        out[:, o : o + 3], out[:, o + 3 : o + 7] = pos, matrix_to_quat(rot)
    return out, carried
