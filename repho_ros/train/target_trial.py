"""A trial of every change of the tracked targets, judged by the output's own measure.

The buffer accepts segments by scores of exploring rollouts (``buffer/targets.py``); what the refined
output needs is that the deterministic forward policy gets further. So with a trial of K evaluations
(``RefineConfig.target_trial_evaluations``), every rebuild of the tracked reference that changed the
targets is followed by K periodic evaluations. If none of them reaches as many frames as the best of
the K evaluations before the rebuild, less ``target_trial_tolerance_frames``, the targets return to
what they were, and every frame the rejected change touched is locked to its target (no segment may
change it again). Rebuilds during a trial extend it: the verdict covers them all.
"""

from __future__ import annotations

import copy


class TargetTrial:
    """The evaluations before and after each change of the tracked targets.

    Args:
        evaluations: K, evaluations after a change before it is judged (and before it, to compare with).
        tolerance_frames: how many frames less than before a change may reach and still be kept.
        tracked: the targets' state (``TrackingTargets.state_dict()``) the reference is built from now.

    The states passed in are kept as they are (``state_dict()`` gives fresh copies); frames reached are an
    evaluation's ``frames`` (``output.evaluation``: the clip length when it reached the end).
    """

    def __init__(self, evaluations: int, tolerance_frames: int, tracked: dict):
        self.evaluations, self.tolerance_frames = int(evaluations), int(tolerance_frames)
        self.tracked = tracked
        self.recent: list[int] = []  # frames reached by the last K evaluations since the last rebuild
        self.pending: dict | None = None  # {"before": int, "after": [int], "targets": state before the trial}
        self.reverts = 0

    def rebuilt(self, tracked: dict) -> None:
        """The reference was rebuilt from new targets ``tracked``; starts a trial unless one runs (which then
        waits for K more evaluations). Without an evaluation before, there is nothing to compare with."""
        if self.pending is None and self.recent:
            self.pending = {"before": max(self.recent), "after": [], "targets": self.tracked}
        elif self.pending is not None:
            self.pending["after"] = []
        self.recent = []
        self.tracked = tracked

    def reverted(self, tracked: dict) -> None:
        """The reference was rebuilt from the restored targets ``tracked``; no trial of that. The next change is
        compared with what the evaluations reached before the undone one."""
        self.tracked = tracked

    def judge(self, evaluation: dict) -> dict | None:
        """Fold in one periodic evaluation; returns the targets' state to restore when it ends a trial that
        failed, else None."""
        reached = int(evaluation["frames"])
        self.recent = (self.recent + [reached])[-self.evaluations :]
        if self.pending is None:
            return None
        self.pending["after"].append(reached)
        if len(self.pending["after"]) < self.evaluations:
            return None
        trial, self.pending = self.pending, None
        if max(trial["after"]) >= trial["before"] - self.tolerance_frames:
            return None
        self.reverts += 1
        self.recent = [trial["before"]]
        return trial["targets"]

    def state_dict(self) -> dict:
        return copy.deepcopy(
            {"tracked": self.tracked, "recent": self.recent, "pending": self.pending, "reverts": self.reverts}
        )

    def load_state_dict(self, state: dict) -> None:
        state = copy.deepcopy(state)
        self.tracked, self.recent, self.pending = state["tracked"], list(state["recent"]), state["pending"]
        self.reverts = int(state["reverts"])
