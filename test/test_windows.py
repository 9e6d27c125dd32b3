"""Windowed refinement: where the windows and switches lie, how a budget is shared, and that the stitched
rollout hands the exact simulated state over at a switch (no jump)."""

import contextlib
from functools import cache

import numpy as np
import pytest

from repho_ros.batch.task import RefineSettings
from repho_ros.batch.windowed import window_settings
from repho_ros.errors import InputError
from repho_ros.synth import generate
from repho_ros.train.windows import WindowConfig, WindowPlan, plan_windows, stability_score, use_windows


@cache
def standing(num_frames: int, rest: tuple[int, int]):
    """A person standing still for ``num_frames`` at 30 fps while the object slides at 1 m/s along x, except over
    frames ``rest`` (start, stop), where it lies still."""
    base = generate("lift_box", 0)
    idx = np.zeros(num_frames, np.int64)
    seq = base.slice(0, 1)
    seq.human.pose_aa, seq.human.trans_m = base.human.pose_aa[idx], base.human.trans_m[idx]
    speed = np.ones(num_frames) / 30.0
    speed[rest[0] : rest[1]] = 0.0
    x = np.concatenate([[0.0], np.cumsum(speed[:-1])])
    seq.obj.rot, seq.obj.trans_m = base.obj.rot[idx], base.obj.trans_m[idx] + x[:, None] * [1.0, 0.0, 0.0]
    seq.frame_times_s, seq.valid = np.arange(num_frames) / 30.0, np.ones(num_frames, bool)
    return seq


def test_the_switch_goes_to_the_frame_where_the_object_rests():
    # 16 s in windows of 8 s with 1.5 s of overlap: ceil((16 - 1.5) / (8 - 1.5)) = 3 windows.
    seq = standing(480, (200, 212))
    score = stability_score(seq, 0.3)
    assert score[205] < 1e-9 and abs(score[100] - 1.0) < 1e-9  # m/s: still, and the 1 m/s slide
    plan = plan_windows(seq, WindowConfig(window_s=8.0, overlap_s=1.5, search_s=1.5))
    assert plan.count == 3
    # The first switch's even place is frame 160; the rest (200-211, smoothed over 9 frames: 204-207 score 0)
    # is within 1.5 s (45 frames) of it. The second (frame 320) has no rest nearby: it stays in the slide.
    assert 204 <= plan.switches[0] <= 207
    half = round(0.75 * 30)
    assert plan.starts.tolist() == [0, plan.switches[0] - half, plan.switches[1] - half]
    assert plan.stops.tolist() == [plan.switches[0] + half + 1, plan.switches[1] + half + 1, 480]
    assert all(plan.owner(f) == 0 for f in (0, int(plan.switches[0]) - 1)) and plan.owner(int(plan.switches[0])) == 1
    assert plan.lengths_s(30.0).max() <= 480 / 30 / 3 + 2 * 1.5 + 1.5 + 1e-9


def test_windows_above_the_documented_length_or_when_asked():
    cfg = WindowConfig()
    assert cfg.auto_above_s == 12.0
    short, long = standing(300, (0, 1)), standing(480, (0, 1))  # 10 s and 16 s
    assert not use_windows(short, cfg, None, False) and use_windows(long, cfg, None, False)
    assert use_windows(short, cfg, 4.0, False) and not use_windows(long, cfg, None, True)
    assert plan_windows(short, cfg).count == 2 and plan_windows(standing(240, (0, 1)), cfg).count == 1  # 10 s, 8 s
    with pytest.raises(InputError):
        plan_windows(long, cfg, window_s=1.0)  # shorter than the overlap


def test_a_given_budget_is_shared_by_frames_and_each_window_has_its_own_seed():
    plan = WindowPlan(np.array([0, 100]), np.array([150, 400]), np.array([125]), 400)  # 150 + 300 frames
    st = RefineSettings(samples=9000, seed=3)
    w0, w1 = window_settings(st, plan, 0), window_settings(st, plan, 1)
    assert (w0.samples, w1.samples, w0.seed, w1.seed) == (3000, 6000, 3, 104)
    m = window_settings(RefineSettings(minutes=30.0), plan, 1)
    assert abs(m.minutes - 20.0) < 1e-9 and m.samples is None
    assert window_settings(RefineSettings(), plan, 1).samples is None  # no budget given: the preset's per window


