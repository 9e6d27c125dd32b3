"""The motion library: every kind of ``repho synth`` meets the generator's invariants over several
seeds, does what its description says (numbers checked on the posed body), varies with the seed,
and its noisy files load through the normal loaders.

The first five kinds are checked in depth by test_synth_generator.py on seeds 1 and 2; here every
kind is measured on seed 0 too, and each newer kind on seeds 0, 1 and 2.
"""

from functools import cache

import numpy as np
import pytest

from repho_ros.body.geometry import centre_of_mass
from repho_ros.body.skeleton import Skeleton
from repho_ros.cli.main import main
from repho_ros.sim.config import DEFAULT_OBJECT_MASSES_KG
from repho_ros.synth import KIND_DESCRIPTIONS, KIND_OBJECTS, KINDS, KNOWN_OBJECT_NAMES, generate
from repho_ros.synth.contacts import body_points, default_surface, object_sdf
from repho_ros.synth.invariants import LIMITS, mask_of, measure
from repho_ros.synth.long_kinds import LONG_KINDS
from repho_ros.synth.objects import template

BASE_KINDS = ("lift_box", "carry_box", "push_box", "sit_stool", "turn_ball")
NEW_KINDS = tuple(k for k in KINDS if k not in BASE_KINDS)
FEET = ((7, 10), (8, 11))
LEFT_HAND = (20,) + tuple(range(22, 37))
RIGHT_HAND = (21,) + tuple(range(37, 52))


def seeds_of(kind):
    return (0,) if kind in BASE_KINDS else (0, 1, 2)


@cache
def seq_of(kind: str, seed: int):
    return generate(kind, seed)


@cache
def posed(kind: str, seed: int):
    """Body surface points (T, P, 3) and their signed distance to the object (T, P)."""
    seq = seq_of(kind, seed)
    pts = body_points(seq, None, default_surface())
    return pts, object_sdf(seq.obj, pts)


def _joints(seq):
    return Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa, seq.human.trans_m)[0]


