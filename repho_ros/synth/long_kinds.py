"""Long synthetic kinds: several interactions with one object in a row, with the walks and turns between them
(20-60 s at 30 fps), as long recordings (BEHAVE, InterCap) have them.

A long kind is a list of pieces (:data:`LONG_PIECES`), each a short kind's builder (``generator.BUILDERS``) or
``pickup_turn`` (squat down and pick the box up, turn on the spot with it in small steps, put it down: the
squat played forward, a held turn, and the squat played backwards). Each piece is built in the person frame
at the origin with its own random draws and the first of its variants that passes the invariants on its own,
then placed rigidly so that its object starts where the previous piece left it (``compose.place_script``);
``compose.walk_between`` walks from one piece to the next (away from the object, to a point drawn 0.3-0.8 m
away, back, around the object when the way crosses it, and into the next start). Between pieces the person
stands with relaxed arms and the object rests on the floor, so every junction is at rest.

The whole sequence meets the same invariants as the short kinds (``invariants.py``) and gets the same noise
(``noise.apply_noise``). The meta holds what a short kind's does, with ``variant`` per piece and ``pieces``
(``[[name, start, stop), ...]`` frame runs of the interactions and the walks).
"""

from __future__ import annotations

import numpy as np

from repho_ros.body.skeleton import Skeleton
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.synth.camera import CameraConfig, make_camera
from repho_ros.synth.compose import concat_scripts, place_script, placement_onto, reverse_script, walk_between, yaw_of
from repho_ros.synth.invariants import badness, measure, passes
from repho_ros.synth.objects import make_object
from repho_ros.synth.pose import BodyTargets, solve_pose
from repho_ros.synth.scene import ClipSetup, ObjectShape, PersonFrame, Script, segments
from repho_ros.synth.timing import phase_schedule
from repho_ros.synth.turning import step_angles, turn_about

#: The long kinds: their pieces in order (a walk between every two), and the objects they may use.
LONG_PIECES: dict[str, tuple[str, ...]] = {
    "long_carry_cycles": ("carry_box", "lift_box", "carry_box"),
    "long_pickup_turn": ("pickup_turn", "pickup_turn"),
    "long_push_lift": ("push_box", "lift_box", "push_box"),
    "long_sit_carry": ("sit_stool", "carry_box"),
}
LONG_OBJECTS: dict[str, tuple[str, ...]] = {
    "long_carry_cycles": ("boxsmall", "boxmedium"),
    "long_pickup_turn": ("boxsmall", "boxmedium"),
    "long_push_lift": ("boxlong",),
    "long_sit_carry": ("stool",),
}
LONG_KINDS: tuple[str, ...] = tuple(LONG_PIECES)
LONG_DESCRIPTIONS: dict[str, str] = {
    "long_carry_cycles": "lift a box, carry it ~2 m, put it down, walk off and back, lift it and put it back, "
    "walk off and back, carry it again",
    "long_pickup_turn": "twice: squat, pick a box up, turn on the spot with it, put it down; walk off and back "
    "in between",
    "long_push_lift": "push a long box ~1 m, walk off and back, lift it and put it back, walk off and back, "
    "push it again",
    "long_sit_carry": "sit on a stool and get up, walk around it, lift it, carry it ~2 m and put it down",
}
#: Generator seeds of the held-out ``long`` set (the bench's clips; never in a pretraining corpus).
LONG_HELDOUT_SEEDS = range(1200, 1300)
#: Frame rate [Hz]; pieces are never compressed in time (the short kinds' 10 s limit does not apply).
LONG_FPS = 30.0
#: Longest clip [s]: a chain longer than this drops the walks off and back (the walks go straight).
LONG_MAX_S = 60.0
_NO_LIMIT_S = 1.0e3
_PIECE_KIND_INDEX = 100
#: How many sets of random draws a piece may try before the least bad variant is kept.
PIECE_REDRAWS = 4


def long_suite(count_per_kind: int = 1) -> list[tuple[str, int]]:
    """The held-out ``long`` set: ``(kind, seed)`` for every long kind and the first ``count_per_kind`` seeds of
    :data:`LONG_HELDOUT_SEEDS`."""
    return [(k, s) for s in LONG_HELDOUT_SEEDS[:count_per_kind] for k in LONG_KINDS]


