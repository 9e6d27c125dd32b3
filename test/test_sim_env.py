"""TrackingEnv: the rsl_rl VecEnv contract, buffer hooks, directions, determinism, robustness."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from repho_ros.errors import InputError
from repho_ros.sim import EnvConfig, Reference, SimConfig, TrackingEnv, build_model_for
from repho_ros.sim.obs_columns import difference_columns, observed_columns
from repho_ros.sim.observations import goal_size, physical_size
from test.fixtures import standing_box_sequence

N = 4


@pytest.fixture(scope="module")
def setup():
    seq = standing_box_sequence(20)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    return seq, hoi, Reference.from_sequence(seq, hoi)


def _actions(seed, n, k, steps):
    g = torch.Generator().manual_seed(seed)
    return [0.3 * torch.randn(n, k, generator=g) for _ in range(steps)]


def test_vecenv_contract(setup):
    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(), num_envs=N, seed=0)
    assert isinstance(env, VecEnv) and env.num_envs == N and env.num_actions == hoi.nu == 63
    assert env.max_episode_length == 300 and env.episode_length_buf.shape == (N,) and env.device == "cpu"
    obs = env.get_observations()
    dim = physical_size(32) + 2 * goal_size(32)
    assert isinstance(obs, TensorDict) and obs.batch_size == torch.Size([N])
    assert obs["policy"].shape == (N, dim) and obs["policy"].dtype == torch.float32
    assert obs["critic"].shape == (N, dim + 6)
    obs, rew, dones, extras = env.step(torch.zeros(N, env.num_actions))
    assert rew.shape == (N,) and rew.dtype == torch.float32 and dones.shape == (N,)
    assert extras["time_outs"].shape == (N,) and extras["time_outs"].dtype == torch.bool
    assert all(k.startswith("/") and isinstance(v, float) for k, v in extras["log"].items())
    assert torch.all((rew >= 0) & (rew <= 1)) and torch.isfinite(obs["policy"]).all()
    assert env.episode_length_buf.tolist() == [0 if d else 1 for d in dones.tolist()]


def test_difference_columns_by_hand():
    # J = 1, one goal: 36 physical columns, then a 41-column goal whose first 23 are differences
    assert difference_columns(1, 1).tolist() == list(range(59))
    # two goals and 2 critic extras: goal 2 starts at 36 + 41 = 77, the extras at 36 + 82 = 118
    cols = difference_columns(1, 2, 2).tolist()
    assert cols == list(range(59)) + list(range(77, 100)) + [118, 119]


def test_observation_without_raw_goal_features_keeps_the_differences(setup):
    _, hoi, ref = setup
    full = TrackingEnv(hoi, ref, EnvConfig(), num_envs=N, seed=0)
    compact = TrackingEnv(hoi, ref, EnvConfig(raw_goal_features=False), num_envs=N, seed=0)
    # body preset, J = 32: 594 physical + 2 x 395 difference columns, of 594 + 2 x 692
    assert compact.get_observations()["policy"].shape == (N, 1384)
    assert compact.get_observations()["critic"].shape == (N, 1390)
    actions = _actions(3, N, full.num_actions, 3)
    for a in actions:
        obs_full, rew_full, _, _ = full.step(a)
        obs_compact, rew_compact, _, _ = compact.step(a)
    cols = torch.from_numpy(difference_columns(32, 2))
    assert torch.equal(obs_compact["policy"], obs_full["policy"][:, cols])
    assert torch.equal(obs_compact["critic"][:, -6:], obs_full["critic"][:, -6:])
    assert torch.equal(rew_compact, rew_full)


def test_observed_columns_by_hand():
    # J = 2, one goal, joint 1's kinematics left out. State: height 0, positions 1-6, rotations 7-18,
    # velocities 19-24 and 25-30, object 31-45, d_t 46-51, contacts 52-53; goal from 54: rotation
    # differences 54-65, position differences 66-71, object 72-80, d_t 81-86, contacts 87-88, raw
    # rotations 89-100, raw positions 101-106, raw object 107-115; 2 extras 116-117.
    r = lambda a, b: list(range(a, b + 1))  # noqa: E731
    state = [0] + r(1, 3) + r(7, 12) + r(19, 21) + r(25, 27) + r(31, 53)
    goal = r(54, 59) + r(66, 68) + r(72, 88)
    raw = r(89, 94) + r(101, 103) + r(107, 115)
    assert observed_columns(2, 1, 2, kinematic_joints=[0]).tolist() == state + goal + raw + [116, 117]
    assert observed_columns(2, 1, 0, False, [0]).tolist() == state + goal
    # d_t of joint 1 too: its state columns 49-51 and goal columns 84-86 go
    no_d1 = [c for c in state + goal if c not in r(49, 51) + r(84, 86)]
    assert observed_columns(2, 1, 0, False, [0], [0]).tolist() == no_d1
    assert observed_columns(2, 1, 1).tolist() == r(0, 116)


@pytest.mark.parametrize("mode, width", [("distances", 1054), ("none", 964)])
def test_observation_without_the_welded_fingertips(setup, mode, width):
    _, hoi, ref = setup
    full = TrackingEnv(hoi, ref, EnvConfig(), num_envs=N, seed=0)
    cfg = EnvConfig(raw_goal_features=False, rigid_fingertip_features=mode)
    small = TrackingEnv(hoi, ref, cfg, num_envs=N, seed=0)
    # 22 body joints + 10 fingertips; each fingertip's kinematics: 15 state + 2 x 9 goal columns (330
    # of 1384), its d_t: 3 + 2 x 3 (another 90)
    assert small.get_observations()["policy"].shape == (N, width)
    assert small.get_observations()["critic"].shape == (N, width + 6)
    for a in _actions(3, N, full.num_actions, 2):
        obs_full, _, _, _ = full.step(a)
        obs_small, _, _, _ = small.step(a)
    keep_d = None if mode == "distances" else np.arange(22)
    cols = torch.from_numpy(observed_columns(32, 2, 0, False, np.arange(22), keep_d))
    assert torch.equal(obs_small["policy"], obs_full["policy"][:, cols])
    with pytest.raises(ValueError, match="rigid_fingertip_features"):
        TrackingEnv(hoi, ref, EnvConfig(rigid_fingertip_features="some"), num_envs=N, seed=0)


def test_rsl_rl_ppo_collects_and_updates(setup):
    from rsl_rl.algorithms import PPO

    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(), num_envs=N, seed=0)
    mlp = {"class_name": "rsl_rl.models.MLPModel", "hidden_dims": [32], "activation": "elu", "obs_normalization": True}
    cfg = {
        "num_steps_per_env": 4,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {
            **mlp,
            "distribution_cfg": {
                "class_name": "rsl_rl.modules.distribution:GaussianDistribution",
                "init_std": 0.3,
                "std_type": "scalar",
            },
        },
        "critic": dict(mlp),
        "algorithm": {"class_name": "rsl_rl.algorithms.PPO", "num_learning_epochs": 1, "num_mini_batches": 1},
        "multi_gpu": None,
    }
    alg = PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu")
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(4):
            obs, rew, dones, extras = env.step(alg.act(obs))
            alg.process_env_step(obs, rew, dones, extras)
        alg.compute_returns(obs)
    losses = alg.update()
    assert all(np.isfinite(float(v)) for v in losses.values() if v is not None)


def _run(env, actions):
    out = []
    for a in actions:
        obs, rew, dones, extras = env.step(a)
        out.append((obs["policy"].clone(), rew.clone(), dones.clone(), extras["time_outs"].clone()))
    return out


def test_same_seed_same_trajectories(setup):
    _, hoi, ref = setup
    acts = _actions(0, N, hoi.nu, 25)
    a = _run(TrackingEnv(hoi, ref, EnvConfig(), N, seed=7), acts)
    b = _run(TrackingEnv(hoi, ref, EnvConfig(), N, seed=7), acts)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            assert torch.equal(u, v)
    c = TrackingEnv(hoi, ref, EnvConfig(), N, seed=8)
    assert not np.array_equal(c.row, TrackingEnv(hoi, ref, EnvConfig(), N, seed=7).row)


def test_records_follow_forward_time_in_both_directions(setup):
    _, hoi, ref = setup
    for direction, step in (("forward", 1), ("backward", -1)):
        env = TrackingEnv(hoi, ref, EnvConfig(), 2, seed=0, direction=direction)
        start = 10
        env.reset_to([0, 1], [start, start])
        for _ in range(30):
            env.step(torch.zeros(2, hoi.nu))
        recs = env.pop_finished_rollouts()
        first = [r for r in recs if r.start_frame == start][0]
        assert first.direction == direction and not first.terminated
        np.testing.assert_array_equal(first.frames, start + step * np.arange(len(first.frames)))
        assert first.frames[-1] == (19 if direction == "forward" else 0)  # ran to the clip end
        assert first.reward[0] == 0.0 and (first.reward[1:] > 0.5).all()
        np.testing.assert_array_equal(first.qpos[0], ref.qpos[start])
        np.testing.assert_array_equal(first.qvel[0], ref.qvel[start])  # forward-time velocity either way
        assert env.pop_finished_rollouts() == []


def test_backward_env_tracks_the_reversed_reference(setup):
    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(), 1, seed=0, direction="backward")
    assert env.reference.direction == "backward"
    np.testing.assert_array_equal(env.reference.qpos, ref.qpos[::-1])
    env.reset_to([0], [12])  # forward frame 12 = reversed row 7
    assert env.row[0] == 7
    np.testing.assert_array_equal(env.worlds.qvel[0], -ref.qvel[12])


def test_start_sampler_and_reset_to_given_states(setup):
    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(max_episode_steps=3), 2, seed=0)
    state_q = np.tile(ref.qpos[5], (2, 1))
    state_q[:, 2] += 0.01  # 1 cm higher than the reference
    state_v = np.zeros((2, hoi.nv))
    calls = []

    def sampler(n, rng):
        calls.append(n)
        return np.full(n, 5), (state_q[:n], state_v[:n])

    env.set_start_sampler(sampler)
    env.reset_to([0, 1], [5, 5], (state_q, state_v))
    np.testing.assert_allclose(env.worlds.qpos[:, 2], ref.qpos[5, 2] + 0.01)
    for _ in range(3):
        env.step(torch.zeros(2, hoi.nu))
    assert calls == [2]  # both time out at step 3 and restart from the sampler
    recs = env.pop_finished_rollouts()
    assert [r.length for r in recs] == [3, 3] and all(r.start_frame == 5 for r in recs)
    np.testing.assert_array_equal(recs[0].qpos[0], state_q[0])
    np.testing.assert_allclose(env.worlds.qpos[:, 2], ref.qpos[5, 2] + 0.01)
    with pytest.raises(InputError, match="frames"):
        env.reset_to([0, 1], [3])
    with pytest.raises(InputError, match="states"):
        env.reset_to([0], [3], (state_q, state_v))


def test_set_reference_changes_the_goal(setup):
    seq, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(), 1, seed=0)
    env.reset_to([0], [3])
    before = env.get_observations()["policy"].clone()
    moved = seq.copy()
    moved.obj.trans_m[:, 0] += 0.2
    env.set_reference(Reference.from_sequence(moved, hoi).reversed())  # either direction is accepted
    assert env.reference.direction == "forward"
    assert not torch.equal(before, env.get_observations()["policy"])
    with pytest.raises(InputError, match="frames"):
        env.set_reference(Reference.from_sequence(seq.slice(0, 10), hoi))


def test_evaluate_rollout_is_deterministic_and_covers_the_clip(setup):
    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(), 3, seed=0)

    def zero(obs):
        return torch.zeros(obs.batch_size[0], hoi.nu)

    q1, f1, t1 = env.evaluate_rollout(zero)
    q2, f2, t2 = env.evaluate_rollout(zero)
    assert not t1 and list(f1) == list(range(20)) and q1.shape == (20, hoi.nq)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(q1[0], ref.qpos[0])
    _, f3, _ = TrackingEnv(hoi, ref, EnvConfig(), 1, direction="backward").evaluate_rollout(zero, start_frame=15)
    assert list(f3) == list(range(15, -1, -1))


def test_timeout_and_termination_are_told_apart(setup):
    _, hoi, ref = setup
    env = TrackingEnv(hoi, ref, EnvConfig(max_episode_steps=4), 2, seed=0)
    low = np.tile(ref.qpos[2], (2, 1))
    low[1, 2], low[1, 3:7] = 0.15, [1, 0, 0, 0]  # world 1 lies face up on the floor (SMPL's rest orientation)
    env.reset_to([0, 1], [2, 2], (low, np.zeros((2, hoi.nv))))
    _, _, dones, extras = env.step(torch.zeros(2, hoi.nu))
    assert dones.tolist() == [0, 1] and extras["time_outs"].tolist() == [False, False]
    assert extras["log"]["/termination/root_height"] == 0.5
    for _ in range(3):
        _, _, dones, extras = env.step(torch.zeros(2, hoi.nu))
    assert dones[0] == 1 and bool(extras["time_outs"][0])
    recs = env.pop_finished_rollouts()
    assert [r.terminated for r in recs][:2] == [True, False]


def test_an_unstable_world_is_reset_alone(setup, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    _, hoi, ref = setup
    acts = [torch.zeros(N, hoi.nu)] * 3
    calm = TrackingEnv(hoi, ref, EnvConfig(), N, seed=3)
    wild = TrackingEnv(hoi, ref, EnvConfig(), N, seed=3)
    wild.worlds.qvel[2, 10] = 1e9  # blows up at the next step
    a, b = _run(calm, acts[:1]), _run(wild, acts[:1])
    assert b[0][2].tolist() == [0, 0, 1, 0] and b[0][1][2] == 0.0 and not b[0][3][2]
    for i in (0, 1, 3):
        assert torch.equal(a[0][0][i], b[0][0][i]) and a[0][1][i] == b[0][1][i]
    _, _, _, extras = wild.step(acts[0])
    assert extras["log"]["/sim/unstable_total"] == 1.0
    assert np.isfinite(wild.worlds.qvel).all() and torch.isfinite(wild.get_observations()["policy"]).all()
    bad = torch.zeros(N, hoi.nu)
    bad[0, 0] = float("nan")
    _, rew, _, extras = wild.step(bad)
    assert extras["log"]["/sim/bad_actions_total"] == 1.0 and torch.isfinite(rew).all()


def test_rejects_bad_setup(setup):
    seq, hoi, ref = setup
    with pytest.raises(InputError, match="direction"):
        TrackingEnv(hoi, ref, EnvConfig(), 1, direction="sideways")
    slow = seq.copy()
    slow.fps = 25.0
    with pytest.raises(InputError, match="fps"):
        TrackingEnv(hoi, Reference.from_sequence(slow, hoi), EnvConfig(), 1)
