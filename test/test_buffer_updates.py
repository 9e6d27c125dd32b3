"""Kinematic updates without drift: start slots keep the original, targets change only by better segments.

States use the HOI layout with two hinges: qpos (16,) = pelvis xyz, pelvis quat, 2 hinges, object xyz,
object quat; qvel (14,). Fidelities are given by hand (the refiner computes them from the states).
"""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.buffer.adaptive import AdaptiveBuffer, BufferConfig
from repho_ros.buffer.blend import blend_qpos, ramp_weights
from repho_ros.buffer.records import RolloutRecord
from repho_ros.buffer.targets import best_run

T, NQ, NV = 40, 16, 14


def _original() -> np.ndarray:
    """(T, 16): the pelvis moves +1 cm per frame in x, the object sits at z = 0.5; identity quaternions."""
    q = np.zeros((T, NQ))
    q[:, 0] = 0.01 * np.arange(T)
    q[:, 3] = q[:, 12] = 1.0
    q[:, 11] = 0.5
    return q


def _rollout(direction, start, steps, offset_m=0.0, fidelity=0.9, terminated=False) -> RolloutRecord:
    """A rollout whose states are the original frames shifted by ``offset_m`` (pelvis x and object z)."""
    sign = 1 if direction == "forward" else -1
    frames = start + sign * np.arange(steps + 1)
    qpos = _original()[frames]
    qpos[:, 0] += offset_m
    qpos[:, 11] += offset_m
    return RolloutRecord(
        direction,
        start,
        frames,
        qpos,
        np.zeros((steps + 1, NV)),
        np.ones(steps + 1),
        terminated,
        np.full(steps + 1, fidelity),
    )


def _buffer(**kw) -> AdaptiveBuffer:
    cfg = dict(
        skip_first_steps=0,
        skip_last_steps=0,
        min_rollout_steps=1,
        score_decay=0.0,
        min_segment_frames=3,
        blend_frames=2,
        target_margin=0.05,
        survival_ema=0.2,
        min_update_score=0.5,
        target_warmup_reports=0,
    )
    cfg.update(kw)
    return AdaptiveBuffer(T, BufferConfig(**cfg))


def _target(buf) -> np.ndarray:
    """The tracked target (T, 16) the refiner builds: blend(original, overlay, weight)."""
    over = buf.target_overlay()
    if over is None:
        return _original()
    w, q, _ = over
    return blend_qpos(_original(), q, w)


def _hard_clip(buf, survival=0.3):
    """Rollouts of both directions through every frame survived only 30 % of their horizon (a hard input)."""
    for d in ("forward", "backward"):
        buf.targets.observe(np.arange(T), np.full(T, survival), 1.0, d)


def test_slot_0_is_always_the_original_and_is_drawn_by_score():
    buf = _buffer(kinematic_updates="init", start_slots=3)
    buf.report([_rollout("forward", 0, 39, fidelity=0.9)] * 3 + [_rollout("forward", 0, 39, fidelity=0.6)])
    assert buf.slots.score[20].tolist() == pytest.approx([1.0, 0.9, 0.9])  # the 0.6 ones lost to two 0.9s
    for _ in range(100):  # decaying, reporting: slot 0 stays the original with score 1
        buf.report([_rollout("forward", 0, 39, fidelity=0.95)])
    assert (buf.slots.score[:, 0] == 1.0).all()
    buf.slots.score[20] = [1.0, 0.9, 0.6]
    simulated, q, _ = buf.start_states(np.full(20000, 20), np.random.default_rng(0))
    assert (~simulated).mean() == pytest.approx(1 / 2.5, abs=0.01)  # p(slot 0) = 1 / (1 + 0.9 + 0.6)
    assert (q[~simulated] == 0).all()  # the caller starts those from its original input frame
    assert buf.target_overlay() is None  # init: start states only, the targets never change


def test_target_cannot_walk_away_from_the_input():
    buf = _buffer()
    _hard_clip(buf)
    assert buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)]) > 0  # 0.9 > 0.3 + 0.05
    version, target = buf.target_version, _target(buf)
    # rollouts tracking the new target, each a little further from the input (fidelity 0.89 < 0.9): nothing
    for step in range(1, 30):
        buf.report([_rollout("forward", 10, 29, offset_m=0.06 + 0.01 * step, fidelity=0.89)])
    assert buf.target_version == version and np.array_equal(_target(buf), target)
    # the same holds for a segment better only by less than the margin
    buf.report([_rollout("forward", 10, 29, offset_m=0.05, fidelity=0.94)])
    assert buf.target_version == version


