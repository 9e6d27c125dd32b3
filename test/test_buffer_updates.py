"""Kinematic updates without drift: start slots keep the original, targets change only by segments closer to
the input than the current target (so never the input itself).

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
        min_update_score=0.5,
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


def _failing_everywhere(buf):
    """A hard clip: from every frame a forward and a backward rollout fail 3 steps later (a state at frame t + 1
    of the forward one survived 2 / (38 - t) of its horizon)."""
    for s in range(T - 3):
        buf.report([_rollout("forward", s, 3, terminated=True), _rollout("backward", s + 3, 3, terminated=True)])


def _bad_target(buf, first=10, last=T - 1, offset_m=0.15, fidelity=0.5, blend_frames=2):
    """A target away from the input, as a buffer state may hold one: the original frames first..last shifted by
    ``offset_m`` (pelvis x and object z), fidelity to the input ``fidelity`` (by hand), spliced directly
    (``TrackingTargets.splice``, ramped in over ``blend_frames`` at each inner end)."""
    frames = np.arange(first, last + 1)
    q = _original()[frames]
    q[:, 0] += offset_m
    q[:, 11] += offset_m
    buf.targets.splice(frames, q, np.zeros((len(frames), NV)), np.full(len(frames), fidelity), blend_frames)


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


def test_the_input_is_never_replaced_however_low_the_survival():
    """On a clip where every rollout fails 3 steps after its start, completed rollouts at 1 cm from the input
    (fidelity 0.99) change no target: the input's fidelity is 1 and 0.99 < 1 + 0.05. (Scored by fidelity x
    survival, the survival there being 0.03-0.35, the first one replaced all 40 frames.) They still fill
    start slots."""
    buf = _buffer()
    _failing_everywhere(buf)
    for start in (0, 10, 20):
        buf.report([_rollout("forward", start, T - 1 - start, offset_m=0.01, fidelity=0.99)])
        buf.report([_rollout("backward", T - 1 - start, T - 1 - start, offset_m=0.01, fidelity=0.99)])
    assert buf.target_version == 0 and buf.target_overlay() is None and (buf.targets.fidelity == 1).all()
    assert buf.slots.filled().all()


def test_a_target_away_from_the_input_is_moved_back_by_a_closer_segment():
    """The target of frames 10-39 lies 15 cm from the input (fidelity 0.5; ramped in at frames 10, 11 with
    weights 1/3, 2/3, so 5 and 10 cm there). A completed rollout 6 cm from the input (fidelity 0.9) gains at
    every frame (frame 10: 0.9 - (2/3 + 0.5/3) - 0.05 = 0.017) and is spliced with ramp 1/3, 2/3 at frame
    10's side: the target becomes lerp(old, segment, ramp), 6 cm from the input from frame 12 on."""
    buf = _buffer()
    _bad_target(buf)
    assert buf.target_version == 1
    assert _target(buf)[10:13, 0] - _original()[10:13, 0] == pytest.approx([0.05, 0.10, 0.15])
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 2 and (buf.targets.weight[12:] == 1).all()
    assert buf.targets.weight[10:12] == pytest.approx([1 - (2 / 3) ** 2, 1 - (1 / 3) ** 2])  # 1 - (1 - u)(1 - w)
    dx = _target(buf)[:, 0] - _original()[:, 0]
    assert dx[:10] == pytest.approx(0.0) and dx[12:] == pytest.approx(0.06)
    assert dx[10:12] == pytest.approx([0.05 + (0.06 - 0.05) / 3, 0.10 + 2 * (0.06 - 0.10) / 3])
    assert _target(buf)[12:, 11] == pytest.approx(0.56)  # the object 6 cm above the input too
    assert buf.targets.fidelity[12:] == pytest.approx(0.9)
    assert buf.targets.fidelity[10] == pytest.approx((2 / 3) * (2 / 3 + 0.5 / 3) + 0.9 / 3)


def test_target_cannot_walk_away_from_the_input():
    """After the segment at fidelity 0.9 replaced the bad target, rollouts that drift a little further from the
    input (0.89) and one better only by less than the margin (0.94 < 0.9 + 0.05) change nothing; 0.96 does."""
    buf = _buffer()
    _bad_target(buf)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    version, target = buf.target_version, _target(buf)
    for step in range(1, 30):
        buf.report([_rollout("forward", 10, 29, offset_m=0.06 + 0.01 * step, fidelity=0.89)])
    assert buf.target_version == version and np.array_equal(_target(buf), target)
    buf.report([_rollout("forward", 10, 29, offset_m=0.05, fidelity=0.94)])
    assert buf.target_version == version
    buf.report([_rollout("forward", 10, 29, offset_m=0.05, fidelity=0.96)])
    assert buf.target_version == version + 1


def test_input_frames_between_two_bad_stretches_stay_the_input():
    """Bad targets (fidelity 0.5, no ramps) at frames 10-19 and 25-39, the input at 20-24. A completed rollout
    over 10-39 at fidelity 0.9 gains 0.35 per bad frame and loses 0.15 per input frame: only frames that gain
    form a segment, so it is the larger bad stretch, 25-39 (15 x 0.35 = 5.25 against 10 x 0.35 = 3.5), and
    frames 20-24 stay the input exactly (the largest-sum run over all frames would have been 10-39)."""
    buf = _buffer()
    _bad_target(buf, 10, 19, blend_frames=0)
    _bad_target(buf, 25, 39, blend_frames=0)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 3
    dx = _target(buf)[:, 0] - _original()[:, 0]
    assert np.array_equal(_target(buf)[20:25], _original()[20:25]) and (buf.targets.weight[20:25] == 0).all()
    assert dx[10:20] == pytest.approx(0.15) and dx[27:] == pytest.approx(0.06)


