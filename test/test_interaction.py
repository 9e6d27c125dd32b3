"""A success keeps the interaction: the object_kept rule, IntKeep, and the snapshot choice under them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from repho_ros.metrics import MetricsConfig, evaluate
from repho_ros.metrics.interaction import interaction_frames, kept_frames
from repho_ros.sim import EnvConfig, Reference, SimConfig, TrackingEnv, build_model_for, termination
from repho_ros.sim.config import TerminationConfig
from repho_ros.train.output import evaluation
from test.fixtures import standing_box_sequence

FPS = 30.0


def test_held_up_frames_leave_out_the_margins_and_short_spells():
    cfg = TerminationConfig()  # lift_clearance_m 0.1, lift_margin_s 0.2 -> 6 frames at 30 fps
    clearance = np.r_[np.zeros(10), np.full(20, 0.2), np.zeros(10), np.full(12, 0.2), np.zeros(5)]
    held = termination.held_up_frames(clearance, FPS, cfg)
    # the 20-frame spell 10..29 holds 16..23; the 12-frame spell 40..51 is not longer than 2 x 6 frames
    assert np.flatnonzero(held).tolist() == list(range(16, 24))
    # exactly at the clearance is not held up
    assert not termination.held_up_frames(np.full(30, 0.1), FPS, cfg).any()


def test_follow_tolerance_grows_with_the_reference_jitter():
    cfg = TerminationConfig()  # object_follow_m 0.25
    held = np.ones(90, bool)
    still = np.tile([0.0, 0.0, 0.5], (90, 1))
    assert termination.follow_tolerance_m(still, held, FPS, cfg) == pytest.approx(0.25)
    # a 3 cm random jitter widens it by 3 robust standard deviations of its residual (a few cm)
    jitter = still + np.random.default_rng(0).normal(0.0, 0.03, (90, 3))
    tol = termination.follow_tolerance_m(jitter, held, FPS, cfg)
    assert 0.27 < tol < 0.40
    assert termination.follow_tolerance_m(jitter, np.zeros(90, bool), FPS, cfg) == pytest.approx(0.25)


def test_object_not_kept_by_hand():
    held = np.array([True, True, True, False])
    on_floor = np.array([0.0, 1.0, 0.0, 1.0])
    ref = np.zeros((4, 3))
    pos = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.9, 0.0]])
    # held and 10 cm off: kept; on the floor: not; 30 cm off: not; not held up: never judged
    assert termination.object_not_kept(held, on_floor, pos, ref, 0.25).tolist() == [False, True, True, False]


def floating_box(num_frames: int = 45, height_m: float = 0.5):
    """A box the reference holds 0.5 m above the floor in front of a standing person, nobody touching it."""
    seq = standing_box_sequence(num_frames)
    seq.obj.trans_m[:, 2] += height_m
    hoi = build_model_for(seq, SimConfig(preset="body"))
    return seq, hoi, Reference.from_sequence(seq, hoi)


def only_object_kept(on: bool = True) -> EnvConfig:
    off = {r: False for r in termination.STEP_RULES}
    return EnvConfig(num_threads=1, termination=dataclasses.replace(TerminationConfig(**off), object_kept=on))


@pytest.fixture(scope="module")
def floating():
    return floating_box()


def zero_policy(env):
    return lambda obs: torch.zeros(1, env.num_actions)


def test_a_dropped_object_ends_the_rollout_where_it_has_fallen_25_cm(floating):
    seq, hoi, ref = floating
    env = TrackingEnv(hoi, ref, only_object_kept(True), num_envs=1, seed=0)
    # the reference holds the box up (centre 0.65 m, lowest point 0.5 m) on frames 6..38
    assert np.flatnonzero(env.held_up).tolist() == list(range(6, 39))
    assert env.follow_tol_m == pytest.approx(0.25)
    _, frames, terminated = env.evaluate_rollout(zero_policy(env))
    # free fall: 0.25 m after sqrt(2 * 0.25 / 9.81) = 0.226 s = 6.8 frames, so the 7th step breaks the rule
    assert terminated and env.last_eval_failure == ["object_kept"]
    assert frames[-1] == 7
    # the paper's rules alone (here: none) let the same rollout reach the end
    paper = TrackingEnv(hoi, ref, only_object_kept(False), num_envs=1, seed=0)
    _, frames, terminated = paper.evaluate_rollout(zero_policy(paper))
    assert not terminated and frames[-1] == seq.num_frames - 1


def test_the_rule_judges_the_input_reference_not_a_later_target(floating):
    seq, hoi, ref = floating
    env = TrackingEnv(hoi, ref, only_object_kept(True), num_envs=1, seed=0)
    # a tracking target that has the box on the floor (an update taken from a dropping rollout)
    qpos = ref.qpos.copy()
    qpos[:, hoi.obj_qpos.start + 2] -= 0.5
    env.set_reference(Reference.from_qpos(hoi, qpos, None, seq.fps))
    assert np.flatnonzero(env.held_up).tolist() == list(range(6, 39))  # still the input's held-up frames
    _, frames, terminated = env.evaluate_rollout(zero_policy(env))
    assert terminated and "object_kept" in env.last_eval_failure and frames[-1] <= 7


def test_the_snapshot_choice_skips_an_evaluation_that_dropped_the_object(floating):
    from repho_ros.train.snapshot import PolicySnapshot

    seq, hoi, ref = floating
    kept_before = PolicySnapshot(4, 1000, 0.5, 23, {}, ref.qpos, ref.qvel)
    for on, replaces in ((True, False), (False, True)):
        env = TrackingEnv(hoi, ref, only_object_kept(on), num_envs=1, seed=0)
        ev = evaluation(env, zero_policy(env), seq.num_frames, seq.fps)
        # with the rule the drop ends the evaluation at frame 7 (SR-F 0: under 2 s); without it, SR-F 1
        assert ev["SR-F"] == (0.0 if on else 1.0) and ev["failed_by"] == ("object_kept" if on else "")
        assert kept_before.not_better_than(ev) is replaces


def lifted_gt(num_frames: int = 60):
    """GT: the box rests, is lifted by 0.3 m over frames 15..44 and rests again."""
    seq = standing_box_sequence(num_frames)
    lift = np.clip(np.minimum(np.arange(num_frames) - 15, 44 - np.arange(num_frames)) / 5.0, 0.0, 1.0) * 0.3
    seq.obj.trans_m[:, 2] += lift
    return seq


METRICS = MetricsConfig(body_points=500, object_points=500, chamfer_queries=200)


def test_intkeep_by_hand():
    cfg = MetricsConfig()  # lift 0.1 m, speed 0.1 m/s, keep 0.2 m, ground 1 cm
    low_gt = np.array([0.0, 0.3, 0.3, 0.3, 0.0])
    centre_gt = np.array([[0, 0, 0.15], [0, 0, 0.45], [0, 0, 0.45], [0, 0, 0.45], [0, 0, 0.15]], float)
    # frame 0: resting, its speed is not computed (central differences); 1-3 held up; 4: resting again
    assert interaction_frames(low_gt, centre_gt, FPS, cfg).tolist() == [False, True, True, True, False]
    low_pred = np.array([0.0, 0.25, 0.0, 0.3, 0.0])
    centre_pred = centre_gt + np.array([[0, 0, 0], [0.1, 0, -0.05], [0, 0, -0.3], [0.3, 0, 0], [0, 0, 0]])
    # held (10 cm off); on the floor under a lift; 30 cm away; resting like the GT
    assert kept_frames(low_gt, low_pred, centre_gt, centre_pred, cfg).tolist() == [True, True, False, False, True]


def test_intkeep_fails_a_dropped_object_and_passes_a_noisy_held_one():
    gt = lifted_gt()
    dropped = dataclasses.replace(gt, obj=dataclasses.replace(gt.obj, trans_m=standing_box_sequence(60).obj.trans_m))
    noisy_obj = gt.obj.trans_m + np.random.default_rng(0).normal(0.0, 0.03, gt.obj.trans_m.shape)
    noisy_obj[:, 2] = np.maximum(noisy_obj[:, 2], 0.15)  # never below the floor
    noisy = dataclasses.replace(gt, obj=dataclasses.replace(gt.obj, trans_m=noisy_obj))
    res_gt, res_drop, res_noisy = (evaluate(gt, p, METRICS) for p in (gt, dropped, noisy))
    assert res_gt["IntKeep"] == 1.0 and res_noisy["IntKeep"] == 1.0
    # the GT's interaction frames: 11..48 (moving from frame 15, held up above 0.1 m on 17..42); the
    # dropped box keeps only the frames where the GT box is still on its way up or down
    assert res_drop["IntKeep"] < 0.35
    assert res_drop["SR-F"] == 1.0  # a valid mask alone calls it a success
    # a box with no interaction frames has no IntKeep
    assert evaluate(standing_box_sequence(60), standing_box_sequence(60), METRICS)["IntKeep"] is None


def test_intkeep_counts_an_output_object_knocked_away_while_the_gt_rests():
    gt = standing_box_sequence(60)
    moved = gt.obj.trans_m.copy()
    moved[:, 0] += np.clip((np.arange(60) - 20) / 20.0, 0.0, 1.0) * 0.4  # slides 0.4 m over frames 20..40
    pushed = dataclasses.replace(gt, obj=dataclasses.replace(gt.obj, trans_m=moved))
    res = evaluate(gt, pushed, METRICS)
    # 0.6 m/s on frames 20..40 (central differences: 20 and 40 at half speed, 0.3 m/s); within 20 cm of
    # the GT up to frame 30: 11 of 21 frames kept
    assert res["IntKeep"] == pytest.approx(11 / 21)
