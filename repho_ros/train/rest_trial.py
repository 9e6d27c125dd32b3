"""Where a resting object lies before it is picked up: a second reading of the input, judged by the evaluations.

A reconstruction moves a resting box by its depth error, tens of centimetres, while the person walks up
to it (nothing touches it; in the simulation nothing moves it). The clean-up keeps the resting run's own
poses, an estimate over many frames (``SimConfig.carry_rest_in_place`` off). The other reading puts the
object where the hands pick it up (and, after a put-down, where they put it down): the clean-up with
``carry_rest_in_place`` on. Which one the hands can work with is not known from the poses alone: on the
generator's clips the larger move is closer to the ground truth on some clips and farther on others.

The simulation decides. When the periodic evaluations (the deterministic forward rollout from frame 0)
are stuck, ``stuck_evaluations`` of them in a row failing within ``window_frames`` of a run the other
reading changes (by at least ``RefineConfig.rest_min_move_m``), each ended by a hand-object rule
(``RefineConfig.rest_stuck_rules``), and none getting ``gain_frames`` further than another, the refiner
tracks and starts from the other reading over that run. Unless at least half of the next
``trial_evaluations`` get ``gain_frames`` further than the stuck ones did, it returns to the first
reading, and that run is not tried again. With ``RefineConfig.rest_undo_restores_policies`` the
policies (and the averaged actor) go back to what they were when the trial began, so what was learnt on
the reading that did not help is dropped with it; the samples the trial took stay spent.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from repho_ros.sim.rigid_hold import true_spells
from repho_ros.sim.termination import RULES


def pick_up_reading(seq, hoi):
    """The input's :class:`~repho_ros.sim.reference.Reference` with the resting object where it is picked up
    and put down (the clean-up with ``carry_rest_in_place``), for the HOIModel ``hoi`` built for ``seq``."""
    from repho_ros.sim import Reference

    kept = hoi.cfg
    hoi.cfg = dataclasses.replace(kept, carry_rest_in_place=True)
    try:
        return Reference.from_sequence(seq, hoi)
    finally:
        hoi.cfg = kept


def differing_runs(
    first_qpos: np.ndarray, other_qpos: np.ndarray, object_column: int, min_move_m: float
) -> list[tuple[int, int]]:
    """[start, end) frame runs where the object positions of two readings (T, nq) differ by more than 1 mm,
    kept if they differ somewhere in the run by at least ``min_move_m`` [m]."""
    o = object_column
    move = np.linalg.norm(first_qpos[:, o : o + 3] - other_qpos[:, o : o + 3], axis=1)
    return [(a, b) for a, b in true_spells(move > 1e-3) if move[a:b].max() >= min_move_m]


def spliced_reading(hoi, first, other, runs: list[tuple[int, int]], fps: float):
    """The Reference ``first`` with the states, velocities and grip of ``other`` over ``runs``."""
    from repho_ros.sim import Reference

    qpos, qvel, grip = first.qpos.copy(), first.qvel.copy(), first.grip.copy()
    for a, b in runs:
        qpos[a:b], qvel[a:b], grip[a:b] = other.qpos[a:b], other.qvel[a:b], other.grip[a:b]
    return Reference.from_qpos(hoi, qpos, qvel, fps, grip)


class RestTrial:
    """Which runs use the other reading, from the periodic evaluations.

    Args:
        runs: [start, end) frame runs where the other reading differs (:func:`differing_runs`).
        stuck_evaluations: evaluations in a row that must fail near one untried run without progress.
        trial_evaluations: evaluations after a switch before it is judged.
        window_frames: how far outside a run a failure frame may lie and still be near it [frames].
        gain_frames: how much further than the stuck evaluations the trial must get, and the spread of
            frames reached that still counts as stuck [frames].
        stuck_rules: termination rules (``sim.termination.RULES``) of which every stuck evaluation must
            have failed by at least one; empty = any rule.

    Evaluations are ``output.evaluation`` dicts: ``frames`` reached, ``last_frame``, ``terminated`` and
    ``failed_by`` (comma-separated rules; without it an evaluation counts as failing by ``stuck_rules``).
    """

    def __init__(
        self,
        runs: list[tuple[int, int]],
        stuck_evaluations: int,
        trial_evaluations: int,
        window_frames: int,
        gain_frames: int,
        stuck_rules: tuple[str, ...] = (),
    ):
        self.runs = [(int(a), int(b)) for a, b in runs]
        self.stuck_evaluations, self.trial_evaluations = int(stuck_evaluations), int(trial_evaluations)
        self.window_frames, self.gain_frames = int(window_frames), int(gain_frames)
        self.stuck_rules = frozenset(stuck_rules)
        unknown = sorted(self.stuck_rules - set(RULES))
        if unknown:
            raise ValueError(f"unknown termination rules {unknown} in rest_stuck_rules (known: {', '.join(RULES)})")
        self.kept: list[int] = []  # runs that use the other reading for good
        self.tried: list[int] = []  # runs whose trial failed
        self.history: list[tuple[int, int, bool]] = []  # (frames, last_frame, stuck-like failure), the latest ones
        self.pending: dict | None = None  # {"run": i, "stuck": frames reached before, "after": [frames]}

    def active(self) -> list[tuple[int, int]]:
        """The runs that use the other reading now (kept, and the one on trial)."""
        on = self.kept + ([self.pending["run"]] if self.pending is not None else [])
        return [self.runs[i] for i in sorted(on)]

    def describe(self) -> str:
        """The runs' states for the progress line, e.g. ``f0-59 kept, f232-281 trial`` ('' before any)."""
        state = {i: "kept" for i in self.kept} | {i: "undone" for i in self.tried}
        if self.pending is not None:
            state[self.pending["run"]] = "trial"
        return ", ".join(f"f{self.runs[i][0]}-{self.runs[i][1] - 1} {state[i]}" for i in sorted(state))

    def _near_run(self, last_frame: int) -> int | None:
        for i, (a, b) in enumerate(self.runs):
            if i in self.kept or i in self.tried:
                continue
            if a - self.window_frames <= last_frame <= b - 1 + self.window_frames:
                return i
        return None

    def _stuck_failure(self, evaluation: dict) -> bool:
        """True when ``evaluation`` ended by a termination and, with ``stuck_rules``, by one of them."""
        if not evaluation["terminated"]:
            return False
        if not self.stuck_rules or "failed_by" not in evaluation:
            return True
        return bool(self.stuck_rules & set(str(evaluation["failed_by"]).split(",")))

    def judge(self, evaluation: dict) -> bool:
        """Fold in one evaluation; returns True when the runs that use the other reading changed."""
        reached = int(evaluation["frames"])
        if self.pending is not None:
            self.pending["after"].append(reached)
            if len(self.pending["after"]) < self.trial_evaluations:
                return False
            trial, self.pending = self.pending, None
            need = (self.trial_evaluations + 1) // 2  # at least half of them, so one lucky rollout is not enough
            if sorted(trial["after"], reverse=True)[need - 1] >= trial["stuck"] + self.gain_frames:
                self.kept.append(trial["run"])
                return False
            self.tried.append(trial["run"])
            return True
        self.history = (self.history + [(reached, int(evaluation["last_frame"]), self._stuck_failure(evaluation))])[
            -self.stuck_evaluations :
        ]
        if len(self.history) < self.stuck_evaluations or not all(t for _, _, t in self.history):
            return False
        frames = [f for f, _, _ in self.history]
        if max(frames) - min(frames) >= self.gain_frames:
            return False
        near = {self._near_run(last) for _, last, _ in self.history}
        if len(near) != 1 or None in near:
            return False
        self.pending = {"run": near.pop(), "stuck": max(frames), "after": []}
        self.history = []
        return True

    def state_dict(self) -> dict:
        return copy.deepcopy(
            {
                "runs": self.runs,
                "kept": self.kept,
                "tried": self.tried,
                "history": self.history,
                "pending": self.pending,
            }
        )

    def load_state_dict(self, state: dict) -> None:
        state = copy.deepcopy(state)
        if [tuple(r) for r in state["runs"]] != self.runs:
            raise ValueError(f"rest trial runs {state['runs']} differ from this input's {self.runs}")
        self.kept, self.tried, self.pending = list(state["kept"]), list(state["tried"]), state["pending"]
        self.history = [tuple(h) for h in state["history"]]