def _num_variants(piece: str) -> int:
    from repho_ros.synth.generator import NUM_VARIANTS

    return NUM_VARIANTS["squat_pickup" if piece == "pickup_turn" else piece]


def pickup_turn(setup: ClipSetup) -> Script:
    """Squat and pick a box up (``squat_pickup``), turn on the spot with it by 60-180 deg in small steps, and put it
    down again (the squat played backwards, turned with the body)."""
    from repho_ros.synth.kinds_hold import squat_pickup

    up = squat_pickup(setup)
    total = setup.rng.uniform(np.pi / 3, np.pi) * setup.rng.choice([-1.0, 1.0])
    num_steps = max(2, int(np.ceil(abs(total) / 0.45)) + 1)
    ph, t_s = phase_schedule(
        setup.rng,
        setup.tempo,
        [("idle0", 0.0), ("turn", num_steps * 0.55), ("idle1", (0.3, 0.5))],
        setup.fps,
        _NO_LIMIT_S,
    )
    n = len(t_s)
    last = BodyTargets(**{k: np.repeat(v[-1:], n, 0) for k, v in vars(up.targets).items()})
    yaw, st = step_angles(t_s, ph["turn"], total, abs(total) / (num_steps - 1))
    tg, rot, trans = turn_about(
        last,
        np.repeat(up.obj_rot[-1:], n, 0),
        np.repeat(up.obj_trans_m[-1:], n, 0),
        yaw,
        np.zeros(3),
        st.ankle_f_m,
        st.ankle_lift_m,
    )
    turn = Script(t_s, up.shape, rot, trans, tg, np.ones(n, bool), np.zeros(n, bool))
    down = place_script(reverse_script(up), total, np.zeros(2))
    script = concat_scripts([up, turn, down], setup.fps)
    script.extra = {"turn_rad": float(total), "balance_error_m": up.extra.get("balance_error_m", 0.0)}
    return script


def _builder(piece: str):
    from repho_ros.synth.generator import BUILDERS

    return pickup_turn if piece == "pickup_turn" else BUILDERS[piece]


def script_sequence(script: Script, name: str, fps: float, meta: dict) -> tuple[HOISequence, dict]:
    """The posed :class:`HOISequence` of ``script`` (IK of ``pose.solve_pose``) and the IK's report."""
    skel = Skeleton.mean_shape()
    pose, trans, info = solve_pose(skel, script.targets)
    n = len(script.t_s)
    meta = {
        **meta,
        "hold_segments": segments(script.holding),
        "support_segments": segments(script.supported),
        "max_reach_error_m": float(max(info["ankle_err_m"].max(), info["wrist_err_m"].max())),
    }
    seq = HOISequence(
        name=name,
        fps=float(fps),
        frame_times_s=np.arange(n) / fps,
        valid=np.ones(n, bool),
        human=HumanMotion(pose, np.zeros(10), trans, "neutral"),
        obj=ObjectMotion(
            script.shape.name,
            make_object(script.shape.name),
            script.obj_rot.copy(),
            script.obj_trans_m.copy(),
            script.shape.scale,
        ),
        world_from_source=np.eye(4),
        meta=meta,
    )
    return seq, info


def _piece(piece: str, key: list[int], shape: ObjectShape, tempo: float) -> tuple[Script, int]:
    """One piece built at the origin facing heading 0: the first of its variants whose posed clip passes the
    invariants, with the random draws of ``key``; when no variant passes, the draws of ``key + [1]``, then
    ``key + [2]`` ... (at most :data:`PIECE_REDRAWS`), else the least bad. Returns the script and its
    variant (plus 100 per redraw)."""
    skel = Skeleton.mean_shape()
    best, best_bad = None, np.inf
    for redraw in range(PIECE_REDRAWS):
        draws = key if redraw == 0 else [*key, redraw]
        for variant in range(_num_variants(piece)):
            frame = PersonFrame((0.0, 0.0), 0.0)
            setup = ClipSetup(skel, np.random.default_rng(draws), frame, shape, LONG_FPS, tempo, _NO_LIMIT_S, variant)
            script = _builder(piece)(setup)
            balance = script.extra.get("balance_error_m", 0.0)
            if balance >= 1e-3 and best is not None:
                continue  # fails its balance whatever the IK gives: not worth posing
            seq, _ = script_sequence(script, piece, LONG_FPS, {})
            reach = seq.meta["max_reach_error_m"] + balance
            report = measure(seq, stride=2)
            if passes(report, reach_error_m=reach):
                return script, variant + 100 * redraw
            if badness(report, reach) < best_bad:
                best, best_bad = (script, variant + 100 * redraw), badness(report, reach)
    return best


