"""MuJoCo humanoid-object simulation and the vectorised HOI tracking environment.

Implements the "Simulation contract" of ``docs/ARCHITECTURE.md``:

* :class:`SimConfig` / :class:`EnvConfig` (``repho_ros.sim.config``), presets ``full`` (51 joints x 3
  hinges, 153 actuators) and ``body`` (rigid hands, 63 actuators).
* :func:`build_model` -> :class:`HOIModel` (``model.py``); :func:`build_model_for` builds it for a
  sequence's object with the mean-shape skeleton.
* :func:`seq_to_qpos` / :func:`qpos_to_seq` (``retarget.py``), exact round trip.
* :class:`Reference` (``reference.py``) with ``from_sequence``, ``from_qpos``, ``reversed``.
* :class:`TrackingEnv` (``env.py``), an ``rsl_rl.env.VecEnv`` with ``set_start_sampler``,
  ``set_reference``, ``pop_finished_rollouts``, ``reset_to``, ``evaluate_rollout``.

Actions are residual exp-map PD targets around the next reference pose by default
(``EnvConfig.residual_actions``); see ``env.py``.

Additions to the contract (nothing removed or renamed): ``build_model(..., obj_name=...)`` and
``build_model_for(seq, cfg)``; ``HOIModel.obs_joints`` (observed joints: 52 for ``full``, the 22 key
bodies + 10 fingertips for ``body``); ``qpos_to_seq(..., frames=None)`` takes the template frame of
each row; ``TrackingEnv.reset()`` resets all worlds and ``TrackingEnv.rng`` is the start-sampling
generator; ``Reference.forward()``, ``Reference.row_of_frame()`` and ``Reference.with_states()`` help
callers that update frames; ``evaluate_rollout`` returns the states in visiting order with their
forward-time frames (as a RolloutRecord does). ``scenes.py`` builds small check scenes (a box held
between the palms).
"""

from __future__ import annotations

import importlib

#: Public names -> defining module (imported on first use, so ``repho_ros.sim.config`` stays light).
_EXPORTS = {
    "EnvConfig": "config",
    "RewardConfig": "config",
    "SimConfig": "config",
    "TerminationConfig": "config",
    "TrackingEnv": "env",
    "HOIModel": "model",
    "build_model": "model",
    "build_model_for": "model",
    "Reference": "reference",
    "qpos_to_seq": "retarget",
    "seq_to_qpos": "retarget",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"repho_ros.sim.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'repho_ros.sim' has no attribute {name!r}")