def test_a_splice_is_blended_in_continuously():
    """A segment 6 cm from the input spliced over frames 10-39 with 2 ramp frames: weights 1/3, 2/3, then 1."""
    buf = _buffer()
    orig = _original()
    _bad_target(buf, offset_m=0.06, fidelity=0.9)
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
    assert buf.targets.fidelity[10:13] == pytest.approx([1 - 0.1 / 3, 1 - 0.2 / 3, 0.9])  # blended like the weights


def test_terminated_cut_short_or_short_segments_are_never_targets():
    buf = _buffer(min_segment_frames=5, max_episode_steps=3)
    _bad_target(buf)
    target = _target(buf)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.99, terminated=True)])
    buf.report([_rollout("forward", 10, 3, offset_m=0.06, fidelity=0.99)])  # a time-out, but 4 frames < 5
    buf.cfg.max_episode_steps = 300
    buf.report([_rollout("forward", 10, 20, offset_m=0.06, fidelity=0.99)])  # cut short at frame 30 (no time-out)
    assert buf.target_version == 1 and np.array_equal(_target(buf), target)


def test_a_backward_segment_becomes_a_forward_target():
    """The target of every frame 15 cm from the input (fidelity 0.5); a backward rollout 4 cm from it visits
    frames 30, 29, ..., 0 and is spliced in forward time, ramped out at frame 30's side (ramp 2/3, 1/3)."""
    buf = _buffer()
    _bad_target(buf, first=0)
    rec = _rollout("backward", 30, 30, offset_m=0.04, fidelity=0.9)
    buf.report([rec])
    assert buf.target_version == 2
    dx = _target(buf)[:, 0] - _original()[:, 0]
    assert dx[:29] == pytest.approx(0.04)  # forward time, frame by frame
    assert dx[29:32] == pytest.approx([0.15 - 2 * 0.11 / 3, 0.15 - 0.11 / 3, 0.15])


def test_overlapping_splices_compose_exactly():
    """A second segment over a blended edge of the first: target = lerp(old target, segment, ramp)."""
    buf = _buffer()
    _bad_target(buf, 10, 39, offset_m=1.0)  # +1 m from frame 10, ramp 1/3, 2/3
    _bad_target(buf, 5, 11, offset_m=2.0)  # frames 5..11, ramps at both ends
    dx = _target(buf)[:, 0] - _original()[:, 0]
    u = ramp_weights(5, 11, T, 2)
    assert u == pytest.approx([1 / 3, 2 / 3, 1, 1, 1, 2 / 3, 1 / 3])
    old = np.array([0, 0, 0, 0, 0, 1 / 3, 2 / 3])  # the first segment's share at frames 5..11
    assert dx[5:12] == pytest.approx(old + u * (2.0 - old))
    assert dx[12] == pytest.approx(1.0) and dx[4] == pytest.approx(0.0)


def test_a_window_keeps_segments_near_the_evaluations_failure_frame():
    """Every target 15 cm from the input; window 5 around a failure at frame 25: of the completed rollout over
    frames 10-39 only frames 20-30 are spliced (ramped in over 20, 21 and 29, 30). Before any evaluation, and
    once one reaches the end, no segment changes anything."""
    buf = _buffer(target_window_frames=5)
    _bad_target(buf, first=0, offset_m=0.15, fidelity=0.5)  # version 1
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 1  # no failure frame known yet
    buf.set_focus_frame(25)
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 2
    dx = _target(buf)[:, 0] - _original()[:, 0]
    assert dx[22:29] == pytest.approx(0.06) and dx[:20] == pytest.approx(0.15) and dx[31:] == pytest.approx(0.15)
    state = buf.state_dict()
    assert int(state["targets/focus_frame"]) == 25
    again = _buffer(target_window_frames=5)
    again.load_state_dict(state)
    assert again.targets.focus_frame == 25
    buf.set_focus_frame(None)  # the evaluation reached the clip's end
    buf.report([_rollout("forward", 0, 39, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 2


def test_best_run_is_the_largest_sum_run():
    assert best_run(np.array([-1.0, 2, -0.5, 3, -10, 4])) == (1, 3, 4.5)
    assert best_run(np.array([-1.0, -2])) == (0, 0, -1.0)


def test_quaternions_blend_in_the_same_hemisphere_and_stay_unit():
    a, b = _original()[:1].copy(), _original()[:1].copy()
    b[0, 3:7] = [-np.cos(0.1), 0, 0, -np.sin(0.1)]  # 0.2 rad about z, written with the opposite sign
    mid = blend_qpos(a, b, 0.5)[0, 3:7]
    assert np.linalg.norm(mid) == pytest.approx(1.0)
    assert 2 * np.arccos(abs(mid[0])) == pytest.approx(0.1, abs=1e-3)  # half way, not the long way round
