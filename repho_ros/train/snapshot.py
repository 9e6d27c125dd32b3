"""The best-evaluated forward policy, kept for the refined output.

A deterministic rollout from the first frame is fragile: one update can turn an SR-F of 0.8 into 0
and the next one back (observed on the synthetic sit_stool clip). Refinement optimises one clip, so
the periodic evaluations are the objective itself, and the output should not depend on where the
budget happened to end. The refiner therefore keeps the forward actor (and the reference it tracked)
of its best periodic evaluation, and :func:`choose_refined` assembles the output from whichever of
the last policy and that snapshot covers the clip better.

Each evaluation is one draw from a policy that PPO keeps moving (on lift_box consecutive evaluations
went 0.00, 0.84, 0.29). :class:`ActorAverage` keeps an exponential moving average of the actor's weights
(Polyak averaging), which is evaluated next to the live actor and competes for the snapshot too.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class PolicySnapshot:
    """The forward actor at its best periodic evaluation.

    Attributes:
        iteration, samples: when it was taken.
        sr_f: its evaluation SR-F (ties keep the later snapshot). frames: frames that rollout covered.
        actor_state: the actor's ``state_dict`` (tensors copied).
        reference_qpos (T, nq), reference_qvel (T, nv): the forward reference it tracked then.
        averaged: True when the weights are the :class:`ActorAverage`'s, not the live actor's.
    """

    iteration: int
    samples: int
    sr_f: float
    frames: int
    actor_state: dict
    reference_qpos: np.ndarray
    reference_qvel: np.ndarray
    averaged: bool = False

    @property
    def name(self) -> str:
        """``best@<iteration>`` (``best-avg@<iteration>`` for averaged weights)."""
        return f"best{'-avg' if self.averaged else ''}@{self.iteration}"

    def not_better_than(self, evaluation: dict) -> bool:
        """Whether a new evaluation ``{"SR-F", "frames"}`` matches or beats this one (SR-F, then frames
        covered; a tie goes to the newer policy)."""
        return (float(evaluation["SR-F"]), int(evaluation["frames"])) >= (self.sr_f, self.frames)

    def beaten_by(self, evaluation: dict) -> bool:
        """Whether a new evaluation ``{"SR-F", "frames"}`` beats this one strictly (SR-F, then frames covered)."""
        return (float(evaluation["SR-F"]), int(evaluation["frames"])) > (self.sr_f, self.frames)

    def to_dict(self) -> dict:
        return dict(vars(self))

    @staticmethod
    def from_dict(state: dict | None) -> PolicySnapshot | None:
        return None if state is None else PolicySnapshot(**state)


def clone_state(module: torch.nn.Module) -> dict:
    """A copy of ``module``'s ``state_dict`` (tensors detached and cloned)."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


@contextlib.contextmanager
def weights_loaded(module: torch.nn.Module, state: dict):
    """Within the block ``module`` holds the weights ``state``; its own are restored afterwards."""
    own = clone_state(module)
    module.load_state_dict(state)
    try:
        yield module
    finally:
        module.load_state_dict(own)


def take_snapshot(
    alg, iteration: int, samples: int, evaluation: dict, reference, averaged: bool = False
) -> PolicySnapshot:
    """Snapshot ``alg``'s actor (as loaded now) after an evaluation ``{"SR-F", "frames"}`` of the forward
    ``reference``."""
    state = clone_state(alg.get_policy())
    return PolicySnapshot(
        int(iteration),
        int(samples),
        float(evaluation["SR-F"]),
        int(evaluation["frames"]),
        state,
        reference.qpos.copy(),
        reference.qvel.copy(),
        bool(averaged),
    )


class ActorAverage:
    """Exponential moving average of an actor's ``state_dict``: ``avg <- decay * avg + (1 - decay) * live``
    for floating-point tensors (weights, observation-normaliser mean/std), a copy for the others (counts).
    The first :meth:`update` copies the live weights.

    Args:
        decay: weight of the old average per update, in [0, 1); 0.9 averages over about 10 updates.
    """

    def __init__(self, decay: float):
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"average decay must be in [0, 1), got {decay}")
        self.decay = float(decay)
        self.state: dict | None = None

    def update(self, actor: torch.nn.Module) -> None:
        """Fold the actor's current weights into the average."""
        with torch.no_grad():
            if self.state is None:
                self.state = clone_state(actor)
                return
            live = actor.state_dict()
            for k, v in live.items():
                if v.dtype.is_floating_point:
                    self.state[k].mul_(self.decay).add_(v.detach(), alpha=1.0 - self.decay)
                else:
                    self.state[k].copy_(v)

    @contextlib.contextmanager
    def loaded(self, actor: torch.nn.Module):
        """Within the block ``actor`` holds the averaged weights; its own are restored afterwards."""
        if self.state is None:
            raise RuntimeError("no average yet (update it first)")
        with weights_loaded(actor, self.state):
            yield actor


def choose_refined(candidates: list[tuple[str, object, dict]]) -> tuple[str, object, dict]:
    """Pick ``(name, sequence, result)`` with the highest ``result["SR-F"]``, then ``valid_fraction``;
    ties keep the earlier candidate (list the last policy first)."""
    if not candidates:
        raise ValueError("no refined candidates")
    best = candidates[0]
    for cand in candidates[1:]:
        if (cand[2]["SR-F"], cand[2]["valid_fraction"]) > (best[2]["SR-F"], best[2]["valid_fraction"]):
            best = cand
    return best
