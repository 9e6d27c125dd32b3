"""The adaptive buffer: Traverse RSI, adaptive probabilities, start slots, persistence.

The tracking targets are tested in test_buffer_updates.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.buffer.adaptive import AdaptiveBuffer, BufferConfig
from repho_ros.buffer.records import RolloutRecord, pack_records, unpack_records


def _record(direction, start, steps, terminated=True, reward=1.0, nq=3, nv=2, fidelity=None):
    sign = 1 if direction == "forward" else -1
    frames = start + sign * np.arange(steps + 1)
    return RolloutRecord(
        direction,
        start,
        frames,
        np.tile(frames[:, None], (1, nq)).astype(float) + 0.5,
        np.ones((steps + 1, nv)),
        np.full(steps + 1, reward),
        terminated,
        None if fidelity is None else np.full(steps + 1, fidelity),
    )


def test_traverse_rsi_visits_every_frame_equally_often():
    buf = AdaptiveBuffer(50, BufferConfig(traverse_passes=3))
    rng = np.random.default_rng(0)
    frames = np.concatenate([buf.sample_starts("forward", 7, rng) for _ in range(21)])  # 147 = 3 x 49
    counts = np.bincount(frames, minlength=50)
    assert counts[:49].tolist() == [3] * 49 and counts[49] == 0  # last frame has no step left
    assert not buf.in_traverse("forward")
    back = np.concatenate([buf.sample_starts("backward", 49, rng) for _ in range(3)])
    assert np.bincount(back, minlength=50)[1:].tolist() == [3] * 49 and 0 not in back


def test_adaptive_probabilities_move_toward_long_rollout_frames():
    cfg = BufferConfig(traverse_passes=1, ramp_rollouts=10, floor=0.1, sharpness=1.0, kinematic_updates="off")
    buf = AdaptiveBuffer(11, cfg, directions=("forward",))
    rng = np.random.default_rng(0)
    buf.sample_starts("forward", 9, rng)
    assert buf.in_traverse("forward")
    buf.sample_starts("forward", 1, rng)  # the pass (frames 0..9) is complete
    p0 = buf.probabilities("forward")  # no statistics yet: uniform
    # frame 2 survives to the clip end (ratio 1), every other frame fails after 1 step;
    # these 10 reports complete the ramp (ramp_rollouts=10)
    buf.report([_record("forward", f, 1) for f in range(10) if f != 2] + [_record("forward", 2, 8, terminated=False)])
    p = buf.probabilities("forward")
    assert p0[:10] == pytest.approx(np.full(10, 0.1))
    assert p.sum() == pytest.approx(1.0) and p[10] == 0.0
    # rho: frame 2 -> 1; frame f with 1 step out of (10 - f) possible -> 1/(10-f)
    rho = np.array([1 / (10 - f) for f in range(10)])
    rho[2] = 1.0
    expected = 0.1 / 10 + 0.9 * rho / rho.sum()
    assert p[:10] == pytest.approx(expected)
    assert p[2] == p.max() and p[:10].min() >= 0.1 / 10 - 1e-12


def test_a_reliability_horizon_measures_survival_over_that_many_steps_not_to_the_clip_end():
    """Frame 0 fails after 4 of 99 possible steps, frame 96 survives its 3 steps to the end: without a
    horizon the easy tail frame looks 25 times as reliable; with a 4-step horizon both are reliable."""
    reports = [_record("forward", 0, 4), _record("forward", 96, 3, terminated=False), _record("forward", 50, 2)]
    ratios = {}
    for horizon in (0, 4):
        buf = AdaptiveBuffer(100, BufferConfig(reliability_horizon_steps=horizon), directions=("forward",))
        buf.report(reports)
        ratios[horizon] = buf.rho["forward"][[0, 96, 50]]
    assert ratios[0] == pytest.approx([4 / 99, 1.0, 2 / 49])
    assert ratios[4] == pytest.approx([1.0, 1.0, 0.5])


def test_favouring_failing_frames_weights_one_minus_rho():
    """Horizon 4, sharpness 1, floor 0.1, the ramp complete: frame 0 survives its 4 steps (rho 1),
    frame 1 fails after 1 (rho 1/4), frame 2 after 2 (1/2); the unreported frames 3..9 keep rho 0."""
    cfg = BufferConfig(
        traverse_passes=0, ramp_rollouts=1, floor=0.1, sharpness=1.0, favour="failing", reliability_horizon_steps=4
    )
    buf = AdaptiveBuffer(11, cfg, directions=("forward",))
    buf.report([_record("forward", 0, 6, terminated=False), _record("forward", 1, 1), _record("forward", 2, 2)])
    p = buf.probabilities("forward")
    weight = np.array([0.0, 0.75, 0.5] + [1.0] * 7)  # 1 - rho; sum 8.25
    assert p[:10] == pytest.approx(0.1 / 10 + 0.9 * weight / 8.25)
    assert p[0] == pytest.approx(0.01) and p[1] == pytest.approx(0.01 + 0.9 * 0.75 / 8.25)
    with pytest.raises(ValueError, match="favour"):
        AdaptiveBuffer(11, BufferConfig(favour="easy"))


def test_uniform_sampling_when_adaptive_is_off():
    buf = AdaptiveBuffer(11, BufferConfig(traverse_passes=0, adaptive_sampling=False), ("forward",))
    buf.report([_record("forward", 2, 8, terminated=False)] * 5)
    assert buf.probabilities("forward")[:10] == pytest.approx(np.full(10, 0.1))


def test_slot_replaces_only_with_a_better_score():
    """One simulated slot per frame (start_slots 2): a non-terminated rollout scores its fidelity."""
    cfg = BufferConfig(
        start_slots=2,
        min_update_score=0.5,
        skip_first_steps=0,
        skip_last_steps=0,
        min_rollout_steps=1,
        score_decay=0.0,
        kinematic_updates="init",
    )
    buf = AdaptiveBuffer(40, cfg, ("forward",))
    assert buf.report([_record("forward", 0, 20, terminated=False, fidelity=0.6)]) == 21
    has, qpos, _ = buf.initial_states(np.arange(40))
    assert has[:21].all() and not has[21:].any() and buf.slots.score[5].tolist() == [1.0, 0.6]
    # a worse rollout over the same frames changes nothing
    assert buf.report([_record("forward", 0, 20, terminated=False, fidelity=0.55)]) == 0
    # a better one replaces; its states are marked by a different qpos offset
    rec = _record("forward", 0, 20, terminated=False, fidelity=0.9)
    rec.qpos = rec.qpos + 100
    assert buf.report([rec]) == 21
    assert buf.initial_states(np.array([5]))[1][0, 0] == pytest.approx(105.5)
    # scores under the threshold never update
    assert buf.report([_record("forward", 25, 10, terminated=False, fidelity=0.4)]) == 0


def test_state_score_is_the_remaining_share_times_the_fidelity_to_the_input():
    cfg = BufferConfig(skip_first_steps=2, skip_last_steps=3, min_rollout_steps=5, max_episode_steps=300)
    buf = AdaptiveBuffer(100, cfg, ("forward",))
    rec = _record("forward", 10, 20, terminated=True, fidelity=0.8)
    s = buf.state_scores(rec)
    # state k: remaining 20-k of min(300, 99-(10+k)) frames left, times the fidelity 0.8
    k = 5
    assert s[k] == pytest.approx((20 - k) / (89 - k) * 0.8)
    assert (s[:2] == -1).all() and (s[18:] == -1).all() and s[17] > 0
    rec.reward[:] = 0.1  # the reward (vs the possibly updated reference the rollout tracked) plays no part
    assert buf.state_scores(rec)[k] == pytest.approx(s[k])


def test_backward_slot_states_land_on_the_unreversed_frames():
    cfg = BufferConfig(min_update_score=0.1, skip_first_steps=0, skip_last_steps=0, min_rollout_steps=1, score_decay=0)
    buf = AdaptiveBuffer(30, cfg)
    rec = _record("backward", 20, 10, terminated=False)  # visits frames 20, 19, ..., 10
    buf.report([rec])
    assert np.nonzero(buf.slots.filled())[0].tolist() == list(range(10, 21))
    has, q, _ = buf.initial_states(np.array([13, 25]))
    assert has.tolist() == [True, False] and q[0, 0] == pytest.approx(13.5)  # the state simulated at frame 13


def test_update_far_from_the_input_frame_is_not_stored():
    cfg = BufferConfig(
        min_update_score=0.5,
        skip_first_steps=0,
        skip_last_steps=0,
        min_rollout_steps=1,
        score_decay=0.0,
        max_update_root_offset_m=0.1,
        max_update_object_offset_m=0.25,
        kinematic_updates="init",
    )
    anchor = np.tile(np.arange(12.0)[:, None], (1, 6)) + 0.5  # equals _record's qpos: every state 0 m off
    buf = AdaptiveBuffer(12, cfg, ("forward",), anchor_qpos=anchor, root_column=0, object_column=3)
    rec = _record("forward", 0, 10, terminated=False, fidelity=0.9, nq=6)
    rec.qpos[3, 0] += 0.08  # pelvis 8 cm off: kept
    rec.qpos[4, 1] -= 0.12  # pelvis 12 cm off in y: dropped
    rec.qpos[5, 4] += 0.2  # object 20 cm off: kept
    rec.qpos[6, 5] += 0.3  # object 30 cm off: dropped
    assert buf.report([rec]) == 9
    assert buf.slots.filled().tolist() == [True] * 4 + [False, True, False] + [True] * 4 + [False]
    assert buf.initial_states(np.array([3]))[1][0, 0] == pytest.approx(3.58)
    unchecked = AdaptiveBuffer(12, cfg, ("forward",))  # no anchor: no check
    assert unchecked.report([rec]) == 11


def test_updates_off_stores_nothing_and_draws_nothing():
    buf = AdaptiveBuffer(30, BufferConfig(kinematic_updates="off", min_rollout_steps=1))
    buf.report([_record("forward", 0, 20, terminated=False)])
    has, q, _ = buf.initial_states(np.arange(5))
    assert not has.any() and q is None and buf.coverage() == 0 and buf.target_overlay() is None
    rng = np.random.default_rng(4)
    simulated, q, _ = buf.start_states(np.arange(5), rng)
    assert not simulated.any() and q is None
    assert rng.random() == np.random.default_rng(4).random()  # the generator was not advanced


def test_state_dict_round_trip_continues_identically(tmp_path):
    cfg = BufferConfig(traverse_passes=1, ramp_rollouts=5, min_rollout_steps=1, skip_first_steps=0)
    a = AdaptiveBuffer(20, cfg)
    rng = np.random.default_rng(3)
    a.sample_starts("forward", 7, rng)
    a.report([_record("forward", 3, 10, terminated=False, fidelity=0.9), _record("backward", 15, 4)])
    state = a.state_dict()
    np.savez(tmp_path / "b.npz", **state)
    b = AdaptiveBuffer(20, cfg)
    b.load_state_dict(dict(np.load(tmp_path / "b.npz")))
    ra, rb = np.random.default_rng(9), np.random.default_rng(9)
    assert np.array_equal(a.sample_starts("forward", 30, ra), b.sample_starts("forward", 30, rb))
    assert np.array_equal(a.probabilities("backward"), b.probabilities("backward"))
    assert np.array_equal(a.slots.qpos, b.slots.qpos) and np.array_equal(a.slots.score, b.slots.score)
    assert np.array_equal(a.targets.fidelity, b.targets.fidelity) and a.target_version == b.target_version
    sa, sb = (
        a.start_states(np.arange(20), np.random.default_rng(2)),
        b.start_states(np.arange(20), np.random.default_rng(2)),
    )
    assert all(np.array_equal(x, y) for x, y in zip(sa, sb))


def test_a_state_without_slots_is_refused():
    state = AdaptiveBuffer(20).state_dict()
    del state["slots/score"]
    with pytest.raises(ValueError, match="start afresh"):
        AdaptiveBuffer(20).load_state_dict(state)


def test_pack_unpack_records_round_trip():
    recs = [_record("forward", 2, 5), _record("backward", 9, 3, terminated=False)]
    back = unpack_records(pack_records(recs))
    assert [(r.direction, r.start_frame, r.terminated, r.length) for r in back] == [
        ("forward", 2, True, 5),
        ("backward", 9, False, 3),
    ]
    assert np.array_equal(back[1].frames, [9, 8, 7, 6]) and np.array_equal(back[0].qpos, recs[0].qpos)
    assert back[0].fidelity is None and "fidelity" not in pack_records(recs)
    recs[0].fidelity, recs[1].fidelity = np.linspace(0, 1, 6), np.full(4, 0.25)
    back = unpack_records(pack_records(recs))
    assert np.array_equal(back[0].fidelity, recs[0].fidelity) and back[1].fidelity.tolist() == [0.25] * 4


def test_plot_writes_a_png(tmp_path):
    buf = AdaptiveBuffer(20, BufferConfig(min_rollout_steps=1, skip_first_steps=0))
    buf.report([_record("forward", 3, 10, terminated=False)])
    path = buf.plot(str(tmp_path / "buf.png"))
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