def test_list_names_at_least_12_kinds_each_with_a_description(capsys):
    assert main(["synth", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(KINDS) + len(LONG_KINDS) and len(KINDS) >= 12  # the long kinds follow
    for line, kind in zip(lines, KINDS):
        name, rest = line.split(": ", 1)
        assert name == kind and rest == f"{KIND_DESCRIPTIONS[kind]} ({', '.join(KIND_OBJECTS[kind])})"
    assert set(BASE_KINDS) <= set(KINDS) and KINDS[:5] == BASE_KINDS  # the first kinds keep their seeds
    for kind in NEW_KINDS:
        for name in KIND_OBJECTS[kind]:  # dataset names, with a template and a simulator mass
            assert name in KNOWN_OBJECT_NAMES and DEFAULT_OBJECT_MASSES_KG[name] > 0


#: Kinds whose seeds take over ~10 s to check.
SLOW_KINDS = ("one_hand_carry", "sit_chair")


@pytest.mark.parametrize("kind", [pytest.param(k, marks=pytest.mark.slow) if k in SLOW_KINDS else k for k in KINDS])
def test_invariants_hold_over_several_seeds(kind):
    surf = default_surface()
    for seed in seeds_of(kind):
        seq = seq_of(kind, seed)
        assert seq.fps == 30.0 and 3.0 <= seq.num_frames / seq.fps <= 10.0 + 1e-9 and seq.valid.all()
        assert seq.meta["max_reach_error_m"] < 1e-6
        report = measure(seq)
        for key, limit in LIMITS.items():
            assert report[key] < limit, f"{kind} seed {seed}: {key} {report[key]:.4f} >= {limit}"
        # Independently of measure(): hands at the object while holding, feet on the floor.
        pts, sdf = posed(kind, seed)
        hold = mask_of(seq.meta["hold_segments"], seq.num_frames)
        for k in seq.meta.get("hold_hands", (0, 1)):
            hand = np.isin(surf.joint, (LEFT_HAND, RIGHT_HAND)[k])
            if hold.any():
                assert sdf[hold][:, hand].min(axis=1).max() < 0.01
        soles = np.stack([pts[:, np.isin(surf.joint, f), 2].min(axis=1) for f in FEET], 1)
        assert np.abs(soles[0]).max() < 0.002  # standing on both feet at the start
        assert np.all(soles.min(axis=1) < 0.002)  # never both feet off the floor
        assert pts[..., 2].min() > -0.01


def test_squat_pickup_stands_in_place_squats_deeply_heels_down_and_ends_holding():
    surf = default_surface()
    for seed in seeds_of("squat_pickup"):
        seq = seq_of("squat_pickup", seed)
        pos = _joints(seq)
        assert 0.38 <= pos[:, 0, 2].min() <= 0.53  # the pelvis goes down to 0.40-0.52 m
        ankles = pos[:, 7:9, :2]
        assert np.linalg.norm(ankles - ankles[0], axis=-1).max() < 1e-3  # no step
        pts, _ = posed("squat_pickup", seed)
        for foot in FEET:
            heel_and_toe = pts[:, np.isin(surf.joint, foot), 2].min(axis=1)
            assert heel_and_toe.max() < 0.002  # each foot flat on the floor in every frame
        hold = mask_of(seq.meta["hold_segments"], seq.num_frames)
        assert not hold[0] and hold[-1]  # from the floor into the hands, held to the end
        lowest = seq.obj.vertices()[..., 2].min(axis=1)
        assert abs(lowest[0]) < 0.005 and lowest[-1] > 0.4
        heading = np.arctan2(pos[-1, 2, 1] - pos[-1, 1, 1], pos[-1, 2, 0] - pos[-1, 1, 0]) - np.arctan2(
            pos[0, 2, 1] - pos[0, 1, 1], pos[0, 2, 0] - pos[0, 1, 0]
        )
        assert 0.15 < abs(np.angle(np.exp(1j * heading))) < 0.55  # the hips twist by 0.2-0.5 rad


@pytest.mark.parametrize(
    "kind, seed",
    [("squat_pickup", 0), ("squat_pickup", 1), ("squat_pickup", 2), ("squat_pickup", 3), ("lift_box", 7)],
)
def test_crouches_keep_the_centre_of_mass_over_the_feet(kind, seed):
    """A body whose centre of mass passes the toes can only crouch by leaning on the box (in simulation too).
    squat_pickup seed 3 balances only in variant 3; lift_box seed 7's crouch put it 2.4 cm past the toes."""
    skel, surf = Skeleton.mean_shape(), default_surface()
    seq = seq_of(kind, seed)
    pos, rot = skel.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    com = centre_of_mass(skel, pos, rot)[:, :2]
    pts, _ = posed(kind, seed)
    feet = pts[:, np.isin(surf.joint, FEET[0] + FEET[1])]
    ankles = pos[0, 7:9, :2].mean(axis=0)  # neither kind steps
    forward = (pos[0, 10:12, :2] - pos[0, 7:9, :2]).mean(axis=0)  # ankle -> toe
    forward /= np.linalg.norm(forward)
    soles = feet[0][feet[0][:, 2] < 0.02]  # the support: foot points on the floor
    along = (soles[:, :2] - ankles) @ forward
    com_along = (com - ankles) @ forward
    squatting = pos[:, 0, 2] < 0.75
    assert squatting.sum() > 20
    assert along.min() + 0.02 < com_along[squatting].min() and com_along[squatting].max() < along.max() - 0.02


def test_turn_hold_turns_body_and_box_by_the_same_angle():
    for seed in seeds_of("turn_hold"):
        seq = seq_of("turn_hold", seed)
        pos = _joints(seq)
        hips = pos[:, 2, :2] - pos[:, 1, :2]
        body_turn = np.angle(np.exp(1j * (np.arctan2(hips[-1, 1], hips[-1, 0]) - np.arctan2(hips[0, 1], hips[0, 0]))))
        r0, r1 = seq.obj.rot[0], seq.obj.rot[-1]
        box_turn = np.arctan2((r0.T @ r1)[1, 0], (r0.T @ r1)[0, 0])
        total = seq.meta["turn_rad"]
        assert np.pi / 3 - 1e-6 <= abs(total) <= np.pi + 1e-6
        wrapped = np.angle(np.exp(1j * total))
        assert abs(np.angle(np.exp(1j * (body_turn - wrapped)))) < 0.05
        assert abs(np.angle(np.exp(1j * (box_turn - wrapped)))) < 1e-6
        assert mask_of(seq.meta["hold_segments"], seq.num_frames).all()
        centre = pos[:, 0, :2]
        assert np.linalg.norm(centre - centre[0], axis=-1).max() < 0.05  # on the spot


def test_sit_chair_sits_on_the_seat_with_the_backrest_behind():
    for seed in seeds_of("sit_chair"):
        seq = seq_of("sit_chair", seed)
        _, sdf = posed("sit_chair", seed)
        pos = _joints(seq)
        seated = int(np.argmin(pos[:, 0, 2]))
        assert pos[seated, 0, 2] < 0.75 and sdf[seated].min() < 0.01  # down on the seat
        assert sdf[0].min() > 0.005 and sdf[-1].min() > 0.005  # standing clear of it (calves near the seat)
        forward = np.cross(pos[0, 1] - pos[0, 2], [0.0, 0.0, 1.0])[:2]  # left hip minus right hip, x up
        forward /= np.linalg.norm(forward)
        back_dir = (seq.obj.rot[0] @ np.array([0.0, -1.0, 0.0]))[:2]  # the template's backrest side
        assert back_dir @ forward < -0.8


def test_overhead_lift_raises_the_ball_above_the_head():
    for seed in seeds_of("overhead_lift"):
        seq = seq_of("overhead_lift", seed)
        pos = _joints(seq)
        lowest = seq.obj.vertices()[..., 2].min(axis=1)
        assert lowest.max() > pos[0, 15, 2] + 0.1  # the ball's bottom 10 cm above the head joint
        assert seq.obj.trans_m[0, 2] < pos[0, 16, 2]  # starts below the shoulders
        assert mask_of(seq.meta["hold_segments"], seq.num_frames).all()


def test_kick_ball_touches_at_the_kick_then_rolls_without_slipping():
    surf = default_surface()
    for seed in seeds_of("kick_ball"):
        seq = seq_of("kick_ball", seed)
        k, foot = seq.meta["kick_frame"], seq.meta["kick_foot"]
        pts, sdf = posed("kick_ball", seed)
        kicking = np.isin(surf.joint, FEET[foot])
        assert sdf[k, kicking].min() < 0.01 and pts[k, kicking, 2].min() > 0.005  # the swinging foot touches
        trans = seq.obj.trans_m
        assert np.abs(trans[: k + 1] - trans[0]).max() < 1e-9  # still until the kick
        travel = np.linalg.norm(trans[-1, :2] - trans[0, :2])
        assert travel > 0.5 and abs(travel - seq.meta["roll_distance_m"]) < 1e-6
        r = seq.obj.scale * template(seq.obj.name).parts[0].half[0]
        spin = np.arccos(np.clip((np.trace(seq.obj.rot[0].T @ seq.obj.rot[k + 3]) - 1) / 2, -1, 1))
        assert spin == pytest.approx(np.linalg.norm(trans[k + 3] - trans[0]) / r, abs=1e-3)  # rolling
        stance = pts[:, np.isin(surf.joint, FEET[1 - foot]), 2].min(axis=1)
        assert stance.max() < 0.002  # the other foot stays planted


def test_drag_long_pulls_the_lying_object_backwards_while_crouched():
    for seed in seeds_of("drag_long"):
        seq = seq_of("drag_long", seed)
        pos = _joints(seq)
        hold = mask_of(seq.meta["hold_segments"], seq.num_frames)
        facing = seq.obj.trans_m[0, :2] - pos[0, 0, :2]
        facing /= np.linalg.norm(facing)
        moved = (seq.obj.trans_m[-1, :2] - seq.obj.trans_m[0, :2]) @ facing
        assert moved == pytest.approx(-seq.meta["drag_distance_m"], abs=0.01) and 0.8 <= -moved <= 1.4
        assert pos[hold, 0, 2].max() < 0.8  # crouched while dragging
        ext = seq.obj.vertices()[0]
        assert np.ptp(ext[:, 2]) < 0.3  # lying on its side: low
        assert np.abs(seq.obj.vertices()[..., 2].min(axis=1)).max() < 0.005  # slides on the floor


def test_one_hand_carry_holds_with_one_hand_and_lifts_the_object():
    surf = default_surface()
    for seed in seeds_of("one_hand_carry"):
        seq = seq_of("one_hand_carry", seed)
        (side,) = seq.meta["hold_hands"]
        _, sdf = posed("one_hand_carry", seed)
        hold = mask_of(seq.meta["hold_segments"], seq.num_frames)
        other = np.isin(surf.joint, (LEFT_HAND, RIGHT_HAND)[1 - side])
        assert sdf[hold][:, other].min() > 0.05  # the other hand stays off the object
        assert seq.obj.vertices()[hold][..., 2].min(axis=1).max() > 0.1  # carried off the floor
        walked = np.linalg.norm(seq.human.trans_m[-1, :2] - seq.human.trans_m[0, :2])
        assert walked == pytest.approx(seq.meta["walk_distance_m"], abs=0.05)


@pytest.mark.parametrize("kind", NEW_KINDS)
def test_each_kind_varies_timing_placement_and_size_with_the_seed(kind):
    seqs = [seq_of(kind, s) for s in (0, 1, 2)]
    scales = [s.obj.scale for s in seqs]
    assert len(set(scales)) == 3 and all(0.9 <= x <= 1.1 for x in scales)
    assert len({s.num_frames for s in seqs}) >= 2  # timing
    starts = np.array([s.human.trans_m[0, :2] for s in seqs])
    assert np.linalg.norm(starts[1:] - starts[0], axis=1).min() > 0.01  # placement
    again = generate(kind, 0)
    assert np.array_equal(again.human.pose_aa, seqs[0].human.pose_aa) and again.meta == seqs[0].meta


@pytest.mark.parametrize("kind, fmt", [(k, ("repho", "vistracker", "behave")[i % 3]) for i, k in enumerate(NEW_KINDS)])
def test_noisy_files_load_through_the_normal_loaders(kind, fmt, tmp_path):
    from repho_ros.formats import load_any

    assert main(["synth", "--kind", kind, "--seed", "1", "--out", str(tmp_path), "--format", fmt]) == 0
    path = (
        tmp_path / "noisy.npz"
        if fmt == "repho"
        else next((tmp_path / "noisy").rglob("*.pkl" if fmt == "vistracker" else "smpl_fit_all.npz"))
    )
    noisy = load_any(path if fmt != "behave" else path.parent)
    gt = seq_of(kind, 1)
    assert noisy.obj.name == gt.obj.name and noisy.num_frames == gt.num_frames
    assert 0.75 * gt.num_frames <= noisy.valid.sum() <= gt.num_frames
    assert np.isfinite(noisy.human.pose_aa).all() and np.isfinite(noisy.obj.trans_m[noisy.valid]).all()