def test_a_better_segment_is_accepted_and_blended_continuously():
    buf = _buffer()
    _hard_clip(buf)
    orig = _original()
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert np.nonzero(buf.targets.weight)[0].tolist() == list(range(10, 40)) and buf.target_version == 1
    target = _target(buf)
    w = buf.targets.weight
    assert w[:10].tolist() == [0.0] * 10 and w[10:12] == pytest.approx([1 / 3, 2 / 3]) and (w[12:] == 1).all()
    assert np.array_equal(target[:10], orig[:10])  # untouched before the segment
    assert target[10:13, 0] == pytest.approx([0.12, 0.15, 0.18])  # 0.06 m reached in steps of 0.02 m
    assert target[12:, 0] == pytest.approx(orig[12:, 0] + 0.06) and target[12:, 11] == pytest.approx(0.56)
    # continuity: no frame-to-frame jump of the pelvis or the object beyond the input's own step + 0.06 / 3
    assert np.abs(np.diff(target[:, 0])).max() == pytest.approx(0.03)
    assert np.abs(np.diff(target[:, 11])).max() == pytest.approx(0.02)
    assert buf.targets.scores("forward")[20] == pytest.approx(0.9)  # fidelity 0.9, survived (1)


def test_terminated_cut_short_or_short_segments_are_never_targets():
    buf = _buffer(min_segment_frames=5, max_episode_steps=3)
    _hard_clip(buf)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.99, terminated=True)])
    buf.report([_rollout("forward", 10, 3, offset_m=0.06, fidelity=0.99)])  # a time-out, but 4 frames < 5
    buf.cfg.max_episode_steps = 300
    buf.report([_rollout("forward", 10, 20, offset_m=0.06, fidelity=0.99)])  # cut short at frame 30 (no time-out)
    assert buf.target_version == 0 and buf.target_overlay() is None


def test_a_backward_segment_becomes_a_forward_target():
    buf = _buffer()
    _hard_clip(buf)
    rec = _rollout("backward", 30, 30, offset_m=0.04, fidelity=0.9)  # visits frames 30, 29, ..., 0
    buf.report([rec])
    assert np.nonzero(buf.targets.weight)[0].tolist() == list(range(0, 31))
    target = _target(buf)
    assert target[:29, 0] == pytest.approx(_original()[:29, 0] + 0.04)  # forward time, frame by frame
    assert buf.targets.weight[29:32] == pytest.approx([2 / 3, 1 / 3, 0.0])  # blended in at frame 30's side


def test_overlapping_segments_compose_exactly():
    """A second segment over a blended edge of the first: target = lerp(old target, segment, ramp)."""
    buf = _buffer(max_episode_steps=6)  # a 6-step episode is a time-out: it completed
    _hard_clip(buf)
    buf.report([_rollout("forward", 10, 29, offset_m=1.0, fidelity=0.9)])  # +1 m from frame 10, ramp 1/3, 2/3
    buf.report([_rollout("forward", 5, 6, offset_m=2.0, fidelity=0.95)])  # frames 5..11, ramps at both ends
    dx = _target(buf)[:, 0] - _original()[:, 0]
    u = ramp_weights(5, 11, T, 2)
    assert u == pytest.approx([1 / 3, 2 / 3, 1, 1, 1, 2 / 3, 1 / 3])
    old = np.array([0, 0, 0, 0, 0, 1 / 3, 2 / 3])  # the first segment's share at frames 5..11
    assert dx[5:12] == pytest.approx(old + u * (2.0 - old))
    assert dx[12] == pytest.approx(1.0) and dx[4] == pytest.approx(0.0)


def test_survival_is_compared_per_direction():
    """Backward rollouts fail everywhere, forward ones survive: a forward segment replaces nothing, a
    completed backward one does."""
    buf = _buffer()
    buf.targets.observe(np.arange(T), np.full(T, 1.0), 1.0, "forward")
    buf.targets.observe(np.arange(T), np.full(T, 0.3), 1.0, "backward")
    buf.report([_rollout("forward", 10, 29, offset_m=0.02, fidelity=0.9)])
    assert buf.target_version == 0  # 0.9 < 1.0 x 1.0 (forward survival)
    buf.report([_rollout("backward", 39, 39, offset_m=0.02, fidelity=0.9)])
    assert buf.target_version == 1 and (buf.targets.weight > 0).all()  # 0.9 > 1.0 x 0.3 + 0.05


def test_the_forward_judge_keeps_frames_the_forward_policy_passes():
    """The same two directions judged by the forward survival: the backward segment replaces nothing."""
    buf = _buffer(target_survival_judge="forward")
    buf.targets.observe(np.arange(T), np.full(T, 1.0), 1.0, "forward")
    buf.targets.observe(np.arange(T), np.full(T, 0.3), 1.0, "backward")
    buf.report([_rollout("backward", 39, 39, offset_m=0.02, fidelity=0.9)])
    assert buf.target_version == 0  # 0.9 < 1.0 x 1.0 (forward survival) + 0.05
    buf.targets.observe(np.arange(T), np.full(T, 0.3), 1.0, "forward")
    buf.report([_rollout("backward", 39, 39, offset_m=0.02, fidelity=0.9)])
    assert buf.target_version == 1  # 0.9 > 1.0 x 0.3 + 0.05


