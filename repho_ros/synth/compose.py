"""Chaining scripted clips into one long motion: rigid placement, time reversal, concatenation, and the walks
and turns between two interactions.

A long kind (``long_kinds.py``) builds its interactions with the short kinds' builders, each in the person
frame at the world origin, and places each one rigidly (a yaw about the vertical and a horizontal shift,
:func:`place_script`) so that its object starts exactly where the previous piece left it. Between two pieces
the person stands with relaxed arms and the object rests on the floor; :func:`walk_between` fills the gap with
steps: away from the object, around it if the straight way crosses it, turns on the spot and straight walks,
and a last step into the next piece's start. Every foot moves only while lifted, so planted feet do not
slide; the walk starts at the previous piece's last targets and ends at the next piece's first targets, so the
chain has no jump. All lengths [m], angles [rad], times [s].
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.rotations import rot_z
from repho_ros.synth.pose import BodyTargets, free_wrists
from repho_ros.synth.scene import Script
from repho_ros.synth.targets import ANKLE_BACK_M, RELAXED_ARM, STAND_PELVIS_Z
from repho_ros.synth.timing import cruise_profile, min_jerk, slerp_matrices
from repho_ros.synth.turning import turn_about

#: Largest pelvis advance per step of a straight walk [m] and largest body turn per step [rad].
STEP_M = 0.32
TURN_STEP_RAD = 0.7
#: Duration of one step slot of a walk and of a turn on the spot [s], and the swing foot's clearance [m].
STEP_SLOT_S = 0.45
TURN_SLOT_S = 0.4
STEP_LIFT_M = 0.06
#: The pelvis goes this much lower while stepping [m] (knees a little bent, so every step is reachable).
WALK_DIP_M = 0.04
#: How far the person first steps away from the object before turning [m], and how far the pelvis path
#: stays from the object's centre, beyond the object's horizontal half-diagonal [m].
RETREAT_M = 0.35
CLEARANCE_M = 0.55

_FIELDS = ("pelvis_m", "heading_rad", "trunk_bend_rad", "ankle_m", "foot_yaw_rad", "wrist_m", "wrist_rot")


def yaw_of(rot: np.ndarray) -> float:
    """Heading [rad] of a rotation (3, 3) about the vertical (its x axis projected on the floor)."""
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def place_script(script: Script, yaw_rad: float, shift_xy) -> Script:
    """``script`` turned by ``yaw_rad`` about the world's vertical axis through the origin, then shifted by
    ``shift_xy`` (2,) [m]: every target, foot and the object move rigidly together."""
    n = len(script.t_s)
    yaw = np.full(n, float(yaw_rad))
    tg, rot, trans = turn_about(
        script.targets, script.obj_rot, script.obj_trans_m, yaw, np.zeros(3), np.stack([yaw, yaw], 1)
    )
    d = np.array([shift_xy[0], shift_xy[1], 0.0])
    tg = BodyTargets(**{**vars(tg), "pelvis_m": tg.pelvis_m + d, "ankle_m": tg.ankle_m + d, "wrist_m": tg.wrist_m + d})
    return Script(script.t_s, script.shape, rot, trans + d, tg, script.holding, script.supported, dict(script.extra))


def placement_onto(script: Script, obj_rot: np.ndarray, obj_trans_m: np.ndarray) -> tuple[float, np.ndarray]:
    """The yaw [rad] and shift (2,) [m] of :func:`place_script` that put ``script``'s first object pose onto the
    object pose ``obj_rot`` (3, 3), ``obj_trans_m`` (3,) (both upright on the floor)."""
    yaw = yaw_of(obj_rot) - yaw_of(script.obj_rot[0])
    shift = obj_trans_m[:2] - (rot_z(yaw) @ script.obj_trans_m[0])[:2]
    return yaw, shift


def reverse_script(script: Script) -> Script:
    """``script`` played backwards (same frame times): a pick-up becomes a put-down."""
    tg = BodyTargets(**{k: np.ascontiguousarray(v[::-1]) for k, v in vars(script.targets).items()})
    flip = lambda a: np.ascontiguousarray(a[::-1])  # noqa: E731
    return Script(
        script.t_s,
        script.shape,
        flip(script.obj_rot),
        flip(script.obj_trans_m),
        tg,
        flip(script.holding),
        flip(script.supported),
        dict(script.extra),
    )


def concat_scripts(pieces: list[Script], fps: float) -> Script:
    """One script of ``pieces`` in order, at ``fps`` [Hz]; each piece after the first drops its first frame,
    which repeats the previous piece's last one (the pieces are built to meet there)."""
    parts = [pieces[0]] + [_drop_first(p) for p in pieces[1:]]
    tg = BodyTargets(**{k: np.concatenate([getattr(p.targets, k) for p in parts]) for k in vars(parts[0].targets)})
    n = len(tg.pelvis_m)
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return Script(
        np.arange(n) / fps, parts[0].shape, cat("obj_rot"), cat("obj_trans_m"), tg, cat("holding"), cat("supported")
    )


