"""How the two directions share the samples (``RefineConfig.direction_split``), and the budget.

Each training iteration makes one collection (``num_envs * num_steps_per_env`` samples, then a PPO
update) per trained direction. ``halves`` gives every direction one of them, so each direction gets
half of the budget. ``forward_share`` gives the forward direction the fixed share
``forward_share`` of all samples (the policy that makes the output), the backward one the rest.
``failing`` gives each collection to the direction furthest below its target
share of all samples so far; the target share is proportional to how much the direction still
fails, ``1 - mean normalised rollout length from its start frames`` (the buffer's per-frame EMA),
and at least ``min_direction_share``. A direction that has learnt its clip thus yields samples to
the one that has not, and with equal failure the split is halves again. Training ends when either
budget, ``max_samples`` or ``max_seconds`` (0: none), is spent.
"""

from __future__ import annotations

import numpy as np

DIRECTION_SPLITS = ("halves", "forward_share", "failing")


def check_direction_split(direction_split: str) -> None:
    """Raise ValueError unless ``direction_split`` is one of :data:`DIRECTION_SPLITS`."""
    if direction_split not in DIRECTION_SPLITS:
        raise ValueError(f"direction_split must be one of {DIRECTION_SPLITS}, got {direction_split!r}")


def check_split(cfg) -> None:
    """Raise ValueError unless ``RefineConfig`` ``cfg``'s ``direction_split`` and ``forward_share`` are valid."""
    check_direction_split(cfg.direction_split)
    if not 0.0 < cfg.forward_share < 1.0:
        raise ValueError(f"forward_share must lie in (0, 1), got {cfg.forward_share}")


def direction_failure(buffer, directions: tuple[str, ...]) -> dict[str, float]:
    """``{direction: 1 - mean(clip(rho, 0, 1)) over its start frames}`` in [0, 1] (1 before any report)."""
    return {d: 1.0 - float(np.mean(np.clip(buffer.rho[d][buffer.start_frames(d)], 0.0, 1.0))) for d in directions}


def collection_schedule(
    cfg, directions: tuple[str, ...], failure: dict[str, float], samples_by_direction: dict[str, int]
) -> list[str]:
    """The directions of this iteration's ``len(directions)`` collections, in order.

    Args:
        cfg: ``RefineConfig`` (``direction_split``, ``forward_share``, ``min_direction_share``, ``num_envs``,
            ``num_steps_per_env``).
        failure: :func:`direction_failure`. samples_by_direction: samples each direction collected so far.
    """
    check_direction_split(cfg.direction_split)
    if cfg.direction_split == "halves" or len(directions) < 2:
        return list(directions)
    if cfg.direction_split == "forward_share":
        share = {d: (cfg.forward_share if d == "forward" else 1.0 - cfg.forward_share) for d in directions}
    else:
        total = sum(failure[d] for d in directions)
        share = {d: (failure[d] / total if total > 0 else 1.0 / len(directions)) for d in directions}
        share = {d: max(cfg.min_direction_share, s) for d, s in share.items()}
    norm = sum(share.values())
    per = cfg.num_envs * cfg.num_steps_per_env
    done = {d: int(samples_by_direction.get(d, 0)) for d in directions}
    out = []
    for _ in directions:
        after = sum(done.values()) + per
        d = max(directions, key=lambda k: share[k] / norm * after - done[k])  # ties: the first direction
        out.append(d)
        done[d] += per
    return out


def budget_spent(cfg, samples: int, elapsed_s: float) -> bool:
    """Whether ``RefineConfig`` ``cfg``'s sample or time budget is spent after ``samples`` in ``elapsed_s``."""
    return bool((cfg.max_samples and samples >= cfg.max_samples) or (cfg.max_seconds and elapsed_s >= cfg.max_seconds))


def budget_eta_s(cfg, samples: int, elapsed_s: float) -> float:
    """Seconds until the first budget is spent, at the sample rate so far (NaN without a budget)."""
    rate = samples / max(elapsed_s, 1e-9)
    eta = []
    if cfg.max_samples:
        eta.append(max(cfg.max_samples - samples, 0) / max(rate, 1e-9))
    if cfg.max_seconds:
        eta.append(max(cfg.max_seconds - elapsed_s, 0.0))
    return float(min(eta)) if eta else float("nan")
