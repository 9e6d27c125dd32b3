"""The PPO learners of a refiner's trained directions: one per direction, or one shared by both.

With ``dual = shared`` and two directions, one rsl_rl PPO collects in each direction's environment in
turn and is saved once, under the name ``shared``; otherwise every direction has its own, saved under
the direction's name. Callers ask :meth:`Policies.for_direction` and never need to know which it is.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch

from repho_ros.errors import InputError
from repho_ros.train.config import PPOConfig
from repho_ros.train.learner import build_ppo

SHARED = "shared"


class Policies:
    """The rsl_rl PPO learners (actor, critic, optimiser each) of the trained directions.

    Args:
        envs: direction -> ``TrackingEnv``, in training order; a shared learner is built for the first
            one's observation and action sizes (both directions have the same).
        ppo: PPO settings.
        num_steps_per_env: steps per collection (the length of each learner's rollout storage).
        shared: one learner for all directions (ignored with a single direction).
    """

    def __init__(self, envs: dict, ppo: PPOConfig, num_steps_per_env: int, shared: bool):
        directions = list(envs)
        self.shared = bool(shared) and len(directions) > 1
        if self.shared:
            alg = build_ppo(envs[directions[0]], ppo, num_steps_per_env)
            self._by_name = {SHARED: alg}
            self._by_direction = dict.fromkeys(directions, alg)
        else:
            self._by_name = {d: build_ppo(envs[d], ppo, num_steps_per_env) for d in directions}
            self._by_direction = dict(self._by_name)

    def for_direction(self, direction: str):
        """The PPO learner that acts and learns in ``direction``."""
        return self._by_direction[direction]

    def actor(self, direction: str) -> torch.nn.Module:
        """``direction``'s actor network (rsl_rl's ``MLPModel``: observations -> mean actions)."""
        return self._by_direction[direction].get_policy()

    @property
    def names(self) -> list[str]:
        """The distinct learners' names: ``["shared"]`` or the directions, as in :meth:`state_dict`."""
        return list(self._by_name)

    def items(self) -> Iterator[tuple[str, object]]:
        """``(name, learner)`` for each distinct learner."""
        return iter(self._by_name.items())

    def __iter__(self) -> Iterator[object]:
        """The distinct learners (one when shared)."""
        return iter(self._by_name.values())

    def __len__(self) -> int:
        return len(self._by_name)

    def state_dict(self) -> dict[str, dict]:
        """``{name: rsl_rl PPO.save()}`` (actor, critic and optimiser state) per distinct learner."""
        return {name: alg.save() for name, alg in self._by_name.items()}

    def load_state_dict(self, state: dict[str, dict], weights_only: bool = False) -> None:
        """Load :meth:`state_dict`'s output, also one written with the other layout: a learner missing
        from ``state`` takes ``forward``'s, else ``shared``'s, else the first one there (a one-direction
        pretrained policy starts both directions). ``weights_only``: actor and critic, not the optimiser.
        Raises InputError (source ``policies``) when the networks do not fit (other sizes)."""
        if not state:
            raise InputError("policies", "the checkpoint holds no policy")
        load_cfg = {"actor": True, "critic": True, "optimizer": not weights_only}
        for name, alg in self._by_name.items():
            src = state.get(name) or state.get("forward") or state.get(SHARED) or next(iter(state.values()))
            try:
                alg.load(src, load_cfg, strict=True)
            except RuntimeError as exc:
                raise InputError("policies", f"policy does not fit this sequence's model: {exc}") from None
