"""The other reading of a resting object (train/rest_trial.py): the trial by hand-made evaluations, and the
refiner starting from and tracking it on the standing fixture."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from repho_ros.train.refiner import Refiner
from repho_ros.train.rest_trial import RestReadings, RestTrial, differing_runs
from test.fixtures import small_refine_configs, standing_box_sequence


def _ev(frames: int, last: int | None = None, terminated: bool = True) -> dict:
    return {"frames": frames, "last_frame": frames - 1 if last is None else last, "terminated": terminated}


def _trial() -> RestTrial:
    """One run, frames 0-59; 3 stuck evaluations, a trial of 2, window 15, gain 10."""
    return RestTrial([(0, 60)], stuck_evaluations=3, trial_evaluations=2, window_frames=15, gain_frames=10)


def test_evaluations_stuck_next_to_a_run_switch_it_and_one_that_does_not_get_further_is_undone():
    t = _trial()
    assert not t.judge(_ev(57)) and not t.judge(_ev(52))  # two are not yet three
    assert t.judge(_ev(55)) and t.active() == [(0, 60)]  # 52..57: a spread of 5 < 10, failing at 51..56
    assert t.pending["stuck"] == 57
    assert not t.judge(_ev(66))  # one of two after the switch
    assert t.describe() == "f0-59 trial"
    assert t.judge(_ev(60)) and t.active() == [] and t.tried == [0]  # 66 < 57 + 10: back to the input
    assert t.describe() == "f0-59 undone"
    for _ in range(4):
        assert not t.judge(_ev(57))  # a run is tried once


def test_a_switch_after_which_the_evaluations_get_further_is_kept():
    t = _trial()
    for frames in (57, 57, 57):
        t.judge(_ev(frames))
    assert not t.judge(_ev(40)) and not t.judge(_ev(67))  # one of two is half of them: 67 >= 57 + 10
    assert t.kept == [0] and t.active() == [(0, 60)] and t.pending is None


def test_one_lucky_evaluation_of_a_trial_of_four_does_not_keep_it():
    t = RestTrial([(0, 60)], stuck_evaluations=3, trial_evaluations=4, window_frames=15, gain_frames=10)
    for frames in (64, 64, 64):
        t.judge(_ev(frames))
    assert [t.judge(_ev(f)) for f in (64, 64, 64, 77)] == [False, False, False, True]  # 1 of 4 reach 74
    assert t.tried == [0]
    t = RestTrial([(0, 60)], stuck_evaluations=3, trial_evaluations=4, window_frames=15, gain_frames=10)
    for frames in (64, 64, 64):
        t.judge(_ev(frames))
    assert not any(t.judge(_ev(f)) for f in (64, 74, 64, 77)) and t.kept == [0]  # 2 of 4


def test_progress_a_failure_far_from_the_run_or_reaching_the_end_is_not_stuck():
    t = _trial()
    for frames in (40, 57, 56):  # a spread of 17 frames: still learning
        assert not t.judge(_ev(frames))
    t = _trial()
    for last in (100, 100, 100):  # 100 > 59 + 15
        assert not t.judge(_ev(101, last))
    t = _trial()
    for frames in (57, 57):
        t.judge(_ev(frames))
    assert not t.judge(_ev(57, terminated=False))  # one reached the end: not stuck
    assert t.pending is None


def test_only_failures_by_the_stuck_rules_count_as_stuck():
    """stuck_rules = contact_loss, interaction: three evaluations at frame 57 by body_error do not start a
    trial; one that also names contact_loss counts; an evaluation without failed_by counts; a typo is refused."""
    rules = ("contact_loss", "interaction")
    t = RestTrial([(0, 60)], 3, 2, 15, 10, stuck_rules=rules)
    for _ in range(3):
        assert not t.judge({**_ev(57), "failed_by": "body_error"})
    assert not t.judge({**_ev(57), "failed_by": "body_error,contact_loss"})  # 2 of the last 3 are body_error
    assert not t.judge({**_ev(57), "failed_by": "interaction"})
    assert t.judge(_ev(57)) and t.pending["stuck"] == 57
    with pytest.raises(ValueError, match="unknown termination rules \\['contact'\\]"):
        RestTrial([(0, 60)], 3, 2, 15, 10, stuck_rules=("contact",))


def test_differing_runs_are_where_the_object_moves_by_more_than_a_millimetre():
    first = np.zeros((10, 5))
    other = first.copy()
    other[2:5, 2] = [0.01, 0.08, 0.01]  # frames 2-4, up to 8 cm: a run
    other[7:9, 3] = 0.02  # frames 7-8, 2 cm: under the 5 cm least move
    assert differing_runs(first, other, object_column=2, min_move_m=0.05) == [(2, 5)]
    assert differing_runs(first, other, object_column=2, min_move_m=0.01) == [(2, 5), (7, 9)]


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(40)


def test_the_refiner_starts_from_and_tracks_the_other_reading_and_a_checkpoint_keeps_it(seq, monkeypatch, tmp_path):
    """The other reading puts the box 20 cm further in x over frames 0-19. Two evaluations stuck at frame 18
    switch it on (trial of 2); the starts and the tracked reference then have the box there, the input and
    the output's fallback frames do not; two more evaluations stuck there switch it off again."""
    cfg, env_cfg = small_refine_configs(
        "naive", eval_interval_iterations=1, rest_trial=True, rest_stuck_evaluations=2, rest_trial_evaluations=2
    )
    r = Refiner(seq, cfg, env_cfg, seed=0)
    assert r.rest.trial.runs == []  # no carry in the fixture: nothing to try
    o = r.hoi_model.obj_qpos.start
    x0 = r.input_reference.qpos[0, o]
    other_q = r.input_reference.qpos.copy()
    other_q[:20, o] += 0.2
    other = dataclasses.replace(r.input_reference, qpos=other_q)
    r.rest = RestReadings(other, RestTrial([(0, 20)], 2, 2, 15, 10))
    monkeypatch.setattr(r, "evaluate", lambda: {**_ev(19, 18), "SR-F": 0.0, "SR-B": 0.0})
    r.iterate()
    assert r.base_reference is r.input_reference
    r.iterate()
    assert r.rest.trial.active() == [(0, 20)]
    np.testing.assert_allclose(r.base_reference.qpos[:20, o], x0 + 0.2)
    np.testing.assert_allclose(r.reference.qpos[:20, o], x0 + 0.2)
    np.testing.assert_allclose(r.reference.qpos[20:, o], x0)
    np.testing.assert_allclose(r.input_reference.qpos[:, o], x0)
    frames, (qpos, _) = r.envs["forward"]._sampler(64, np.random.default_rng(0))
    np.testing.assert_allclose(qpos[:, o], np.where(frames < 20, x0 + 0.2, x0))
    r.save(tmp_path / "c.pt")
    again = Refiner(seq, cfg, env_cfg, seed=0)
    again.rest = RestReadings(other, RestTrial([(0, 20)], 2, 2, 15, 10))
    again.load(tmp_path / "c.pt")
    np.testing.assert_allclose(again.base_reference.qpos[:20, o], x0 + 0.2)
    np.testing.assert_allclose(again.reference.qpos, r.reference.qpos)
    r.iterate()
    r.iterate()  # 19 < 19 + 10: back to the input
    assert r.rest.trial.tried == [0] and r.base_reference is r.input_reference
    np.testing.assert_allclose(r.reference.qpos[:, o], x0)


