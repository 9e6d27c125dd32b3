"""The named inputs of a control step's per-world work, built once: per reference and per environment.

:class:`ReferenceTables` holds what the backends (``backend.py``) read of the tracked reference;
:class:`StepParams` the model and config constants. Both are groups of the small named containers
of the modules that use them (``targets.py``, ``sensing.py``, ``outcome.py``, ``observations.py``);
the reference's arrays are contiguous, so the compiled kernels see one layout whatever the
reference's views.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from repho_ros.body.skeleton import KEY_BODIES
from repho_ros.sim import rewards, termination
from repho_ros.sim.config import EnvConfig
from repho_ros.sim.kinematics import object_points_world
from repho_ros.sim.observations import ObsParams, ObsState, encode_d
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
    goals: the goal rows of the observation.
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
            target_tables(reference, hoi),
            outcome_tables(reference, obs_joints, list(KEY_BODIES), min_sq_m2, termination_points(hoi)),
            goal_tables(reference, obs_joints, cfg.d_encoding_decay),
        )


def target_tables(reference, hoi) -> TargetTables:
    """The PD-target side of ``reference`` for model ``hoi`` (its hinges, their rotations, its grip)."""
    hinge = np.ascontiguousarray(reference.qpos[:, hoi.hinge_qpos])
    joint_rot = hoi.hinge_map.hinges_to_matrices(hinge)
    grip = np.ascontiguousarray(reference.grip)
    return TargetTables(joint_rot, hinge, hoi.hinge_map.matrices_to_hinges(joint_rot), grip, bool(np.any(grip)))


def outcome_tables(
    reference, obs_joints: np.ndarray, key_bodies: list, min_sq_m2: float, term_points_m: np.ndarray
) -> OutcomeTables:
    """The reward and termination side of ``reference``: its key bodies, object, contacts and d_t of
    the observed joints (weights with ``min_sq_m2`` = RewardConfig.interaction_min_sq_m2), and the
    termination points (P, 3) [m] posed by its object."""
    r = reference
    d = r.d[:, obs_joints]
    w, den = termination.reference_terms(d, min_sq_m2)
    obj = tuple(np.ascontiguousarray(a) for a in (r.obj_pos, r.obj_rot, r.obj_linvel, r.obj_angvel))
    return OutcomeTables(
        r.body_pos[:, key_bodies],
        r.body_rot[:, key_bodies],
        r.body_linvel[:, key_bodies],
        r.body_angvel[:, key_bodies],
        *obj,
        np.ascontiguousarray(r.c),
        np.ascontiguousarray(r.hand_dist),
        d,
        rewards.interaction_weights(d, min_sq_m2),
        den,
        object_points_world(term_points_m, r.obj_pos, r.obj_rot),
    )


def goal_tables(reference, obs_joints: np.ndarray, decay: float) -> ObsState:
    """The goal side of the observation of ``reference``: rotations as their first two columns
    (T, J, 3, 2) / (T, 3, 2) (all the observation reads of them), d encoded with ``decay`` [1/m]."""
    r = reference
    return ObsState(
        r.body_pos[:, obs_joints],
        np.ascontiguousarray(r.body_rot[:, obs_joints][..., :2]),
        np.ascontiguousarray(r.obj_pos),
        np.ascontiguousarray(r.obj_rot[..., :2]),
        encode_d(r.d[:, obs_joints], decay),
        np.ascontiguousarray(r.c),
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
