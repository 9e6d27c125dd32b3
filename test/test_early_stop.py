"""Early stop: a refinement whose evaluations tracked the whole sequence K times in a row ends before its budget."""

from __future__ import annotations

from repho_ros.train.progress import format_progress
from repho_ros.train.refiner import Refiner
from test.fixtures import small_refine_configs, standing_box_sequence


def _refiner(k: int, srb_by_call: list[float], iterations: int = 12):
    # test preset: 4 worlds x 8 steps, forward only (naive) = 32 samples per iteration, evaluation every 2
    cfg, env_cfg = small_refine_configs("naive", max_samples=32 * iterations, stop_when_tracked_evaluations=k)
    r = Refiner(standing_box_sequence(20), cfg, env_cfg, seed=0)
    calls = iter(srb_by_call)

    def evaluate(direction=None):
        srb = next(calls)
        return {"SR-B": srb, "SR-F": srb, "frames": 20, "terminated": srb < 1, "last_frame": 19, "failed_by": ""}

    r.evaluate = evaluate
    return r


def test_training_ends_after_k_tracked_evaluations_in_a_row_and_says_so():
    # evaluations at iterations 2, 4, 6, 8: SR-B 1, 0 (streak broken), 1, 1 -> two in a row at iteration 8
    r = _refiner(2, [1.0, 0.0, 1.0, 1.0] + [0.0] * 10)
    lines = []
    r.run(progress=lambda st: lines.append(format_progress(st)))
    assert r.iteration == 8 and r.samples == 8 * 32  # not the 12 iterations of the sample budget
    assert r.tracked_enough and r.state_dict()["tracked_streak"] == 2
    assert "stopping early" in lines[-1] and not any("stopping early" in ln for ln in lines[:-1])


def test_off_by_default_the_budget_is_spent():
    r = _refiner(0, [1.0] * 10, iterations=6)
    r.run()
    assert r.iteration == 6 and not r.tracked_enough
