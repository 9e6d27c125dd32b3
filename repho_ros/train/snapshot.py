"""The best-evaluated forward policy, kept for the refined output.

A deterministic rollout from the first frame is fragile: one update can turn an SR-F of 0.8 into 0
and the next one back (observed on the synthetic sit_stool clip). Refinement optimises one clip, so
the periodic evaluations are the objective itself, and the output should not depend on where the
budget happened to end. The refiner therefore keeps the forward actor (and the reference it tracked)
of its best periodic evaluation, and :func:`choose_refined` assembles the output from whichever of
the last policy and that snapshot covers the clip better.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PolicySnapshot:
    """The forward actor at its best periodic evaluation.

    Attributes:
        iteration, samples: when it was taken.
        sr_f: its evaluation SR-F (ties keep the later snapshot). frames: frames that rollout covered.
        actor_state: the actor's ``state_dict`` (tensors copied).
        reference_qpos (T, nq), reference_qvel (T, nv): the forward reference it tracked then.
    """

    iteration: int
    samples: int
    sr_f: float
    frames: int
    actor_state: dict
    reference_qpos: np.ndarray
    reference_qvel: np.ndarray

    def not_better_than(self, evaluation: dict) -> bool:
        """Whether a new evaluation ``{"SR-F", "frames"}`` matches or beats this one (SR-F, then frames
        covered; a tie goes to the newer policy)."""
        return (float(evaluation["SR-F"]), int(evaluation["frames"])) >= (self.sr_f, self.frames)

    def to_dict(self) -> dict:
        return dict(vars(self))

    @staticmethod
    def from_dict(state: dict | None) -> "PolicySnapshot | None":
        return None if state is None else PolicySnapshot(**state)


def take_snapshot(alg, iteration: int, samples: int, evaluation: dict, reference) -> PolicySnapshot:
    """Snapshot ``alg``'s actor after an evaluation ``{"SR-F", "frames"}`` of the forward ``reference``."""
    state = {k: v.detach().clone() for k, v in alg.get_policy().state_dict().items()}
    return PolicySnapshot(int(iteration), int(samples), float(evaluation["SR-F"]), int(evaluation["frames"]), state,
                          reference.qpos.copy(), reference.qvel.copy())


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
