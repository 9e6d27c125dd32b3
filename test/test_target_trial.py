"""A change of the tracked targets on trial: kept if the evaluations after it get as far, else undone and locked."""

from __future__ import annotations

import numpy as np

from repho_ros.train.target_trial import TargetTrial
from test.test_buffer_updates import _bad_target, _buffer, _rollout


def _ev(frames: int) -> dict:
    return {"frames": frames}


def test_a_change_after_which_the_evaluations_end_earlier_is_undone():
    """K 2, tolerance 10: before the change the best evaluation reached 90 frames; after it 70 and 75 (< 80)."""
    trial = TargetTrial(2, 10, {"v": "A"})
    assert trial.judge(_ev(60)) is None and trial.judge(_ev(90)) is None and trial.judge(_ev(80)) is None
    trial.rebuilt({"v": "B"})
    assert trial.pending["before"] == 90  # the best of the last two: 90, 80
    assert trial.judge(_ev(70)) is None  # one of two
    assert trial.judge(_ev(75)) == {"v": "A"} and trial.reverts == 1 and trial.pending is None
    trial.reverted({"v": "A"})
    trial.rebuilt({"v": "C"})  # the next change must reach what the undone one was compared with
    assert trial.pending == {"before": 90, "after": [], "targets": {"v": "A"}}


def test_a_change_the_evaluations_pass_within_the_tolerance_is_kept():
    trial = TargetTrial(2, 10, {"v": "A"})
    trial.judge(_ev(90))
    trial.rebuilt({"v": "B"})
    assert trial.judge(_ev(70)) is None and trial.judge(_ev(80)) is None  # 80 >= 90 - 10
    assert trial.reverts == 0 and trial.pending is None and trial.tracked == {"v": "B"}


def test_a_rebuild_during_a_trial_extends_it_and_without_evaluations_there_is_none():
    trial = TargetTrial(2, 10, {"v": "A"})
    trial.rebuilt({"v": "B"})
    assert trial.pending is None  # nothing to compare with
    trial.judge(_ev(90))
    trial.rebuilt({"v": "C"})
    trial.judge(_ev(50))
    trial.rebuilt({"v": "D"})  # the trial now covers C and D and waits for two more
    assert trial.judge(_ev(40)) is None
    assert trial.judge(_ev(60)) == {"v": "B"}  # back to before C


def test_reverted_targets_return_and_their_frames_are_locked():
    """Targets 15 cm from the input at frames 10-39 (fidelity 0.5); the segment 6 cm from it (fidelity 0.9)
    that replaced them is undone: the bad targets again, those frames locked, the version counts on, and the
    same segment offered again changes nothing."""
    buf = _buffer()
    _bad_target(buf)
    before = buf.targets.state_dict()
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 2
    assert buf.revert_targets(before) == 30
    assert buf.target_version == 3 and np.array_equal(buf.targets.weight, before["targets/weight"])
    assert np.array_equal(buf.targets.qpos, before["targets/qpos"])
    assert np.nonzero(buf.targets.locked)[0].tolist() == list(range(10, 40))
    buf.report([_rollout("forward", 10, 29, offset_m=0.06, fidelity=0.9)])
    assert buf.target_version == 3
    state = buf.state_dict()
    assert state["targets/locked"].sum() == 30
