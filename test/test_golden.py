"""Pinned numbers of a short ``test``-preset run: a refactor that changes behaviour changes them.

The values were recorded from this code on this machine (seed 7, 256 samples, body preset). A change
of the algorithm, the environment's arithmetic or the order of random draws moves them; a pure
refactor does not. Tolerances allow for float re-association from thread counts, nothing more.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from repho_ros.sim.config import EnvConfig, SimConfig
from repho_ros.sim.env import TrackingEnv
from repho_ros.sim.model import build_model_for
from repho_ros.sim.reference import Reference
from repho_ros.train.config import load_refine_config
from repho_ros.train.refiner import Refiner
from test.fixtures import standing_box_sequence

# ablation -> (iterations, sum |policy weights|, sum |refined root trans| [m], sum |refined object trans| [m])
PINNED = {
    "naive": (8, 1865.5394753266223, 46.89460474121644, 29.996953885142723),
    "full": (4, 3476.142964566338, 46.617627898861954, 29.996953885123762),
}


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(40)


@pytest.mark.parametrize("ablation", sorted(PINNED))
def test_short_refine_run_gives_the_pinned_numbers(seq, ablation):
    cfg, env_cfg = load_refine_config("test", ablation=ablation, overrides={"refine": {"max_samples": 4 * 64}})
    env_cfg.sim.preset = "body"
    env_cfg.num_threads = 1
    r = Refiner(seq, cfg, env_cfg, seed=7)
    r.run()
    out, res = r.refine_sequence()
    weights = sum(float(v.double().abs().sum()) for alg in r.policies for v in alg.get_policy().state_dict().values())
    iterations, w, trans, obj = PINNED[ablation]
    assert (r.iteration, r.samples) == (iterations, 256)
    assert weights == pytest.approx(w, rel=1e-6)
    assert float(np.abs(out.human.trans_m).sum()) == pytest.approx(trans, rel=1e-7)
    assert float(np.abs(out.obj.trans_m).sum()) == pytest.approx(obj, rel=1e-7)
    assert res["SR-F"] == 1.0 and int(out.valid.sum()) == 40


@pytest.mark.parametrize("kernels", [True, False])
def test_environment_rollout_gives_the_pinned_numbers(seq, kernels):
    hoi = build_model_for(seq, SimConfig(preset="body"))
    env = TrackingEnv(hoi, Reference.from_sequence(seq, hoi), EnvConfig(), 4, seed=2, kernels=kernels)
    g = torch.Generator().manual_seed(1)
    reward_sum, obs_sum, dones = 0.0, 0.0, 0
    for _ in range(30):  # through resets at the clip end
        obs, rew, done, _ = env.step(0.3 * torch.randn(4, hoi.nu, generator=g))
        reward_sum += float(rew.double().sum())
        obs_sum += float(obs["critic"].double().abs().sum())
        dones += int(done.sum())
    assert (reward_sum, obs_sum, dones) == pytest.approx(GOLDEN_ROLLOUT, rel=1e-5)


# (sum of rewards, sum |critic obs|, episodes ended) over 30 steps of 4 worlds
GOLDEN_ROLLOUT = (91.77745008468628, 60662.31452355103, 4)