def _drop_first(p: Script) -> Script:
    tg = BodyTargets(**{k: v[1:] for k, v in vars(p.targets).items()})
    return Script(p.t_s[1:], p.shape, p.obj_rot[1:], p.obj_trans_m[1:], tg, p.holding[1:], p.supported[1:], p.extra)


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _stance(xy: np.ndarray, heading: float, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Ankle (x, y) (2, 2) and foot yaw (2,) of standing at pelvis ``xy`` facing ``heading``."""
    fwd = (rot_z(heading) @ np.array([0.0, -1.0, 0.0]))[:2]
    left = (rot_z(heading) @ np.array([1.0, 0.0, 0.0]))[:2]
    ankles = np.stack([xy - ANKLE_BACK_M * fwd + s * half_width * left for s in (1.0, -1.0)])
    return ankles, np.full(2, heading)


def _path_keys(p0, h0, p1, h1, obj_xy, radius_m, via) -> list[tuple[np.ndarray, float, str]]:
    """Key pelvis poses ``(xy (2,), heading, how)`` from (p0, h0) to (p1, h1); ``how`` names the move that ends
    there (``step``: a straight move keeping the heading, ``turn``: on the spot). The person steps ``RETREAT_M``
    away from the object first and last, and walks through ``via`` (list of (2,)) or, when the straight way
    between those two points crosses the object, around it instead."""
    away = lambda p: (p - obj_xy) / max(np.linalg.norm(p - obj_xy), 1e-6)  # noqa: E731
    r0, r1 = p0 + RETREAT_M * away(p0), p1 + RETREAT_M * away(p1)
    points = _around([r0, r1], obj_xy, radius_m + CLEARANCE_M)
    if len(points) == 2:  # no way around the object needed: walk through the via points
        points = _around([r0, *[np.asarray(v, float) for v in via], r1], obj_xy, radius_m + CLEARANCE_M)
    keys = [(r0, h0, "step")]
    h = h0
    for a, b in zip(points[:-1], points[1:]):
        if np.linalg.norm(b - a) < 0.05:
            continue
        d = b - a
        h_walk = float(np.arctan2(d[0], -d[1]))  # the heading that faces d
        h = h + _wrap(h_walk - h)
        keys += [(a, h, "turn"), (b, h, "step")]
    keys += [(r1, h + _wrap(h1 - h), "turn"), (p1, h + _wrap(h1 - h), "step")]
    return keys


def _around(points: list[np.ndarray], centre: np.ndarray, clear_m: float) -> list[np.ndarray]:
    """The polyline ``points`` with detour points added wherever a leg passes within ``clear_m`` of ``centre``
    (the first and last points may be closer: they are next to the object)."""
    out = [points[0]]
    for b in points[1:]:
        a = out[-1]
        for _ in range(3):
            d = b - a
            u = np.clip(np.dot(centre - a, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
            closest = a + u * d
            if np.linalg.norm(closest - centre) >= clear_m or 0.0 in (u, 1.0):
                break
            side = closest - centre
            if np.linalg.norm(side) < 1e-3:
                side = np.array([-d[1], d[0]])
            w = centre + 1.25 * clear_m * side / np.linalg.norm(side)
            out.append(w)
            a = w
        out.append(b)
    return out


def walk_between(skel, a: Script, b: Script, fps: float, via=(), half_width_m: float = 0.11) -> Script:
    """The walk from ``a``'s last frame to ``b``'s first (both standing with relaxed arms, the object resting on
    the floor where ``a`` left it), through ``via`` points (list of (x, y) [m]), as a script whose first frame is
    ``a``'s last and whose last frame is ``b``'s first (:func:`concat_scripts` drops the repeats).

    The pelvis moves between key poses (:func:`_path_keys`) with the cruise profile, each move in steps of at
    most ``STEP_M`` / ``TURN_STEP_RAD``; feet land at the stance of the pose the pelvis has reached (half width
    ``half_width_m``) and the last two steps land where ``b``'s feet stand. An idle of 0.6 s at each end lets the
    trunk and arms blend from ``a``'s pose and into ``b``'s.
    """
    ta, tb = a.targets, b.targets
    obj_xy = a.obj_trans_m[-1, :2]
    radius = float(np.linalg.norm(a.shape.half_m[:2]))
    keys = _path_keys(
        ta.pelvis_m[-1, :2], ta.heading_rad[-1], tb.pelvis_m[0, :2], tb.heading_rad[0], obj_xy, radius, via
    )
    poses = [(ta.pelvis_m[-1, :2], float(ta.heading_rad[-1]))] + [(k[0], k[1]) for k in keys]
    idle = 0.6
    moves, t = [], idle
    for (p0, h0), (p1, h1) in zip(poses[:-1], poses[1:]):
        n = max(2, int(np.ceil(max(np.linalg.norm(p1 - p0) / STEP_M, abs(h1 - h0) / TURN_STEP_RAD))) + 1)
        if np.linalg.norm(p1 - p0) < 1e-4 and abs(h1 - h0) < 1e-4:
            continue
        slot = TURN_SLOT_S if np.linalg.norm(p1 - p0) < 1e-4 else STEP_SLOT_S
        moves.append((t, n, slot, p0, h0, p1, h1))
        t += n * slot
    total = t + idle
    t_s = np.arange(int(np.ceil(total * fps)) + 1) / fps
    t_s[-1] = max(t_s[-1], total)
    n_t = len(t_s)
    xy = np.repeat(poses[0][0][None], n_t, 0).astype(float)
    heading = np.full(n_t, poses[0][1])
    dip = np.zeros(n_t)
    ankles = np.repeat(ta.ankle_m[-1][None, :, :2], n_t, 0).copy()
    foot_yaw = np.repeat(ta.foot_yaw_rad[-1][None], n_t, 0).copy()
    lift = np.zeros((n_t, 2))
    last = [(ta.ankle_m[-1, s, :2].copy(), float(ta.foot_yaw_rad[-1, s])) for s in (0, 1)]
    for m, (t0, n, slot, p0, h0, p1, h1) in enumerate(moves):
        dur = n * slot
        u = cruise_profile((t_s - t0) / dur)
        during = t_s >= t0
        xy[during] = p0 + u[during, None] * (p1 - p0)
        heading[during] = h0 + u[during] * (h1 - h0)
        dip = np.maximum(dip, WALK_DIP_M * np.clip(np.minimum((t_s - t0) / slot, (t0 + dur - t_s) / slot), 0, 1))
        local_left = np.dot(p1 - p0, (rot_z(h0) @ np.array([1.0, 0.0, 0.0]))[:2])
        lead = (0 if h1 > h0 else 1) if abs(h1 - h0) > 0.2 else (0 if local_left >= 0 else 1)
        final = m == len(moves) - 1
        for k in range(n):
            foot = (lead + k) % 2
            s0 = t0 + (k + 0.1) * slot
            s1 = s0 + 0.8 * slot
            if k >= n - 2:
                if final:
                    yaw_b = float(tb.foot_yaw_rad[0, foot])
                    land = (tb.ankle_m[0, foot, :2], last[foot][1] + _wrap(yaw_b - last[foot][1]))
                else:
                    st, yaw = _stance(p1, h1, half_width_m)
                    land = (st[foot], yaw[foot])
            else:
                uu = float(cruise_profile(np.array([(k + 1.5) / n]))[0])
                st, yaw = _stance(p0 + uu * (p1 - p0), h0 + uu * (h1 - h0), half_width_m)
                land = (st[foot], yaw[foot])
            s = (t_s - s0) / (s1 - s0)
            sw, after = (s >= 0) & (s <= 1), s > 1
            w = min_jerk(s[sw])
            ankles[sw, foot] = last[foot][0] + w[:, None] * (land[0] - last[foot][0])
            foot_yaw[sw, foot] = last[foot][1] + w * (land[1] - last[foot][1])
            lift[sw, foot] = STEP_LIFT_M * np.sin(np.pi * s[sw]) ** 2
            ankles[after, foot] = land[0]
            foot_yaw[after, foot] = land[1]
            last[foot] = (np.asarray(land[0], float).copy(), float(land[1]))
    pelvis = np.concatenate([xy, (STAND_PELVIS_Z - dip)[:, None]], 1)
    ankle_z = ta.ankle_m[-1, :, 2][None] + lift
    bend = np.zeros(n_t)
    wrist, wrot = free_wrists(skel, pelvis, heading, bend, *(np.full(n_t, v) for v in RELAXED_ARM[::-1]))
    tg = _eased(
        BodyTargets(
            pelvis,
            heading,
            bend,
            np.concatenate([ankles, ankle_z[..., None]], -1),
            foot_yaw,
            wrist,
            wrot,
            _poles(foot_yaw.mean(1), (1.0, 0.25, 0.0)),
            _poles(heading, (-1.0, 0.3, -0.2)),
        ),
        ta,
        tb,
        t_s,
        idle,
    )
    obj_rot = np.repeat(a.obj_rot[-1][None], n_t, 0)
    obj_trans = np.repeat(a.obj_trans_m[-1][None], n_t, 0)
    return Script(t_s, a.shape, obj_rot, obj_trans, tg, np.zeros(n_t, bool), np.ones(n_t, bool))


def _poles(heading: np.ndarray, fwd_out_up: tuple[float, float, float]) -> np.ndarray:
    """(T, 2, 3) pole directions (forward, out, up) of the left and right limb on a body facing ``heading``."""
    f, o, u = fwd_out_up
    out = []
    for sign in (1.0, -1.0):
        local = np.array([sign * o, -f, u])  # PersonFrame at heading 0: forward -Y, left +X
        out.append((rot_z(heading) @ local[:, None])[..., 0])
    return np.stack(out, 1)


def _eased(tg: BodyTargets, ta: BodyTargets, tb: BodyTargets, t_s: np.ndarray, idle_s: float) -> BodyTargets:
    """``tg`` blended from ``ta``'s last frame over the first ``idle_s`` and into ``tb``'s first frame over the
    last ``idle_s`` (trunk, pelvis, arms and poles; the feet already meet them)."""
    w_in = min_jerk(t_s / idle_s)[:, None]
    w_out = min_jerk((t_s - (t_s[-1] - idle_s)) / idle_s)[:, None]
    out = {}
    for k, v in vars(tg).items():
        if k == "wrist_rot":
            r = np.stack(
                [slerp_matrices(np.repeat(ta.wrist_rot[-1:, s], len(t_s), 0), v[:, s], w_in[:, 0]) for s in (0, 1)], 1
            )
            out[k] = np.stack(
                [slerp_matrices(r[:, s], np.repeat(tb.wrist_rot[:1, s], len(t_s), 0), w_out[:, 0]) for s in (0, 1)], 1
            )
            continue
        a, b = getattr(ta, k)[-1], getattr(tb, k)[0]
        if k in ("heading_rad", "foot_yaw_rad"):  # the same angles up to whole turns: no spin at the ends
            a = v[0] + (a - v[0] + np.pi) % (2 * np.pi) - np.pi
            b = v[-1] + (b - v[-1] + np.pi) % (2 * np.pi) - np.pi
        shape = (-1,) + (1,) * (v.ndim - 1)
        wi, wo = w_in.reshape(shape), w_out.reshape(shape)
        x = a + wi * (v - a)
        out[k] = x + wo * (b - x)
    return BodyTargets(**out)
