"""The refiner's parts: its torch stream, its learners (shared or per direction), the restart loop of the
refined output, the budget, and the checkpoint's layout and its errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from repho_ros.errors import InputError
from repho_ros.train.output import restart_states, rollout_segments
from repho_ros.train.refiner import Refiner
from repho_ros.train.rng import TorchRNG
from repho_ros.train.schedule import budget_eta_s, budget_spent
from test.fixtures import small_refine_configs, standing_box_sequence

_cfgs = small_refine_configs


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(40)


def test_torch_rng_is_its_own_seeded_stream_and_leaves_the_global_one_alone():
    with torch.random.fork_rng(devices=[]):  # this test seeds the global stream itself
        _check_torch_rng()


def _check_torch_rng():
    torch.manual_seed(123)
    outer = torch.get_rng_state()
    stream = TorchRNG(7)
    with stream.active():
        first = torch.rand(3)
    with stream.active():
        second = torch.rand(3)
    assert torch.equal(torch.get_rng_state(), outer)  # the caller's stream did not move
    torch.manual_seed(7)
    assert torch.equal(torch.cat([first, second]), torch.rand(6))  # = manual_seed(7), continued across blocks
    with pytest.raises(RuntimeError, match="boom"), stream.active():
        torch.rand(1)
        raise RuntimeError("boom")
    assert not torch.equal(torch.get_rng_state(), TorchRNG(7).state)  # the stream kept its draws ...
    torch.manual_seed(7)
    torch.rand(7)
    assert torch.equal(stream.state, torch.get_rng_state())  # ... all 7 of them


def test_restart_states_take_the_buffer_state_where_it_has_one():
    reference = SimpleNamespace(qpos=np.zeros((3, 2)), qvel=np.zeros((3, 1)))
    upd_q, upd_v = np.full((3, 2), 5.0), np.full((3, 1), 6.0)
    buffer = SimpleNamespace(initial_states=lambda frames: (np.array([False, True, False]), upd_q, upd_v))
    q, v = restart_states(reference, buffer)
    assert q.tolist() == [[0, 0], [5, 5], [0, 0]] and v.tolist() == [[0], [6], [0]]
    none = SimpleNamespace(initial_states=lambda frames: (np.zeros(3, bool), None, None))
    q, v = restart_states(reference, none)
    assert q is reference.qpos and v is reference.qvel


class ScriptedEnv:
    """``evaluate_rollout`` that fails at frame 3 when started at 0 and reaches the end from frame 4."""

    def __init__(self):
        self.calls = []

    def evaluate_rollout(self, policy, start_frame=None, state=None):
        self.calls.append((start_frame, None if state is None else float(state[0][0])))
        frames = np.arange(0, 4) if start_frame == 0 else np.arange(start_frame, 10)
        return np.full((len(frames), 2), 1.0), frames, start_frame == 0


def test_rollout_segments_restart_after_a_failure_and_drop_its_tail():
    env, input_qpos = ScriptedEnv(), np.zeros((10, 2))
    restart_q, restart_v = np.arange(10.0)[:, None].repeat(2, 1), np.zeros((10, 1))
    out = rollout_segments(
        env, None, input_qpos, restart_q, restart_v, invalid_tail_steps=2, restart_after_failure=True
    )
    assert env.calls == [(0, None), (4, 4.0)]  # the first from the reference's own start, then restart state 4
    assert out.segments == [(0, 3, True), (4, 9, False)] and out.sr_b is False
    assert out.valid.tolist() == [True, True, False, False] + [True] * 6  # frames 2, 3: the collapse
    assert out.qpos[:, 0].tolist() == [1.0] * 10 and input_qpos.sum() == 0  # the input is not written to
    once = rollout_segments(
        ScriptedEnv(), None, input_qpos, restart_q, restart_v, invalid_tail_steps=2, restart_after_failure=False
    )
    assert once.segments == [(0, 3, True)] and once.valid.sum() == 2 and once.qpos[4:].sum() == 0


def test_budget_is_spent_at_either_limit_and_its_eta_is_the_nearer_one():
    cfg = SimpleNamespace(max_samples=1000, max_seconds=0.0)
    assert not budget_spent(cfg, 999, 5.0) and budget_spent(cfg, 1000, 5.0)
    assert budget_eta_s(cfg, 250, 10.0) == pytest.approx(30.0)  # 25 samples/s, 750 to go
    cfg.max_seconds = 20.0
    assert budget_spent(cfg, 10, 20.0) and budget_eta_s(cfg, 250, 10.0) == pytest.approx(10.0)
    assert np.isnan(budget_eta_s(SimpleNamespace(max_samples=0, max_seconds=0.0), 1, 1.0))


def test_a_forward_only_policy_starts_both_directions(seq):
    donor = Refiner(seq, *_cfgs("naive"), seed=1)
    assert donor.policies.names == ["forward"]
    both = Refiner(seq, *_cfgs("full"), seed=0)
    assert both.policies.names == ["forward", "backward"] and not both.policies.shared
    both.policies.load_state_dict(donor.policies.state_dict(), weights_only=True)
    want = donor.policies.actor("forward").state_dict()
    for d in ("forward", "backward"):
        got = both.policies.actor(d).state_dict()
        assert all(torch.equal(v, got[k]) for k, v in want.items())
    shared = Refiner(seq, *_cfgs("dual_shared"), seed=0)
    assert shared.policies.shared and list(shared.policies.state_dict()) == ["shared"]


def test_checkpoint_layout_round_trips_and_names_the_file_on_a_misfit(seq, tmp_path):
    r = Refiner(seq, *_cfgs("full"), seed=0)
    r.iterate()
    state = r.state_dict()
    # the file layout: checkpoints written before may be resumed, so a key change must convert old ones
    assert set(state) == {
        "format", "sequence", "num_frames", "config", "env_config", "directions", "iteration", "samples",
        "elapsed_s", "seed", "samples_by_direction", "policies", "buffer", "torch_rng", "env_rng",
        "reference_qpos", "reference_qvel", "curves", "last_eval", "last_eval_average", "average", "best",
        "target_trial",  # None when off; a checkpoint without it resumes with a fresh trial
        "rest_trial",  # the same
        "rest_saved",  # the policies at the start of a rest trial (None when none is kept); absent = None
        "tracked_streak",  # evaluations in a row with SR-B 1 (the early stop); absent = 0
    }  # fmt: skip
    assert state["format"] == "repho-refiner-1" and list(state["policies"]) == ["forward", "backward"]
    again = Refiner(seq, *_cfgs("full"), seed=0)
    again.load_state_dict(state)
    assert (again.iteration, again.samples) == (1, 64)
    assert torch.equal(again._torch_rng.state, r._torch_rng.state)
    path = r.save(tmp_path / "ck.pt")
    short = Refiner(standing_box_sequence(30), *_cfgs("full"), seed=0)
    with pytest.raises(InputError, match=r"ck\.pt: checkpoint has 40 frames, sequence has 30"):
        short.load(path)
    with pytest.raises(InputError, match="^checkpoint: not a repho-refiner-1 checkpoint"):
        short.load_state_dict({"format": "other"})
