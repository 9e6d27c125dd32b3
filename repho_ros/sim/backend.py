"""The per-world work of a control step, chosen once per environment: compiled kernels or plain numpy.

:class:`~repho_ros.sim.env.TrackingEnv` builds one backend (:func:`make_backend`) and calls it the same
way whichever it is:

* ``targets(ref, rows, actions)``: PD targets (N, nu) [rad] of actions (N, nu) at reference rows (N,),
  grip offsets added, clipped to the actuator range (``targets.py``);
* ``sense(worlds, ids=None)`` / ``sense_into(worlds, ids, sensed)``: read worlds ``ids`` (None: all)
  into a new :class:`~repho_ros.sim.sensing.Sensed` / into those rows of ``sensed`` (kinematics, d_t,
  contacts; ``sensing.py``);
* ``outcome(ref, rows, now, prev, qvel, prev_hinge_qvel, lost)``: rewards and terminations of sensed
  ``now`` after ``prev`` at reference rows (N,), with the worlds' qvel (N, nv) and the previous step's
  hinge velocities (N, H), as an :class:`~repho_ros.sim.outcome.Outcome`; the contact-loss counters
  ``lost`` (N,) are updated in place (``outcome.py``);
* ``observations(ref, sensed, goal_rows, extra)``: clipped float32 policy (N, D) and critic
  (N, D + E) observations against the goals at rows goal_rows (G, N), the critic's extra features
  (N, E) appended (``observations.py``).

``ref`` is the :class:`~repho_ros.sim.tables.ReferenceTables` of the tracked reference.
:class:`KernelBackend` runs the compiled single-threaded kernels; :class:`NumpyBackend` the
plain-numpy code they are tested against (same results up to rounding).
"""

from __future__ import annotations

import numpy as np

from repho_ros.sim.backend_numpy import NumpyBackend
from repho_ros.sim.config import EnvConfig
from repho_ros.sim.observations import compiled_observations
from repho_ros.sim.outcome import Outcome, compiled_outcome
from repho_ros.sim.sensing import Sensed, sense
from repho_ros.sim.tables import ReferenceTables, StepParams
from repho_ros.sim.targets import compiled_targets

__all__ = ["KernelBackend", "NumpyBackend", "make_backend"]


class KernelBackend:
    """The compiled per-world kernels (numba, single-threaded), with the constants ``params``."""

    def __init__(self, params: StepParams):
        self.params = params

    def targets(self, ref: ReferenceTables, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return compiled_targets(self.params.targets, ref.targets, rows, actions)

    def sense(self, worlds, ids: np.ndarray | None = None) -> Sensed:
        return sense(worlds, self.params.sense, ids)

    def sense_into(self, worlds, ids: np.ndarray, sensed: Sensed) -> None:
        sense(worlds, self.params.sense, ids, into=sensed)

    def outcome(self, ref: ReferenceTables, rows, now: Sensed, prev: Sensed, qvel, prev_hinge_qvel, lost) -> Outcome:
        return compiled_outcome(self.params.outcome, ref.outcome, rows, now, prev, qvel, prev_hinge_qvel, lost)

    def observations(self, ref: ReferenceTables, sensed: Sensed, goal_rows: np.ndarray, extra: np.ndarray):
        return compiled_observations(self.params.obs, ref.goals, sensed, goal_rows, extra)


def make_backend(hoi, cfg: EnvConfig, kernels: bool = True) -> KernelBackend | NumpyBackend:
    """The backend of an environment of model ``hoi`` with config ``cfg``: compiled (``kernels``) or numpy."""
    params = StepParams.build(hoi, cfg, compiled=kernels)
    return KernelBackend(params) if kernels else NumpyBackend(hoi, params)
