"""The refiner's side of kinematic updates: fidelity to the input, blended targets, direction split.

Tiny budgets on the standing fixture (test preset, one physics thread).
"""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.buffer.records import RolloutRecord
from repho_ros.synth import generate
from repho_ros.train.refiner import Refiner
from repho_ros.train.schedule import collection_schedule
from test.fixtures import small_refine_configs, standing_box_sequence

_cfgs = small_refine_configs


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(40)


def _report_better_segment(r: Refiner) -> None:
    """A target away from the input: the object 15 cm above the input's at frames 10-39 (spliced directly, as a
    buffer state may hold one; ramped in at frame 10 with weight 1/2), fidelity exp(-5 * 0.15^2) = 0.894 (the
    object position term). Then a completed forward rollout over frames 10-39 that tracks the input 3 cm to the
    side in pelvis x is reported: fidelity exp(-30 * 0.03^2) = 0.973 > 0.894 + 0.05, accepted."""
    base = r.base_reference
    frames = np.arange(10, 40)
    bad = base.qpos[frames].copy()
    bad[:, r.hoi_model.obj_qpos.start + 2] += 0.15
    fid = r.fidelity(frames, bad)
    assert fid == pytest.approx(np.exp(-5 * 0.15**2), abs=1e-6)
    r.buffer.targets.splice(frames, bad, base.qvel[frames].copy(), fid, r.buffer.cfg.blend_frames)
    qpos = base.qpos[frames].copy()
    qpos[:, 0] += 0.03
    rec = RolloutRecord("forward", 10, frames, qpos, base.qvel[frames].copy(), np.ones(30), False)
    r.fidelity.annotate([rec], r.buffer.fidelity_needed)
    assert rec.fidelity[1:] == pytest.approx(np.exp(-30 * 0.03**2), abs=1e-6)  # the start state is skipped
    r.buffer.report([rec])


def _hard_clip_reports(r: Refiner) -> list[RolloutRecord]:
    """Reports of a clip the policy fails everywhere, on the input's own states: from every frame a forward
    rollout that fails 3 steps later; then completed forward and backward rollouts over every frame, 1 cm
    from the input in pelvis x (fidelity exp(-30 * 0.01^2) = 0.997)."""
    q, v = r.input_reference.qpos, r.input_reference.qvel
    t = len(q)
    recs = []
    for s in range(t - 3):
        f = np.arange(s, s + 4)
        recs.append(RolloutRecord("forward", s, f, q[f].copy(), v[f].copy(), np.ones(4), True))
    for direction, f in (("forward", np.arange(t)), ("backward", np.arange(t)[::-1])):
        shifted = q[f].copy()
        shifted[:, 0] += 0.01
        recs.append(RolloutRecord(direction, int(f[0]), f, shifted, v[f].copy(), np.ones(t), False))
    return recs


def test_on_ground_truth_input_the_target_after_training_is_the_input():
    """turn_ball's ground truth (seed 0, the first 60 frames), full row, 128 samples, then the reports of a clip
    the policy fails everywhere (``_hard_clip_reports``). Scored by fidelity x survival (the rule this one
    replaced), the completed rollouts replaced the targets. Against the input's own
    fidelity, 1, no state gains: the tracked reference after training is the input bit for bit (tolerance 0)
    in both directions, every target weight is 0, and the start slots took the simulated states."""
    gt = generate("turn_ball", 0).slice(0, 60)
    r = Refiner(gt, *_cfgs("full"), seed=0)
    r.run()
    recs = _hard_clip_reports(r)
    r.fidelity.annotate(recs, r.buffer.fidelity_needed)
    r.buffer.report(recs)
    r.iterate()  # trains on, refreshing the tracked reference (target_refresh_iterations 1)
    base = r.input_reference
    assert r.buffer.target_version == 0 and r.buffer.target_overlay() is None and r.buffer.coverage() == 0
    assert (r.buffer.targets.weight == 0).all() and (r.buffer.targets.fidelity == 1).all()
    assert np.array_equal(r.reference.qpos, base.qpos) and np.array_equal(r.reference.qvel, base.qvel)
    assert np.array_equal(r.envs["backward"].reference.qpos, base.qpos[::-1])
    assert r.buffer.slots.filled().any()