def test_a_survival_horizon_charges_only_the_frames_before_a_failure():
    """A forward rollout from frame 0 fails after 30 steps (frame 30). Over the clip's end every visited
    frame t scores (30 - t) / (39 - t); over a 10-step horizon frames 0..20 survived it fully, and frame t
    in 21..30 scores (30 - t) / 10."""
    fail = _rollout("forward", 0, 30, terminated=True)
    whole = _buffer(survival_ema=1.0)
    whole.report([fail])
    assert whole.targets.survival[0, [0, 20, 25]] == pytest.approx([30 / 39, 10 / 19, 5 / 14])
    local = _buffer(survival_ema=1.0, target_survival_horizon_steps=10)
    local.report([fail])
    assert local.targets.survival[0, [0, 20, 25, 30]] == pytest.approx([1.0, 1.0, 0.5, 0.0])


def test_with_a_horizon_the_states_a_failed_rollout_outlived_form_a_segment():
    """A forward rollout from frame 0 fails at frame 35 on a hard clip. Without a horizon nothing of it is a
    segment; with a 10-step horizon frames 0..25 are (they were followed by 10 steps), the collapse is not."""
    rec = _rollout("forward", 0, 35, offset_m=0.02, fidelity=0.9, terminated=True)
    whole = _buffer()
    _hard_clip(whole)
    whole.report([rec])
    assert whole.target_version == 0
    local = _buffer(target_survival_horizon_steps=10)
    _hard_clip(local)
    local.report([rec])
    assert local.target_version == 1
    assert np.nonzero(local.targets.weight)[0].tolist() == list(range(0, 26))
    assert local.targets.weight[23:27] == pytest.approx([1.0, 2 / 3, 1 / 3, 0.0])  # ramped out inside it


def test_a_fidelity_floor_bounds_the_targets():
    """On a clip whose rollouts survived 30 % (0.44 once this completed rollout is folded in with EMA 0.2), a
    segment of fidelity 0.6 beats the input (0.6 > 0.44 + 0.05) unless the floor is 0.7."""
    for floor, accepted in ((0.0, 1), (0.7, 0)):
        buf = _buffer(min_target_fidelity=floor)
        _hard_clip(buf)
        buf.report([_rollout("forward", 10, 29, offset_m=0.1, fidelity=0.6)])
        assert buf.target_version == accepted


def test_a_window_keeps_segments_near_the_evaluations_failure_frame():
    """Window 5 around a failure at frame 25: of the completed rollout over frames 10-39 only frames 20-30 are
    spliced. Before any evaluation, and once one reaches the end, no segment changes anything."""
    buf = _buffer(target_window_frames=5)
    _hard_clip(buf)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 0  # no failure frame known yet
    buf.set_focus_frame(25)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert np.nonzero(buf.targets.weight)[0].tolist() == list(range(20, 31)) and buf.target_version == 1
    state = buf.state_dict()
    assert int(state["targets/focus_frame"]) == 25
    again = _buffer(target_window_frames=5)
    again.load_state_dict(state)
    assert again.targets.focus_frame == 25
    buf.set_focus_frame(None)  # the evaluation reached the clip's end
    _hard_clip(buf)
    buf.report([_rollout("forward", 0, 39, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 1


def test_an_easy_input_keeps_its_frames():
    """Where rollouts survive the original (survival 1), no simulated segment (fidelity < 1) replaces it."""
    buf = _buffer()
    for _ in range(5):
        buf.report([_rollout("forward", 0, 39, offset_m=0.01, fidelity=0.97)])
    assert buf.target_version == 0 and buf.coverage() == 0
    assert buf.slots.filled().all()  # ... while the states still serve as start slots


def test_no_target_changes_during_the_warm_up():
    buf = _buffer(target_warmup_reports=3)
    _hard_clip(buf)
    for _ in range(3):
        buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 0  # reports 0, 1, 2: still warming up
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 1


def test_best_run_is_the_largest_sum_run():
    assert best_run(np.array([-1.0, 2, -0.5, 3, -10, 4])) == (1, 3, 4.5)
    assert best_run(np.array([-1.0, -2])) == (0, 0, -1.0)


def test_quaternions_blend_in_the_same_hemisphere_and_stay_unit():
    a, b = _original()[:1].copy(), _original()[:1].copy()
    b[0, 3:7] = [-np.cos(0.1), 0, 0, -np.sin(0.1)]  # 0.2 rad about z, written with the opposite sign
    mid = blend_qpos(a, b, 0.5)[0, 3:7]
    assert np.linalg.norm(mid) == pytest.approx(1.0)
    assert 2 * np.arccos(abs(mid[0])) == pytest.approx(0.1, abs=1e-3)  # half way, not the long way round
