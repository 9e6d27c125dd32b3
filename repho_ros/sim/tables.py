"""The named inputs of a control step's per-world work, built once: per reference and per environment.

:class:`ReferenceTables` holds what the backends (``backend.py``) read of the tracked reference;
:class:`StepParams` the model and config constants. Both are groups of the small named containers
of the modules that use them (``targets.py``, ``sensing.py``, ``outcome.py``, ``observations.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from repho_ros.body.skeleton import KEY_BODIES
from repho_ros.sim.config import EnvConfig
from repho_ros.sim.observations import ObsParams, ObsState, goal_tables
from repho_ros.sim.outcome import OutcomeParams, OutcomeTables
from repho_ros.sim.sensing import SenseTables
from repho_ros.sim.targets import TargetParams, TargetTables

#: Object surface points used for the object-error termination (the first of the fixed sample).
NUM_TERMINATION_POINTS = 32


def termination_points(hoi) -> np.ndarray:
    """The object surface points (P, 3) [m] (template frame) of the object-error termination."""
    return hoi.obj.points_m[:NUM_TERMINATION_POINTS]


@dataclass(frozen=True)
class ReferenceTables:
    """What the backends read of the tracked reference (row t = reference row t; built once per reference).

    targets: joint rotations, hinge angles and grip offsets for the PD targets.
    outcome: the key-body, object, contact and d_t rows the rewards and terminations compare with.
    goals: the goal rows of the observation (:func:`~repho_ros.sim.observations.goal_tables`).
    """

    targets: TargetTables
    outcome: OutcomeTables
    goals: ObsState

    @classmethod
    def build(cls, reference, hoi, cfg: EnvConfig) -> ReferenceTables:
        """Of a :class:`~repho_ros.sim.reference.Reference` in the environment's direction, for model ``hoi``."""
        obs_joints = np.array(hoi.obs_joints, np.int64)
        min_sq_m2 = cfg.reward.interaction_min_sq_m2
        return cls(
            TargetTables.build(hoi, reference),
            OutcomeTables.build(reference, obs_joints, list(KEY_BODIES), min_sq_m2, termination_points(hoi)),
            goal_tables(reference, obs_joints, cfg.d_encoding_decay),
        )


class StepParams(NamedTuple):
    """The model and config constants of a control step's per-world work (one set per environment)."""

    targets: TargetParams
    sense: SenseTables
    outcome: OutcomeParams
    obs: ObsParams

    @classmethod
    def build(cls, hoi, cfg: EnvConfig, compiled: bool) -> StepParams:
        """For model ``hoi`` and config ``cfg``; ``compiled``: for the compiled kernels (else numpy)."""
        assert tuple(hoi.obs_joints[: len(KEY_BODIES)]) == tuple(KEY_BODIES)  # key bodies lead the observed joints
        return cls(
            TargetParams.build(hoi, cfg.action_scale, cfg.residual_actions),
            SenseTables(hoi, cfg.contact_force_n, compiled=compiled),
            OutcomeParams(
                cfg.reward,
                cfg.termination,
                len(KEY_BODIES),
                hoi.hinge_qvel.start,
                hoi.cfg.control_hz,
                termination_points(hoi),
            ),
            ObsParams(cfg.d_encoding_decay, cfg.obs_clip),
        )