class RestReadings:
    """The other reading of a refiner's input and the trial of its runs (``RefineConfig.rest_trial``).

    Attributes:
        other: the Reference of the other reading (:func:`pick_up_reading`).
        trial: the :class:`RestTrial` over the runs where it differs from the input's by ``rest_min_move_m``.
    """

    def __init__(self, other, trial: RestTrial):
        self.other, self.trial = other, trial
        self.saved: dict | None = None  # {"policies", "average"} from the start of the trial on, if kept for an undo

    def judge(self, refiner, evaluation: dict) -> None:
        """Fold ``evaluation`` into the trial and, where the runs that use the other reading change, switch
        ``refiner`` (a Refiner) to the new reading: saving its policies as a trial starts, restoring them as
        it is undone (``RefineConfig.rest_undo_restores_policies``)."""
        changed = self.trial.judge(evaluation)
        starts = changed and self.trial.pending is not None
        if starts and refiner.cfg.rest_undo_restores_policies:
            average = refiner.average.state if refiner.average is not None else None
            self.saved = copy.deepcopy({"policies": refiner.policies.state_dict(), "average": average})
        elif changed and self.saved is not None:  # undone
            refiner.policies.load_state_dict(self.saved["policies"])
            if self.saved["average"] is not None:
                refiner.average.state = self.saved["average"]
        if self.trial.pending is None:  # kept, undone or none on trial: the saved policies are done with
            self.saved = None
        if changed:
            refiner.use_base(self.reference(refiner))

    @classmethod
    def build(cls, refiner) -> RestReadings:
        cfg, hoi = refiner.cfg, refiner.hoi_model
        other = pick_up_reading(refiner.seq, hoi)
        runs = differing_runs(refiner.input_reference.qpos, other.qpos, hoi.obj_qpos.start, cfg.rest_min_move_m)
        trial = RestTrial(
            runs,
            cfg.rest_stuck_evaluations,
            cfg.rest_trial_evaluations,
            cfg.rest_window_frames,
            cfg.rest_gain_frames,
            tuple(cfg.rest_stuck_rules),
        )
        return cls(other, trial)

    def reference(self, refiner):
        """The refiner's input with the other reading over the active runs (the input itself if none)."""
        runs = self.trial.active()
        if not runs:
            return refiner.input_reference
        return spliced_reading(refiner.hoi_model, refiner.input_reference, self.other, runs, refiner.seq.fps)
