"""The refiner's checkpoint file: a ``torch.save``'d dict (``Refiner.state_dict()``) tagged with its format."""

from __future__ import annotations

import copy
import dataclasses
import os
from pathlib import Path

import numpy as np
import torch

from repho_ros.errors import InputError
from repho_ros.train.snapshot import PolicySnapshot

CHECKPOINT_FORMAT = "repho-refiner-1"


def write_checkpoint(path: str | os.PathLike, state: dict) -> Path:
    """Write ``state`` (a ``Refiner.state_dict()``) to ``path`` atomically; returns the path."""
    from repho_ros.fileio import atomic_write

    return atomic_write(Path(path), lambda tmp: torch.save(state, tmp))


def read_checkpoint(path: str | os.PathLike) -> dict:
    """The state dict in a file :func:`write_checkpoint` wrote. Raises InputError naming ``path`` when it
    cannot be read or is no ``CHECKPOINT_FORMAT`` checkpoint."""
    try:
        state = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:  # torch raises many types on a corrupt file
        raise InputError(path, f"cannot read checkpoint ({exc.__class__.__name__}: {exc})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise InputError(path, f"not a {CHECKPOINT_FORMAT} checkpoint")
    return state


#: ``RefineConfig.init_policy`` value naming the prior shipped in the package (:func:`shipped_prior_path`).
SHIPPED_PRIOR = "prior"


def shipped_prior_path() -> Path:
    """The pretrained tracking prior inside the package, ``repho_ros/models/prior.pt`` (``repho pretrain``; its
    manifest is ``prior.json`` beside it)."""
    return Path(__file__).resolve().parent.parent / "models" / "prior.pt"


def resolve_policy_path(path: str) -> Path:
    """``RefineConfig.init_policy`` as a file: :data:`SHIPPED_PRIOR` (the package's prior), absolute, relative to
    the working directory, or relative to the package root (where ``models/`` lives). Raises InputError naming
    the path when it is none of these."""
    from repho_ros.config import CONFIG_DIR

    if path == SHIPPED_PRIOR:
        prior = shipped_prior_path()
        if not prior.is_file():
            raise InputError(
                prior, "the shipped prior is missing (refine.init_policy 'prior'; 'none' trains from scratch)"
            )
        return prior
    for candidate in (Path(path), CONFIG_DIR.parent / path):
        if candidate.is_file():
            return candidate
    raise InputError(path, "pretrained policy not found (refine.init_policy; '' trains from scratch)")


def refiner_state(refiner) -> dict:
    """Everything an exact resume of ``refiner`` (a Refiner) needs: policies, buffer, reference, RNG
    states, curves and snapshots, as one ``torch.save``-able dict tagged ``format: CHECKPOINT_FORMAT``. Like
    torch's, it holds live tensors and arrays: copy it to keep it past further training."""
    return {
        "format": CHECKPOINT_FORMAT,
        "sequence": refiner.seq.name,
        "num_frames": refiner.seq.num_frames,
        "config": dataclasses.asdict(refiner.cfg),
        "env_config": dataclasses.asdict(refiner.env_cfg),
        "directions": refiner.directions,
        "iteration": refiner.iteration,
        "samples": refiner.samples,
        "elapsed_s": refiner.elapsed_s,
        "seed": refiner.seed,
        "samples_by_direction": dict(refiner.samples_by_direction),
        "policies": refiner.policies.state_dict(),
        "buffer": refiner.buffer.state_dict(),
        "torch_rng": refiner._torch_rng.state,
        "env_rng": {d: env.rng.bit_generator.state for d, env in refiner.envs.items()},
        "reference_qpos": refiner.reference.qpos,
        "reference_qvel": refiner.reference.qvel,
        "curves": refiner.curves.rows,
        "last_eval": refiner.last_eval,
        "last_eval_average": refiner.last_eval_average,
        "average": None if refiner.average is None else refiner.average.state,
        "best": None if refiner.best is None else refiner.best.to_dict(),
        "target_trial": None if refiner.trial is None else refiner.trial.state_dict(),
        "rest_trial": None if refiner.rest is None else refiner.rest.trial.state_dict(),
        "rest_saved": None if refiner.rest is None else refiner.rest.saved,
        "tracked_streak": refiner.tracked_streak,
    }


def restore_refiner(refiner, state: dict, weights_only: bool = False) -> None:
    """Restore :func:`refiner_state`'s output into ``refiner`` (``weights_only``: just the policies' networks)
    and restart every world. Raises InputError (source ``checkpoint``) when it does not fit that refiner."""
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise InputError("checkpoint", f"not a {CHECKPOINT_FORMAT} checkpoint")
    refiner.policies.load_state_dict(state["policies"], weights_only)
    if weights_only:
        return
    if state["num_frames"] != refiner.seq.num_frames:
        raise InputError(
            "checkpoint", f"checkpoint has {state['num_frames']} frames, sequence has {refiner.seq.num_frames}"
        )
    refiner.iteration, refiner.samples, refiner.elapsed_s = state["iteration"], state["samples"], state["elapsed_s"]
    try:
        refiner.buffer.load_state_dict(state["buffer"])
    except (ValueError, KeyError) as exc:
        raise InputError("checkpoint", f"buffer state does not fit: {exc}") from None
    refiner._target_version = refiner.buffer.target_version  # the checkpointed reference is the one built from it
    refiner.samples_by_direction.update(state.get("samples_by_direction") or {})
    refiner._torch_rng.state = state["torch_rng"].clone()
    refiner.curves.rows = list(state["curves"])
    refiner.last_eval = dict(state["last_eval"])
    refiner.last_eval_average = dict(state.get("last_eval_average") or {})
    if refiner.average is not None and state.get("average") is not None:
        refiner.average.state = {k: v.clone() for k, v in state["average"].items()}
    refiner.best = PolicySnapshot.from_dict(state.get("best"))
    refiner.tracked_streak = int(state.get("tracked_streak", 0))
    if refiner.trial is not None and state.get("target_trial") is not None:
        refiner.trial.load_state_dict(state["target_trial"])
    if refiner.rest is not None and state.get("rest_trial") is not None:
        try:
            refiner.rest.trial.load_state_dict(state["rest_trial"])
        except ValueError as exc:
            raise InputError("checkpoint", str(exc)) from None
        refiner.rest.saved = copy.deepcopy(state.get("rest_saved"))
        refiner.use_base(refiner.rest.reference(refiner), track=False)  # the reference itself follows
    if not np.array_equal(state["reference_qpos"], refiner.reference.qpos):
        refiner.track_states(state["reference_qpos"], state["reference_qvel"])
    for d, env in refiner.envs.items():
        env.rng.bit_generator.state = state["env_rng"][d]
    refiner._reset_all_worlds()
