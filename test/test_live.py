"""LiveTracker (repho_ros/train/live.py): one control step per incoming frame, a fixed lookahead,
recovery after a termination, and the same states as the offline rollout given the same reference."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from repho_ros.errors import InputError
from repho_ros.sim import Reference, TrackingEnv, build_model_for, seq_to_qpos
from repho_ros.train.config import load_refine_config
from repho_ros.train.live import LiveConfig, LiveTracker
from test.fixtures import standing_box_sequence

LOOKAHEAD = 15  # goal_offsets [1, 16]: stepping to frame s reads frame s - 1 + 16


@pytest.fixture(scope="module")
def setup():
    seq = standing_box_sequence(60)
    cfg, env_cfg = load_refine_config("test")
    hoi = build_model_for(seq, env_cfg.sim)
    return seq, cfg, env_cfg, hoi, seq_to_qpos(seq, hoi)


def tracker(setup, policy="", seed=0, **live) -> LiveTracker:
    seq, cfg, env_cfg, hoi, _ = setup
    live.setdefault("causal_cleanup", False)
    return LiveTracker(hoi, env_cfg, seq.obj.mesh, seq.obj.scale, seq.fps, policy, cfg, LiveConfig(**live), seed)


def run(trk: LiveTracker, qpos: np.ndarray) -> tuple[list, list]:
    """Push every frame, then finish; returns ``(t, frame indices returned, frames)`` per push and every
    frame returned, in order."""
    per_push = []
    for t in range(len(qpos)):
        out = trk.push(t, qpos[t])
        per_push.append((t, [f.frame for f in out], out))
    tail = trk.finish()
    frames_out = [f for _, _, out in per_push for f in out] + tail
    return per_push, frames_out


def zero_policy(obs):
    return torch.zeros(obs["policy"].shape[0], 63)  # the body preset's 63 actuators: PD on the reference pose


def test_frame_t_is_returned_by_the_push_of_frame_t_plus_lookahead(setup):
    trk = tracker(setup)
    assert trk.lookahead == LOOKAHEAD
    per_push, frames = run(trk, setup[4][:40])
    for t, returned, _ in per_push:
        assert returned == ([t - LOOKAHEAD] if t >= LOOKAHEAD else []), t
    assert [f.frame for f in frames] == list(range(40))  # finish: the last 15 (25..39)
    assert all(f.valid for f in frames)


def test_same_states_as_the_offline_rollout_on_the_same_reference(setup):
    seq, _, env_cfg, hoi, qpos = setup
    trk = tracker(setup)
    _, frames = run(trk, qpos)
    cfg = copy.deepcopy(env_cfg)
    cfg.num_threads = 1
    env = TrackingEnv(hoi, Reference.from_qpos(hoi, qpos, None, seq.fps), cfg, 1, 0, "forward")
    offline, visited, _ = env.evaluate_rollout(trk.policy)
    assert len(visited) > 30  # the random policy keeps the person up for over a second
    live = np.stack([f.qpos for f in frames])[visited]
    np.testing.assert_array_equal(live, offline)


def test_same_input_and_policy_give_the_same_output(setup):
    qpos = setup[4][:30]
    a = np.stack([f.qpos for f in run(tracker(setup, seed=3), qpos)[1]])
    b = np.stack([f.qpos for f in run(tracker(setup, seed=3), qpos)[1]])
    c = np.stack([f.qpos for f in run(tracker(setup, seed=4), qpos)[1]])
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6  # another random policy moves the person differently


def jumped(setup, frame: int = 30, dx_m: float = 2.0) -> tuple[np.ndarray, int]:
    qpos = setup[4].copy()
    o = setup[3].obj_qpos.start
    qpos[frame, o] += dx_m
    return qpos, o


def test_an_object_jump_reinitialises_and_marks_the_frames_invalid(setup):
    qpos, o = jumped(setup)
    _, frames = run(tracker(setup, zero_policy), qpos)
    assert [f.frame for f in frames] == list(range(60))
    # 30: the reference box is 2 m away (object_error: mean point error > 0.5 m), re-initialised there;
    # 31: the box re-initialised at 30 is 2 m from frame 31's; 32: the re-initialisation at 31 gave the box
    # the jump's central difference, -2 m / (2 / 30 s) = -30 m/s, so it is ~1 m off a frame later
    invalid = [f.frame for f in frames if not f.valid]
    assert invalid == [30, 31, 32]
    assert all("object_error" in frames[t].failed_by for t in invalid)
    assert frames[30].qpos[o] == pytest.approx(qpos[30, o], abs=1e-9)  # the kinematic (jumped) frame
    assert frames[31].qpos[o] == pytest.approx(qpos[31, o], abs=1e-9)
    assert abs(frames[33].qpos[o] - qpos[33, o]) < 0.05  # tracking again, from frame 32's state


def test_invalid_tail_frames_hold_back_and_mark_the_collapse(setup):
    qpos, _ = jumped(setup)
    per_push, frames = run(tracker(setup, zero_policy, invalid_tail_frames=2), qpos)
    for t, returned, _ in per_push:
        assert returned == ([t - LOOKAHEAD - 2] if t >= LOOKAHEAD + 2 else []), t
    assert [f.frame for f in frames if not f.valid] == [28, 29, 30, 31, 32]


def test_a_gap_closes_the_segment_and_out_of_order_frames_are_refused(setup):
    qpos = setup[4]
    trk = tracker(setup)
    got = []
    for t in range(20):
        got += [f.frame for f in trk.push(t, qpos[t])]
    assert got == list(range(5))
    assert [f.frame for f in trk.push(25, qpos[25])] == list(range(5, 20))  # frames 20-24 never came
    with pytest.raises(InputError, match="out of order"):
        trk.push(24, qpos[24])
    for t in range(26, 41):
        got = [f.frame for f in trk.push(t, qpos[t])]
    assert got == [25]  # the new segment starts at 25, 15 frames of lookahead later
    assert [f.frame for f in trk.finish()] == list(range(26, 41))


def test_causal_cleanup_puts_a_sunken_box_on_the_floor(setup):
    qpos = setup[4].copy()
    o = setup[3].obj_qpos.start
    qpos[:, o + 2] = 0.10  # the 30 cm box's centre at 10 cm: 5 cm into the floor
    trk = tracker(setup, causal_cleanup=True)
    for t in range(20):
        trk.push(t, qpos[t])
        assert trk.ref.qpos[t][o + 2] == pytest.approx(0.15, abs=1e-6)  # its bottom face on z = 0