def _actor_weights(r) -> dict:
    return {k: v.clone() for k, v in r.policies.actor("forward").state_dict().items()}


@pytest.mark.parametrize("restores", [True, False])
def test_an_undone_trial_puts_the_policies_back_to_the_start_of_the_trial_only_when_asked(seq, restores, tmp_path):
    """Stuck twice -> trial of 2 -> stuck twice more -> undone. With rest_undo_restores_policies the actor
    after the undo has the weights it had as the trial began (two PPO updates back); without, it keeps the
    trained ones. A checkpoint written during the trial carries the saved weights."""
    cfg, env_cfg = small_refine_configs(
        "naive",
        eval_interval_iterations=1,
        rest_trial=True,
        rest_stuck_evaluations=2,
        rest_trial_evaluations=2,
        rest_undo_restores_policies=restores,
    )
    r = Refiner(seq, cfg, env_cfg, seed=0)
    o = r.hoi_model.obj_qpos.start
    other_q = r.input_reference.qpos.copy()
    other_q[:20, o] += 0.2
    r.rest = RestReadings(dataclasses.replace(r.input_reference, qpos=other_q), RestTrial([(0, 20)], 2, 2, 15, 10))
    r.evaluate = lambda: {**_ev(19, 18), "SR-F": 0.0, "SR-B": 0.0}
    r.iterate()
    r.iterate()  # the trial begins after this iteration's update
    at_start = _actor_weights(r)
    assert r.rest.trial.pending is not None and (r.rest.saved is not None) == restores
    r.save(tmp_path / "c.pt")
    r.iterate()
    r.iterate()  # undone
    assert r.rest.trial.tried == [0] and r.rest.saved is None
    after = _actor_weights(r)
    same = all(torch.equal(at_start[k], after[k]) for k in at_start)
    assert same == restores
    again = Refiner(seq, cfg, env_cfg, seed=0)
    again.rest = RestReadings(r.rest.other, RestTrial([(0, 20)], 2, 2, 15, 10))
    again.load(tmp_path / "c.pt")
    assert (again.rest.saved is not None) == restores
    if restores:
        saved = again.rest.saved["policies"]["forward"]["actor_state_dict"]
        assert all(torch.equal(saved[k], at_start[k]) for k in at_start)