def test_updates_off_gives_the_numbers_the_naive_row_always_gave(seq):
    """Naive row, test preset, seed 5, 96 samples: the mean rewards per iteration and the forward actor's
    weight sum are those the naive row gave before start slots, segment targets and the direction split
    existed (updates off must not touch training). A change of PPO, the environment or the test preset
    changes them legitimately; re-record them then."""
    r = Refiner(seq, *_cfgs("naive", max_samples=96), seed=5)
    assert r.fidelity is None
    r.run()
    rewards = [row["forward/mean_reward"] for row in r.curves.rows]
    weights = float(sum(v.double().sum() for v in r.policies.actor("forward").state_dict().values()))
    assert rewards == pytest.approx([0.8324747085571289, 0.7226019203662872, 0.8001203835010529], abs=1e-9)
    assert weights == pytest.approx(590.5422813747023, abs=1e-6)


def test_states_are_scored_against_the_original_input(seq):
    r = Refiner(seq, *_cfgs("full"), seed=0)
    base = r.base_reference
    frames = np.arange(5, 15)
    shifted = base.qpos[frames].copy()
    shifted[:, 0] += 0.03  # pelvis (so every body) 3 cm along x
    shifted[:, r.hoi_model.obj_qpos.start] += 0.03  # the object 3 cm along x
    # exp(-(30 * 0.03^2 + 5 * 0.03^2)): the reward's body and object position coefficients, no rotation error
    assert r.fidelity(frames, shifted) == pytest.approx(np.exp(-35 * 0.03**2), abs=1e-6)
    assert r.fidelity(frames, base.qpos[frames]) == pytest.approx(1.0)
    r.iterate()
    records = r.take_reports()
    assert records and all(rec.fidelity is not None and len(rec.fidelity) == len(rec.frames) for rec in records)
    for rec in records:  # scored where the buffer can use a state, 0 elsewhere
        need = r.buffer.fidelity_needed(rec)
        assert ((rec.fidelity[need] > 0) & (rec.fidelity[need] <= 1 + 1e-12)).all() and (rec.fidelity[~need] == 0).all()


def test_an_accepted_segment_is_tracked_blended_in_both_directions(seq, tmp_path):
    cfg, env_cfg = _cfgs("full")  # test preset: blend_frames 1, min_segment_frames 3, skip_first_steps 1
    r = Refiner(seq, cfg, env_cfg, seed=0)
    base = r.base_reference
    oz = r.hoi_model.obj_qpos.start + 2
    _report_better_segment(r)
    assert r.buffer.target_version == 2 and r.refresh_reference() and not r.refresh_reference()
    q, v = r.reference.qpos, r.reference.qvel
    # frame 10: the bad target at weight 1/2 (object +7.5 cm); the segment from frame 11 (the start state is
    # skipped), half way in there: pelvis +1.5 cm, object lerp(15, 0, 1/2) = +7.5 cm; from frame 12 on the segment
    assert np.array_equal(q[:10], base.qpos[:10])
    assert q[10:13, 0] - base.qpos[10:13, 0] == pytest.approx([0.0, 0.015, 0.03], abs=1e-12)
    assert q[10:13, oz] - base.qpos[10:13, oz] == pytest.approx([0.075, 0.075, 0.0], abs=1e-12)
    assert q[12:, 0] == pytest.approx(base.qpos[12:, 0] + 0.03) and q[12:, oz] == pytest.approx(base.qpos[12:, oz])
    # velocities of the blended frame (10) and its neighbours: central differences of the blended poses,
    # pelvis x (0 - 0, 0.015 - 0, 0.03 - 0) / (2 / 30 s) [m/s]
    assert v[9:12, 0] - base.qvel[9:12, 0] == pytest.approx([0.0, 0.225, 0.45], abs=1e-6)
    assert np.array_equal(v[12:], base.qvel[12:]) and np.array_equal(v[:9], base.qvel[:9])  # the segment's own
    back = r.envs["backward"].reference
    assert np.array_equal(back.qpos[::-1], q) and np.allclose(-back.qvel[::-1], v)
    assert (r.buffer.targets.weight > 0).sum() == 30 and r.buffer.coverage() == pytest.approx(30 / 40)
    r.save(tmp_path / "c.pt")
    again = Refiner(seq, cfg, env_cfg, seed=0)
    again.load(tmp_path / "c.pt")
    assert np.array_equal(again.reference.qpos, q) and not again.refresh_reference()
    r.iterate()  # trains on the blended target
    assert np.isfinite(r.curves.rows[-1]["forward/mean_reward"])


def test_a_shared_state_that_does_not_fit_leaves_the_buffer_as_it_was(seq):
    from repho_ros.errors import InputError

    r = Refiner(seq, *_cfgs("full"), seed=0)
    r.iterate()
    before = r.buffer.state_dict()
    bad = dict(before)
    bad["slots/score"] = np.ones((40, 5))  # another preset's slot count
    with pytest.raises(InputError, match="does not fit"):
        r.apply_buffer_state(bad)
    assert all(np.array_equal(v, r.buffer.state_dict()[k]) for k, v in before.items())


