"""The long synthetic kinds: several interactions with one object, walks and turns between them (20-60 s), with
the short kinds' invariants and noise; the same seed gives the same clip."""

from functools import cache

import numpy as np
import pytest

from repho_ros.body.skeleton import Skeleton
from repho_ros.cli.main import main
from repho_ros.synth import apply_noise, generate
from repho_ros.synth.invariants import LIMITS, mask_of, measure
from repho_ros.synth.long_kinds import LONG_DESCRIPTIONS, LONG_HELDOUT_SEEDS, LONG_KINDS, generate_long, long_suite


@cache
def clip(kind: str, seed: int):
    return generate(kind, seed)


def test_list_shows_the_long_kinds_after_the_short_ones(capsys):
    assert main(["synth", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(LONG_KINDS) >= 4
    assert [ln.split(": ")[0] for ln in lines[-len(LONG_KINDS) :]] == list(LONG_KINDS)
    assert all(LONG_DESCRIPTIONS[k] in ln for k, ln in zip(LONG_KINDS, lines[-len(LONG_KINDS) :]))
    assert long_suite(1) == [(k, 1200) for k in LONG_KINDS] and LONG_HELDOUT_SEEDS == range(1200, 1300)


def _check(seq):
    t = seq.num_frames
    assert seq.fps == 30.0 and 20.0 <= t / seq.fps <= 60.0 and seq.valid.all()
    assert seq.meta["max_reach_error_m"] < 1e-6
    report = measure(seq)
    for key, limit in LIMITS.items():
        assert report[key] < limit, f"{seq.name}: {key} {report[key]:.4f} >= {limit}"
    runs = seq.meta["pieces"]
    assert runs[0][1] == 0 and runs[-1][2] == t and all(a[2] == b[1] for a, b in zip(runs[:-1], runs[1:]))
    interactions = [r for r in runs if r[0] != "walk"]
    assert len(interactions) >= 2 and len(runs) == 2 * len(interactions) - 1  # a walk between every two
    # The object rests on the floor (supported, not held) at every junction of an interaction and a walk.
    hold = mask_of(seq.meta["hold_segments"], t)
    support = mask_of(seq.meta["support_segments"], t)
    for _, a, _ in runs[1:]:
        assert support[a] and not hold[a]
    # No jump: no body joint (fingers aside: push_box's own wrists turn fast) moves more than 12 cm between two
    # frames (a swinging foot's 3.6 m/s; carry_box's feet reach 10.7 cm); around the junctions, where the person
    # stands or starts a step, no joint at all moves more than 3 cm.
    step = np.linalg.norm(
        np.diff(Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa, seq.human.trans_m)[0], axis=0), axis=-1
    )
    assert step[:, :22].max() < 0.12
    for _, a, _ in runs[1:]:
        assert step[a - 3 : a + 3].max() < 0.03, f"{seq.name}: a jump at frame {a}"
    assert np.linalg.norm(np.diff(seq.obj.trans_m, axis=0), axis=-1).max() < 0.08


def test_push_lift_meets_the_invariants_within_20_to_60_s():
    _check(clip("long_push_lift", 1200))


@pytest.mark.slow
@pytest.mark.parametrize("kind", LONG_KINDS)
def test_every_long_kind_meets_the_invariants(kind):
    _check(clip(kind, 1200))


def test_same_seed_same_clip_and_the_noise_of_the_short_kinds():
    a = generate_long("long_push_lift", 1200, num_pieces=2)
    b = generate_long("long_push_lift", 1200, num_pieces=2)
    assert np.array_equal(a.human.pose_aa, b.human.pose_aa) and np.array_equal(a.obj.trans_m, b.obj.trans_m)
    full = clip("long_push_lift", 1200)
    assert np.array_equal(full.human.pose_aa[: a.num_frames - 1], a.human.pose_aa[:-1])  # the same first pieces
    noisy = apply_noise(full, None, np.random.default_rng(1200))
    assert noisy.num_frames == full.num_frames and 0 < (~noisy.valid).sum() < 0.2 * full.num_frames
    shift = np.linalg.norm(noisy.human.trans_m - full.human.trans_m, axis=1)[noisy.valid]
    assert 0.005 < np.median(shift) < 0.3