@pytest.fixture(scope="module")
def stitched():
    """A 2 s clip (lift_box 0, frames 0-59) in two windows, [0, 50) and [10, 60), switch at frame 30, each
    tracking its frames of the clip's reference; one policy (trained at the test preset's 128 samples on window 0)
    drives both, and a third copy of it the whole clip. Returns the stitched rollout, the whole clip's rollout,
    window 1's reference and the object's qpos column."""
    from repho_ros.batch.windowed import window_reference
    from repho_ros.sim import Reference, build_model_for
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.refiner import Refiner
    from repho_ros.train.window_stitch import WindowRoller, stitch

    seq = generate("lift_box", 0).slice(0, 60)
    cfg, env_cfg = load_refine_config("test")
    plan = WindowPlan(np.array([0, 10]), np.array([50, 60]), np.array([30]), 60)
    hoi = build_model_for(seq, env_cfg.sim)
    full = Reference.from_sequence(seq, hoi)
    spans = [(0, 50), (10, 60), (0, 60)]
    refiners = [
        Refiner(seq.slice(a, b), cfg, env_cfg, seed=0, reference=window_reference(full, hoi, a, b)) for a, b in spans
    ]
    refiners[0].run()
    weights = refiners[0].policies.actor("forward").state_dict()
    for r in refiners[1:]:
        r.policies.actor("forward").load_state_dict(weights)
    tail, restart = cfg.invalid_tail_steps, cfg.restart_after_failure
    rollers = [WindowRoller(r) for r in refiners]
    out = stitch(
        plan,
        lambda k: contextlib.nullcontext(rollers[k]),
        full.qpos,
        invalid_tail_steps=tail,
        restart_after_failure=restart,
    )
    whole = stitch(
        WindowPlan(np.array([0]), np.array([60]), np.zeros(0, np.int64), 60),
        lambda k: contextlib.nullcontext(rollers[2]),
        full.qpos,
        invalid_tail_steps=tail,
        restart_after_failure=restart,
    )
    return out, whole, refiners[1].reference, hoi.obj_qpos.start


def test_no_state_jump_at_a_switch_frame(stitched):
    out, whole, ref1, oj = stitched
    s = 30
    assert [h["frame"] for h in out.handovers] == [s]
    end = out.rollout.segments[0][1]  # the first rollout, through the switch
    assert out.rollout.segments[0][0] == 0 and end >= s + 10 and out.rollout.valid[: end - 5].all()
    q, v = out.rollout.qpos, out.qvel
    # The state at the switch is exactly the one window 0 reached, and window 1 started from it.
    h = out.handovers[0]
    assert np.abs(q[s] - h["qpos"]).max() < 1e-12 and np.abs(v[s] - h["qvel"]).max() == 0.0
    # With the same policy on both sides the switch is invisible to the simulator: the stitched motion is the
    # whole clip's rollout, frame for frame (positions, velocities, the object), to rounding.
    assert whole.rollout.segments[0][1] >= end
    assert np.abs(q[: end + 1] - whole.rollout.qpos[: end + 1]).max() < 1e-9
    assert np.abs(v[: end + 1] - whole.qvel[: end + 1]).max() < 1e-6
    # So the step after the switch is an ordinary one: the pelvis and the object move no more than in the
    # largest other step of the rollout.
    for cols in (slice(0, 3), slice(oj, oj + 3)):
        step = np.linalg.norm(np.diff(q[: end + 1, cols], axis=0), axis=1)
        assert step[s] <= np.delete(step, s).max() + 1e-12
    # A restart from window 1's reference at the switch would jump the pelvis farther than any step does.
    root_step = np.linalg.norm(np.diff(q[: end + 1, :3], axis=0), axis=1)
    assert np.linalg.norm(q[s, :3] - ref1.qpos[s - 10, :3]) > root_step.max()


def test_refine_refuses_a_bad_window_length(tmp_path, capsys):
    from repho_ros.cli.main import main
    from repho_ros.data.io_repho import save_sequence

    path = save_sequence(standing(240, (0, 1)), tmp_path / "in.npz")
    assert main(["refine", str(path), "--out", str(tmp_path / "o.npz"), "--preset", "test", "--window-s", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--window-s" in err[0] and "must be > 0" in err[0]