def test_failing_split_gives_the_failing_direction_more_samples():
    cfg, _ = _cfgs("full", direction_split="failing", min_direction_share=0.25)
    done = {"forward": 0, "backward": 0}
    fail = {"forward": 0.9, "backward": 0.1}  # shares 0.9 : max(0.25, 0.1) -> 0.78 : 0.22
    for _ in range(100):
        for d in collection_schedule(cfg, ("forward", "backward"), fail, done):
            done[d] += cfg.num_envs * cfg.num_steps_per_env
    assert done["forward"] / sum(done.values()) == pytest.approx(0.9 / 1.15, abs=0.01)
    equal = collection_schedule(
        cfg, ("forward", "backward"), {"forward": 0.0, "backward": 0.0}, {"forward": 0, "backward": 0}
    )
    assert equal == ["forward", "backward"]
    cfg.direction_split = "halves"
    assert collection_schedule(cfg, ("forward", "backward"), fail, {"forward": 10**6, "backward": 0}) == [
        "forward",
        "backward",
    ]


def test_forward_share_split_gives_the_forward_direction_its_fixed_share():
    cfg, _ = _cfgs("full", direction_split="forward_share", forward_share=0.75)
    done = {"forward": 0, "backward": 0}
    order = []
    for _ in range(4):  # 8 collections: 6 forward, 2 backward, whatever the failure says
        order += collection_schedule(cfg, ("forward", "backward"), {"forward": 0.0, "backward": 1.0}, done)
        done = {d: order.count(d) * cfg.num_envs * cfg.num_steps_per_env for d in done}
    assert order.count("forward") == 6 and order.count("backward") == 2
    assert order[:4] == ["forward", "forward", "backward", "forward"]  # ties go to the first direction


def test_failing_split_runs_and_counts_samples_per_direction(seq):
    r = Refiner(seq, *_cfgs("full", direction_split="failing", max_samples=128), seed=0)
    r.run()
    assert sum(r.samples_by_direction.values()) == r.samples == 128
    with pytest.raises(ValueError, match="direction_split"):
        Refiner(seq, *_cfgs("full", direction_split="most"), seed=0)
    with pytest.raises(ValueError, match="forward_share"):
        Refiner(seq, *_cfgs("full", direction_split="forward_share", forward_share=1.0), seed=0)


def test_every_evaluation_tells_the_buffer_where_it_failed(seq, monkeypatch):
    """After each periodic evaluation the buffer's focus frame is the evaluation's last frame if it failed,
    -1 once it reaches the clip's end (this policy passes all 40 frames of the standing fixture)."""
    r = Refiner(seq, *_cfgs("full", max_samples=64, eval_interval_iterations=1), seed=0)
    real = r.evaluate
    monkeypatch.setattr(r, "evaluate", lambda: {**real(), "terminated": True, "last_frame": 12})
    r.iterate()
    assert r.buffer.targets.focus_frame == 12
    monkeypatch.setattr(r, "evaluate", real)
    r.iterate()
    assert not r.last_eval["terminated"] and r.buffer.targets.focus_frame == -1


def test_a_change_the_evaluations_do_not_confirm_is_undone_and_survives_a_resume(seq, monkeypatch, tmp_path):
    """Trial of 2 evaluations: 40 frames reached before the targets changed (the bad target and the segment that
    replaced it), 10 and 10 after (< 40 - 10): the reference returns to the input, frames 10-39 are locked, and
    a checkpoint keeps the trial's state."""
    cfg, env_cfg = _cfgs("full", eval_interval_iterations=1, target_trial_evaluations=2, max_samples=10**6)
    r = Refiner(seq, cfg, env_cfg, seed=0)
    base = r.base_reference
    reach = [40]
    monkeypatch.setattr(
        r, "evaluate", lambda: {"frames": reach[0], "terminated": reach[0] < 40, "last_frame": 0, "SR-F": 0, "SR-B": 0}
    )
    r.iterate()
    _report_better_segment(r)
    assert r.refresh_reference() and r.trial.pending["before"] == 40
    assert not np.array_equal(r.reference.qpos, base.qpos)
    reach[0] = 10
    r.iterate()
    r.save(tmp_path / "c.pt")
    again = Refiner(seq, cfg, env_cfg, seed=0)
    again.load(tmp_path / "c.pt")
    assert again.trial.state_dict()["pending"]["after"] == [10]
    r.iterate()  # the second evaluation after the change: undone
    assert r.trial.reverts == 1 and r.buffer.target_overlay() is None
    assert np.array_equal(r.reference.qpos, base.qpos)
    assert np.nonzero(r.buffer.targets.locked)[0].tolist() == list(range(10, 40))
