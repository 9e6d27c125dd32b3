"""The refiner's checkpoint file: a ``torch.save``'d dict (``Refiner.state_dict()``) tagged with its format."""

from __future__ import annotations

import os
from pathlib import Path

import torch

from repho_ros.errors import InputError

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


def resolve_policy_path(path: str) -> Path:
    """``RefineConfig.init_policy`` as a file: absolute, relative to the working directory, or relative to the
    package root (where ``models/`` lives). Raises InputError naming the path when it is none of these."""
    from repho_ros.config import CONFIG_DIR

    for candidate in (Path(path), CONFIG_DIR.parent / path):
        if candidate.is_file():
            return candidate
    raise InputError(path, "pretrained policy not found (refine.init_policy; '' trains from scratch)")
