"""Ground-truth human-object interactions made with the built-in body and procedural objects.

``generate(kind, seed)`` returns a clean :class:`~repho_ros.data.sequence.HOISequence` (30 fps,
3-10 s, every frame valid) of one of the :data:`KINDS` (see :data:`KIND_DESCRIPTIONS`, docs/SYNTH.md). The seed picks
the object (among the kind's), its scale, the person's
place and heading, and the timing; the same seed gives the same sequence. Poses come from the
analytic IK of ``ik.py``; the construction guarantees (and the tests check) that hands touch the
object within 1 cm while holding, planted feet do not slide, the object rests on the floor when not
held, and the body sinks at most a few millimetres into the object.

A kind may have a few deterministic variants of its motion (e.g. the box placed farther); the
first that passes the invariant checks of ``invariants.py`` is returned.

The meta holds ``kind``, ``seed``, ``object``, ``scale``, ``variant``, ``hold_segments`` and
``support_segments`` (``[[start, stop), ...]`` frame runs where the hands hold the object / the
object rests on the floor), ``camera_from_world`` (4x4 list, a Kinect-like camera in front of the
person, used by the camera-frame writers and the noise model) and kind-specific facts; a one-handed
kind adds ``hold_hands`` (``[0]`` = the left hand holds, ``[1]`` = the right).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.config import doc_field
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError
from repho_ros.synth.camera import CameraConfig, make_camera
from repho_ros.synth.invariants import badness, measure, passes
from repho_ros.synth.kinds_ball import kick_ball, overhead_lift
from repho_ros.synth.kinds_body import sit, turn_ball
from repho_ros.synth.kinds_box import lift_or_carry, push
from repho_ros.synth.kinds_drag import drag_long
from repho_ros.synth.kinds_hold import squat_pickup, turn_hold
from repho_ros.synth.kinds_onehand import one_hand_carry
from repho_ros.synth.kinds_seat import sit_chair
from repho_ros.synth.long_kinds import LONG_KINDS, generate_long
from repho_ros.synth.objects import make_object
from repho_ros.synth.pose import solve_pose
from repho_ros.synth.scene import ClipSetup, ObjectShape, PersonFrame, segments

GENERATOR_TAG = "repho-synth-1"

#: Objects each kind may use (the seed picks one unless the config names it). The order is fixed:
#: a kind's index seeds its random draws, so new kinds go at the end.
KIND_OBJECTS: dict[str, tuple[str, ...]] = {
    "lift_box": ("boxsmall", "boxmedium", "boxlong", "suitcase"),
    "carry_box": ("boxsmall", "boxmedium"),
    "push_box": ("boxlarge", "boxlong"),
    "sit_stool": ("stool",),
    "turn_ball": ("basketball", "yogaball"),
    "squat_pickup": ("boxsmall", "boxmedium"),
    "turn_hold": ("boxsmall", "boxmedium", "toolbox"),
    "sit_chair": ("chairwood", "chair"),
    "overhead_lift": ("basketball", "soccerball"),
    "kick_ball": ("soccerball", "basketball"),
    "drag_long": ("boxlong", "suitcase"),
    "one_hand_carry": ("toolbox", "suitcase"),
}
#: The interaction kinds, in a fixed order.
KINDS: tuple[str, ...] = tuple(KIND_OBJECTS)
#: One line per kind, for ``repho synth --list`` and the docs.
KIND_DESCRIPTIONS: dict[str, str] = {
    "lift_box": "bend down, lift a box from the floor with both hands, hold it, put it back",
    "carry_box": "lift a box from the floor, walk ~2 m with it, put it down",
    "push_box": "crouch and push a large or long box ~1 m along the floor with both hands",
    "sit_stool": "sit down on a stool behind you and stand up again",
    "turn_ball": "hold a ball in front with both hands and turn it one way and back",
    "squat_pickup": "stand in place, squat deeply (heels down, pelvis 0.40-0.52 m), take a box from the floor, "
    "stand up holding it and twist a little",
    "turn_hold": "hold a box in front and turn on the spot by 60-180 deg in small steps",
    "sit_chair": "sit down on a chair with a backrest and get up again",
    "overhead_lift": "raise a ball held at the chest above the head and bring it back down",
    "kick_ball": "stand on one leg and kick a ball on the floor so that it rolls away",
    "drag_long": "crouch at the end of a lying long box or suitcase and drag it backwards ~1 m",
    "one_hand_carry": "pick up a toolbox or suitcase with one hand, carry it at the side ~1.5 m, put it down",
}


@dataclass
class SynthConfig:
    """Knobs of the ground-truth generator."""

    fps: float = doc_field(30.0, "frame rate [Hz]")
    object: str = doc_field("", "object name; empty = chosen by the seed among the kind's objects")
    scale_range: tuple = doc_field((0.9, 1.1), "range of the uniform object scale")
    tempo_range: tuple = doc_field((0.9, 1.1), "range of the factor applied to every phase duration")
    max_duration_s: float = doc_field(10.0, "longest sequence [s]; phases are compressed to fit")
    placement_radius_m: float = doc_field(1.0, "the person starts uniformly within this square half-size [m]")
    camera: CameraConfig = doc_field(CameraConfig, "synthetic camera placement")


#: How many variants of a motion each kind can try (see the kinds' ``variant`` argument).
NUM_VARIANTS = {
    "lift_box": 6,
    "carry_box": 6,
    "push_box": 3,
    "sit_stool": 1,
    "turn_ball": 3,
    "squat_pickup": 6,
    "turn_hold": 3,
    "sit_chair": 3,
    "overhead_lift": 3,
    "kick_ball": 3,
    "drag_long": 3,
    "one_hand_carry": 3,
}
#: The builder ``f(setup: ClipSetup) -> Script`` of each kind.
BUILDERS = {
    "lift_box": partial(lift_or_carry, carry=False),
    "carry_box": partial(lift_or_carry, carry=True),
    "push_box": push,
    "sit_stool": sit,
    "turn_ball": turn_ball,
    "squat_pickup": squat_pickup,
    "turn_hold": turn_hold,
    "sit_chair": sit_chair,
    "overhead_lift": overhead_lift,
    "kick_ball": kick_ball,
    "drag_long": drag_long,
    "one_hand_carry": one_hand_carry,
}


def _attempt(kind: str, seed: int, cfg: SynthConfig, variant: int) -> HOISequence:
    """One variant of the sequence (the random draws are the same for every variant)."""
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    choices = KIND_OBJECTS[kind]
    pick = int(rng.integers(len(choices)))  # drawn even when the config names the object
    name = cfg.object or str(choices[pick])
    scale = float(rng.uniform(*cfg.scale_range))
    origin = rng.uniform(-cfg.placement_radius_m, cfg.placement_radius_m, 2)
    frame = PersonFrame(tuple(float(v) for v in origin), float(rng.uniform(-np.pi, np.pi)))
    tempo = float(rng.uniform(*cfg.tempo_range))
    skel = Skeleton.mean_shape()
    setup = ClipSetup(skel, rng, frame, ObjectShape(name, scale), cfg.fps, tempo, cfg.max_duration_s, variant)
    script = BUILDERS[kind](setup)
    pose, trans, info = solve_pose(skel, script.targets)
    n = len(script.t_s)
    mean_xy = script.targets.pelvis_m[:, :2].mean(axis=0)
    cam = make_camera(mean_xy, frame.forward, np.random.default_rng([seed, KINDS.index(kind), 1]), cfg.camera)
    meta = {
        "generator": GENERATOR_TAG,
        "kind": kind,
        "seed": seed,
        "object": name,
        "scale": scale,
        "variant": variant,
        "hold_segments": segments(script.holding),
        "support_segments": segments(script.supported),
        "camera_from_world": cam.tolist(),
        "max_reach_error_m": float(max(info["ankle_err_m"].max(), info["wrist_err_m"].max())),
        **script.extra,
    }
    return HOISequence(
        name=f"synth_{kind}_{seed}_{name}",
        fps=float(cfg.fps),
        frame_times_s=script.t_s.copy(),
        valid=np.ones(n, bool),
        human=HumanMotion(pose, np.zeros(10), trans, "neutral"),
        obj=ObjectMotion(name, make_object(name), script.obj_rot.copy(), script.obj_trans_m.copy(), scale),
        world_from_source=np.eye(4),
        meta=meta,
    )


def generate(kind: str, seed: int, cfg: SynthConfig | None = None) -> HOISequence:
    """A ground-truth sequence of ``kind`` (one of :data:`KINDS`, or of the long kinds
    ``long_kinds.LONG_KINDS``, which take only ``cfg.camera``) for ``seed``.

    Raises:
        InputError: unknown kind, or a configured object the kind cannot use.
    """
    cfg = cfg or SynthConfig()
    if kind in LONG_KINDS:
        return generate_long(kind, int(seed), camera=cfg.camera)
    if kind not in KIND_OBJECTS:
        raise InputError("synth", f"unknown kind {kind!r}; known: {', '.join(KINDS + LONG_KINDS)}", "kind")
    choices = KIND_OBJECTS[kind]
    if cfg.object and cfg.object not in choices:
        raise InputError("synth", f"kind {kind} uses objects {', '.join(choices)}, not {cfg.object!r}", "object")
    seed = int(seed)
    best, best_bad = None, np.inf
    for variant in range(NUM_VARIANTS[kind]):
        seq = _attempt(kind, seed, cfg, variant)
        report = measure(seq, stride=2)
        # A kind that asks its posture for balance reports how far the centre of mass missed it [m]; it
        # counts like a reach error, so the next variant (a box farther away, ...) is tried.
        reach = seq.meta["max_reach_error_m"] + seq.meta.get("balance_error_m", 0.0)
        if passes(report, reach_error_m=reach):
            best = seq
            break
        if badness(report, reach) < best_bad:
            best, best_bad = seq, badness(report, reach)
    seq = best
    return seq.validate(f"synth:{kind}:{seed}")
