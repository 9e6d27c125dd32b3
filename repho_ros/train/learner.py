"""One rsl_rl PPO learner and the collect/update step for one environment."""

from __future__ import annotations

import contextlib
import copy
import io
import time

import numpy as np
import torch

from repho_ros.train.config import PPOConfig


def rsl_rl_train_cfg(ppo: PPOConfig, num_steps_per_env: int) -> dict:
    """The dict rsl_rl's ``PPO.construct_algorithm`` expects."""
    dist = {
        "class_name": "rsl_rl.modules.distribution:GaussianDistribution",
        "init_std": ppo.init_std,
        "std_type": "scalar",
        "std_range": (ppo.std_min, 1.0e3),
        "learn_std": ppo.learn_std,
    }
    model = {
        "class_name": "rsl_rl.models.MLPModel",
        "activation": ppo.activation,
        "obs_normalization": ppo.obs_normalization,
    }
    return {
        "num_steps_per_env": num_steps_per_env,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {**model, "hidden_dims": list(ppo.actor_hidden_dims), "distribution_cfg": dist},
        "critic": {**model, "hidden_dims": list(ppo.critic_hidden_dims)},
        "algorithm": {
            "class_name": "rsl_rl.algorithms.PPO",
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "clip_param": ppo.clip_param,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
            "value_loss_coef": ppo.value_loss_coef,
            "entropy_coef": ppo.entropy_coef,
            "learning_rate": ppo.learning_rate,
            "max_grad_norm": ppo.max_grad_norm,
            "schedule": ppo.schedule,
            "desired_kl": ppo.desired_kl,
        },
        "multi_gpu": None,
    }


def build_ppo(env, ppo: PPOConfig, num_steps_per_env: int):
    """Construct an rsl_rl PPO for ``env`` (obs groups ``policy`` -> actor, ``critic`` -> critic)."""
    from rsl_rl.algorithms import PPO

    cfg = rsl_rl_train_cfg(ppo, num_steps_per_env)
    obs = env.get_observations()
    with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the model structure
        alg = PPO.construct_algorithm(obs, env, copy.deepcopy(cfg), "cpu")
    return alg


def collect_and_update(
    alg, env, obs, num_steps: int, update_threads: int = 2, collect_threads: int = 1
) -> tuple[object, dict]:
    """One PPO iteration on ``env`` starting from observations ``obs``.

    Collection runs torch on ``collect_threads`` (the policy forward runs between physics steps, not
    during them); the update uses ``update_threads``.

    Returns the last observations and stats: ``mean_reward`` (per step), ``collect_s``, ``learn_s``,
    ``losses`` (rsl_rl's dict), ``action_std``.
    """
    t0 = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(max(1, collect_threads))
    alg.train_mode()
    rewards = []
    with torch.inference_mode():
        for _ in range(num_steps):
            actions = alg.act(obs)
            obs, rew, dones, extras = env.step(actions)
            alg.process_env_step(obs, rew, dones, extras)
            rewards.append(float(rew.mean()))
        alg.compute_returns(obs)
    t1 = time.perf_counter()
    torch.set_num_threads(max(1, update_threads))
    losses = alg.update()
    torch.set_num_threads(threads)
    t2 = time.perf_counter()
    std = alg.get_policy().output_std
    return obs, {
        "mean_reward": float(np.mean(rewards)),
        "collect_s": t1 - t0,
        "learn_s": t2 - t1,
        "losses": {k: float(v) for k, v in losses.items() if v is not None},
        "action_std": float(torch.as_tensor(std).detach().mean()),
        "learning_rate": float(alg.learning_rate),
    }


def deterministic_policy(alg):
    """``obs -> actions`` using the actor's mean (no sampling, no normaliser updates)."""
    actor = alg.get_policy()

    def act(obs):
        actor.eval()
        with torch.inference_mode():
            return actor(obs)

    return act
