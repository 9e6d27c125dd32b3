"""Kinds that handle a box on the floor: ``lift_box``, ``carry_box``, ``push_box``.

Every motion is written in the person's frame (see ``scene.py``) as min-jerk keyframes between a
few postures; the hands blend between relaxed arms, a pre-grasp 7 cm off the surface and the grasp,
and while they hold, the grasp is fixed in the object frame so the hands move with the box
(``handling.py``). The lifting tracks here also serve ``squat_pickup`` and ``one_hand_carry``, the
crouch-walk (:func:`crouch_walk`) also ``drag_long``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.synth.grasp import shoulder_offset
from repho_ros.synth.handling import (
    HELD_POLE,
    RELEASE_SHARE,
    box_side_grasps,
    grasp_anchors,
    grasp_pair,
    grasp_wrists,
    hand_keys,
    hands_and_poles,
    held_centre,
    posture_shoulders,
    shoulder_points,
)
from repho_ros.synth.posture import ARM_REACH_M, BALANCE_MARGIN_M, SHOULDER_HALF_WIDTH_M, choose_posture
from repho_ros.synth.scene import ClipSetup, Script, per_frame
from repho_ros.synth.targets import ANKLE_BACK_M, STAND_PELVIS_Z, body_targets, planted_feet
from repho_ros.synth.timing import track, walk

#: Legs-first lifting: halfway through, the pelvis has risen and backed off this much [m] with the
#: trunk still bent, and the box has risen this much relative to the shoulders [m].
LIFT_RISE_M = 0.15
LIFT_BACK_M = 0.05
LIFT_RAISE_M = 0.08
#: Variants tried in turn until the sequence passes its checks: extra box distance [m], and
#: whether the knees spread (wider stance, knees pointing out).
NEAR_EXTRA_M = (0.0, 0.06, 0.12)
PUSH_EXTRA_M = (0.0, -0.06, 0.06)
#: Boxes at least this tall are pushed at their near face, lower ones on their top [m].
TALL_PUSH_M = 0.6
#: While pushing, the legs swing forward: the crouch keeps the body this far from the box [m].
PUSH_CLEARANCE_M = 0.08
PUSH_POLE = (-0.3, 1.0, -0.7)


def lift_keys(span_s: tuple[float, float], low, mid, high) -> list[tuple[float, object]]:
    """Keys of a legs-first lift over ``span_s`` (start, end) [s]: ``low`` at the start, ``mid`` 45 % of the
    way and ``high`` at the end."""
    a, b = span_s
    return [(a, low), (a + 0.45 * (b - a), mid), (b, high)]


def lower_keys(span_s: tuple[float, float], high, mid, low) -> list[tuple[float, object]]:
    """Keys of putting down over ``span_s`` (start, end) [s]: ``high`` at the start, ``mid`` 55 % of the way
    and ``low`` at the end (the reverse of :func:`lift_keys`)."""
    a, b = span_s
    return [(a, high), (a + 0.55 * (b - a), mid), (b, low)]


def walk_dip(ph: dict, slot_s: float, t_s: np.ndarray) -> np.ndarray:
    """How much lower (T,) [m] the pelvis goes while walking over phase ``walk``: 3 cm, eased in and out
    over the first and last step slot of ``slot_s`` [s]."""
    w0, w1 = ph["walk"]
    return track([(w0, 0.0), (w0 + slot_s, 0.03), (w1 - slot_s, 0.03), (w1, 0.0)], t_s)


def pickup_phases(walk_s: float, carry: bool) -> list[tuple[str, object]]:
    """Phases (name, duration range [s] or duration [s]; see :func:`phase_schedule`) of picking an object
    up from the floor, holding it (``carry``: walking ``walk_s`` [s] with it) and putting it back down."""
    return [
        ("idle0", (0.3, 0.6)),
        ("reach", (1.0, 1.3)),
        ("settle", (0.15, 0.3)),
        ("lift", (1.0, 1.3)),
        ("hold", (0.2, 0.35) if carry else (0.5, 1.0)),
        ("walk", walk_s),
        ("hold2", (0.2, 0.35) if carry else 0.0),
        ("lower", (1.0, 1.3)),
        ("settle2", (0.15, 0.3)),
        ("release", (0.9, 1.2)),
        ("idle1", (0.3, 0.6)),
    ]


def pickup_body_track(ph: dict, t_s: np.ndarray, low: np.ndarray, mid: np.ndarray, carry_pose: np.ndarray):
    """Posture track (T, 3) (pelvis f, pelvis z, bend) of :func:`pickup_phases`: from standing down to
    ``low`` over ``reach``, up through ``mid`` to ``carry_pose`` over ``lift``, back over ``lower``, and up
    to standing once the hands have let go in ``release``."""
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])  # upright: pelvis = heading x CANONICAL_TO_ZUP
    q0, q1 = ph["release"]
    rise0 = q0 + RELEASE_SHARE * (q1 - q0)
    keys = [(0.0, stand), (ph["reach"][0], stand), (ph["reach"][1], low)]
    keys += lift_keys(ph["lift"], low, mid, carry_pose) + lower_keys(ph["lower"], carry_pose, mid, low)
    return track(keys + [(rise0, low), (q1, stand)], t_s)


def lift_or_carry(setup: ClipSetup, carry: bool) -> Script:
    """Lift a box from the floor and put it back (``carry`` = walk ~2 m with it in between).

    ``variant`` (0..5) places the box farther (``NEAR_EXTRA_M``) and, from 3 on, spreads the knees.
    """
    skel, rng, frame, shape, variant = setup.skel, setup.rng, setup.frame, setup.shape, setup.variant
    grasps = box_side_grasps(rng, shape)
    hy = shape.half_m[1]
    half_width = rng.uniform(0.09, 0.13)
    near = rng.uniform(0.27, 0.33)
    yaw = rng.uniform(-0.12, 0.12)
    lat = rng.uniform(-0.03, 0.03)
    bend_c = rng.uniform(0.05, 0.2)
    near += NEAR_EXTRA_M[variant % 3]
    knee_out = 0.25 if variant < 3 else 0.9
    half_width += 0.0 if variant < 3 else 0.05
    distance = rng.uniform(1.8, 2.2) if carry else 0.0
    steps = int(np.ceil(distance / 0.34)) + 1 if carry else 0
    slot = rng.uniform(0.48, 0.56)
    ph, t_s = setup.phases(pickup_phases(steps * slot * setup.tempo, carry))
    n = len(t_s)
    rot_obj = frame.yaw(yaw)

    # Postures (local f, z of the pelvis, trunk bend).
    g_local = [rot_obj @ grasps[s][0][0] for s in (0, 1)]  # wrist offsets from the object centre, world axes
    floor_a = frame.world(near + hy, lat, shape.bottom_m)
    wrists_floor = grasp_wrists(rot_obj, floor_a, grasps)
    squat, squat_info = choose_posture(
        skel,
        frame,
        shape,
        rot_obj,
        floor_a,
        wrists_floor,
        half_width,
        HELD_POLE,
        knee_out=knee_out,
        balance_margin_m=BALANCE_MARGIN_M,
    )
    carry_pose = np.array([0.0, STAND_PELVIS_Z - (0.03 if carry else 0.0), bend_c])
    s_c = carry_pose[:2] + shoulder_offset(bend_c)
    w_floor = frame.local(floor_a + 0.5 * (g_local[0] + g_local[1]))
    lateral = 0.5 * abs(frame.local(floor_a + g_local[0])[1] - frame.local(floor_a + g_local[1])[1])
    y_w = (near + hy) - w_floor[0]  # wrists this far behind the object centre
    w_f = max(0.17 + hy - y_w, s_c[0] + 0.12)
    r2 = ARM_REACH_M**2 - (lateral - SHOULDER_HALF_WIDTH_M) ** 2 - (w_f - s_c[0]) ** 2
    w_z = s_c[1] - np.sqrt(max(r2, 0.01))
    z_w = w_floor[2] - shape.bottom_m  # wrist height above the object centre
    carry_off = np.array([w_f + y_w - carry_pose[0], w_z - z_w - carry_pose[1]])  # object centre vs pelvis (f, z)

    # Walk (carry only): pelvis progress and feet.
    if carry:
        progress, st = walk(t_s, ph["walk"], distance, steps, -ANKLE_BACK_M, int(rng.integers(2)))
        ankle_f, lift = st.ankle_f_m, st.ankle_lift_m
    else:
        progress = np.zeros(n)
        ankle_f, lift = planted_feet(n)
    # Lifting goes legs first: the pelvis rises and backs off with the trunk still bent while the box
    # rises straight up in front of the knees, then the trunk straightens and the box comes in.
    mid_body = squat + np.array([-LIFT_BACK_M, LIFT_RISE_M, 0.0])
    body = pickup_body_track(ph, t_s, squat, mid_body, carry_pose)
    if carry:  # crouch a little lower while walking
        body[:, 1] -= walk_dip(ph, slot, t_s)
    pelvis_fz = np.stack([body[:, 0] + progress, body[:, 1]], -1)
    bend = body[:, 2]

    # Object: on the floor, or carried along with the shoulders. Relative to the shoulder midpoint it
    # goes from where it sat at the squat, a little up, to the carry pose; every key is within reach, so
    # is every blend of two (the reach is a ball), and the hands hold on throughout.
    c_squat = floor_a - posture_shoulders(frame, squat)
    c_carry = held_centre(frame, carry_pose, carry_off, lat) - posture_shoulders(frame, carry_pose)
    c_mid = c_squat + np.array([0.0, 0.0, LIFT_RAISE_M])
    c_rel = track(
        lift_keys(ph["lift"], c_squat, c_mid, c_carry) + lower_keys(ph["lower"], c_carry, c_mid, c_squat), t_s
    )
    carried = shoulder_points(frame, pelvis_fz, bend) + c_rel
    floor = floor_a + np.outer(progress, frame.forward)
    in_hands = (t_s > ph["lift"][0]) & (t_s < ph["lower"][1])
    obj_trans = np.where(in_hands[:, None], carried, floor)
    obj_rot = per_frame(rot_obj, n)

    keys = hand_keys(ph, "reach", "settle", "release")
    anchors = grasp_anchors(obj_rot, obj_trans, grasps)
    hands, poles = hands_and_poles(skel, frame, t_s, pelvis_fz, bend, anchors, keys, HELD_POLE)
    targets = body_targets(skel, frame, t_s, pelvis_fz, bend, ankle_f, lift, half_width, hands, poles, knee_out)
    holding = (t_s >= ph["settle"][1]) & (t_s <= ph["release"][0])
    supported = ~in_hands
    extra = {
        "walk_distance_m": float(distance),
        "object_yaw_rad": float(yaw),
        "balance_error_m": squat_info["balance_error_m"],
    }
    return Script(t_s, shape, obj_rot, obj_trans, targets, holding, supported, extra)


def crouch_walk_phases(walk_s: float) -> list[tuple[str, object]]:
    """Phases (see :func:`phase_schedule`) of crouching at an object, walking ``walk_s`` [s] with it and letting go."""
    return [
        ("idle0", (0.3, 0.6)),
        ("reach", (1.1, 1.4)),
        ("settle", (0.15, 0.3)),
        ("walk", walk_s),
        ("settle2", (0.15, 0.3)),
        ("release", (1.0, 1.3)),
        ("idle1", (0.3, 0.6)),
    ]


@dataclass(frozen=True)
class CrouchWalk:
    """How a kind of :func:`crouch_walk` holds and walks.

    Attributes:
        pelvis_ahead_m: per variant, how far the crouched pelvis is ahead of the feet [m].
        lift_m: swing-foot clearance [m].
        pole: elbow bend direction (forward, out, up) while holding.
        knee_out: knee spread (``targets.body_targets``).
    """

    pelvis_ahead_m: tuple[float, ...]
    lift_m: float
    pole: tuple[float, float, float]
    knee_out: float = 0.25


def crouch_walk(
    setup: ClipSetup,
    how: CrouchWalk,
    ph: dict,
    t_s: np.ndarray,
    grasps,
    rot_obj: np.ndarray,
    box0: np.ndarray,
    crouch: np.ndarray,
    walk_m: float,
    steps: int,
    half_width: float,
) -> Script:
    """The clip of a :func:`crouch_walk_phases` kind (``push_box``, ``drag_long``): crouch at the object over
    ``reach``, grip it by ``grasps`` in ``settle``, walk ``walk_m`` [m] (< 0: backwards) in ``steps`` steps over
    ``walk`` with the object sliding along the floor, let go and stand up over ``release``.

    ``crouch`` is the posture (pelvis f, pelvis z, bend) found for the object at ``box0`` (3,) [m] turned by
    ``rot_obj`` (3, 3); the object is first moved along the heading so that the crouched pelvis is
    ``how.pelvis_ahead_m[setup.variant]`` ahead of the feet. The script's ``extra`` is left to the caller.
    """
    skel, rng, frame = setup.skel, setup.rng, setup.frame
    pelvis_ahead_m = how.pelvis_ahead_m[setup.variant]
    box0 = box0 - (crouch[0] - pelvis_ahead_m) * frame.forward
    crouch = np.array([pelvis_ahead_m, crouch[1], crouch[2]])
    stand = np.array([0.0, STAND_PELVIS_Z, 0.0])  # upright: pelvis = heading x CANONICAL_TO_ZUP
    progress, st = walk(t_s, ph["walk"], walk_m, steps, -ANKLE_BACK_M, int(rng.integers(2)), lift_m=how.lift_m)
    q0, q1 = ph["release"]
    rise0 = q0 + RELEASE_SHARE * (q1 - q0)
    body = track([(0.0, stand), (ph["reach"][0], stand), (ph["reach"][1], crouch), (rise0, crouch), (q1, stand)], t_s)
    pelvis_fz = np.stack([body[:, 0] + progress, body[:, 1]], -1)
    obj_trans = box0 + np.outer(progress, frame.forward)
    obj_rot = per_frame(rot_obj, len(t_s))
    anchors = grasp_anchors(obj_rot, obj_trans, grasps)
    keys = hand_keys(ph, "reach", "settle", "release")
    hands, poles = hands_and_poles(skel, frame, t_s, pelvis_fz, body[:, 2], anchors, keys, how.pole)
    targets = body_targets(
        skel, frame, t_s, pelvis_fz, body[:, 2], st.ankle_f_m, st.ankle_lift_m, half_width, hands, poles, how.knee_out
    )
    holding = (t_s >= ph["settle"][1]) & (t_s <= q0)
    return Script(t_s, setup.shape, obj_rot, obj_trans, targets, holding, np.ones(len(t_s), bool))


#: push_box's crouch-walk: forward, the feet lifted 6 cm.
PUSH_WALK = CrouchWalk(PUSH_EXTRA_M, 0.06, PUSH_POLE)


def push(setup: ClipSetup) -> Script:
    """Bend down, put both hands on the near face of a box and push it ~1 m along the floor.

    ``variant`` (0..2) leaves the crouched pelvis ``PUSH_EXTRA_M`` ahead of the feet (box farther).
    """
    skel, rng, frame, shape = setup.skel, setup.rng, setup.frame, setup.shape
    hx, hy, hz = shape.half_m
    a = min(0.17, hx - 0.05)
    edge = rng.uniform(0.06, 0.1)
    tilt = rng.uniform(0.1, 0.35)
    if 2 * hz >= TALL_PUSH_M:  # palms on the near face, fingers up
        contacts = [(a, hy, hz - edge), (-a, hy, hz - edge)]
        fingers, inward = [(-tilt, 0.0, 1.0), (tilt, 0.0, 1.0)], [(0, -1, 0), (0, -1, 0)]
    else:  # a low box: palms on the top face behind the near edge, fingers forward
        contacts = [(a, hy - edge, hz), (-a, hy - edge, hz)]
        fingers, inward = [(-tilt, -1.0, 0.0), (tilt, -1.0, 0.0)], [(0, 0, -1), (0, 0, -1)]
    grasps = grasp_pair(shape, contacts, inward, fingers)
    half_width = rng.uniform(0.1, 0.14)
    yaw = rng.uniform(-0.1, 0.1)
    distance = rng.uniform(0.8, 1.4)
    steps = int(np.ceil(distance / 0.28)) + 1
    slot = rng.uniform(0.5, 0.6)
    ph, t_s = setup.phases(crouch_walk_phases(steps * slot * setup.tempo))
    rot_obj = frame.yaw(yaw)

    # The box stands ahead; the crouch is searched for its grasp.
    box_f = rng.uniform(0.5, 0.62) + hy
    box0 = frame.world(box_f, 0.0, shape.bottom_m)
    crouch, _ = choose_posture(
        skel,
        frame,
        shape,
        rot_obj,
        box0,
        grasp_wrists(rot_obj, box0, grasps),
        half_width,
        PUSH_POLE,
        elevations=(1.2, 0.95, 0.7, 0.45, 0.2),
        z_range=(0.6, 0.86),
        clearance_m=PUSH_CLEARANCE_M,
        feet_follow=True,
    )
    script = crouch_walk(setup, PUSH_WALK, ph, t_s, grasps, rot_obj, box0, crouch, distance, steps, half_width)
    script.extra = {"push_distance_m": float(distance), "object_yaw_rad": float(yaw)}
    return script