def _chain(pieces, built, walks, heading: float, origin, wander: bool) -> tuple[list[Script], list[str]]:
    """The pieces placed in the world, one after the other on the object, with the walks between them: each walk
    steps away from the object, with ``wander`` to a point ``(angle off the way away [rad], extra distance [m],
    stance half width [m])`` of ``walks`` farther off, and back into the next piece's start."""
    skel = Skeleton.mean_shape()
    chain: list[Script] = []
    names: list[str] = []
    for i, (piece, (script, _)) in enumerate(zip(pieces, built)):
        if not chain:
            chain.append(place_script(script, heading, origin))
            names.append(piece)
            continue
        placed = place_script(script, *placement_onto(script, chain[-1].obj_rot[-1], chain[-1].obj_trans_m[-1]))
        prev = chain[-1]
        obj_xy, away = prev.obj_trans_m[-1, :2], prev.targets.pelvis_m[-1, :2] - prev.obj_trans_m[-1, :2]
        angle_off, extra_m, half_width = walks[i - 1]
        angle = np.arctan2(away[1], away[0]) + angle_off
        via = [obj_xy + (np.linalg.norm(away) + extra_m) * np.array([np.cos(angle), np.sin(angle)])] if wander else []
        chain.append(walk_between(skel, prev, placed, LONG_FPS, via=via, half_width_m=half_width))
        chain.append(placed)
        names += ["walk", piece]
    return chain, names


def generate_long(
    kind: str, seed: int, num_pieces: int | None = None, camera: CameraConfig | None = None
) -> HOISequence:
    """A ground-truth long sequence of ``kind`` (one of :data:`LONG_KINDS`) for ``seed``: the same seed gives the
    same sequence. ``num_pieces`` keeps only the first pieces (a shorter clip, e.g. for tests)."""
    rng = np.random.default_rng([seed, _PIECE_KIND_INDEX + LONG_KINDS.index(kind)])
    choices = LONG_OBJECTS[kind]
    name = str(choices[int(rng.integers(len(choices)))])
    shape = ObjectShape(name, float(rng.uniform(0.9, 1.1)))
    origin = rng.uniform(-1.0, 1.0, 2)
    heading = float(rng.uniform(-np.pi, np.pi))
    tempo = float(rng.uniform(0.9, 1.1))
    pieces = LONG_PIECES[kind][: num_pieces or None]
    built = [
        _piece(p, [seed, _PIECE_KIND_INDEX + LONG_KINDS.index(kind), i + 1], shape, tempo) for i, p in enumerate(pieces)
    ]
    walks = [
        (float(rng.uniform(-0.8, 0.8)), float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.09, 0.13)))
        for _ in pieces[1:]
    ]
    for wander in (True, False):  # without the walks off and back if the clip would be too long
        chain, names = _chain(pieces, built, walks, heading, origin, wander)
        if (sum(len(c.t_s) - 1 for c in chain) + 1) / LONG_FPS <= LONG_MAX_S:
            break
    runs, start = [], 0
    for i, (piece_name, part) in enumerate(zip(names, chain)):
        n = len(part.t_s) - (1 if i else 0)  # concat_scripts drops each later part's first frame
        runs.append([piece_name, start, start + n])
        start += n
    variants = [v for _, v in built]
    script = concat_scripts(chain, LONG_FPS)
    cam = make_camera(
        script.targets.pelvis_m[:, :2].mean(0),
        PersonFrame(tuple(origin), heading).forward,
        np.random.default_rng([seed, _PIECE_KIND_INDEX + LONG_KINDS.index(kind), 0]),
        camera or CameraConfig(),
    )
    meta = {
        "generator": "repho-synth-long-1",
        "kind": kind,
        "seed": int(seed),
        "object": name,
        "scale": shape.scale,
        "variant": variants,
        "pieces": runs,
        "camera_from_world": cam.tolist(),
        "object_yaw_rad": yaw_of(script.obj_rot[0]),
    }
    seq, _ = script_sequence(script, f"synth_{kind}_{seed}_{name}", LONG_FPS, meta)
    return seq.validate(f"synth:{kind}:{seed}")
