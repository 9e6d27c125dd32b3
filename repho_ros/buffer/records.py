"""What a rollout reports to the adaptive buffer, and a lossless flat-array packing of it.

Frame indices are always in the sequence's forward time axis, whatever the rollout direction:
a backward rollout that starts at forward frame 80 and survives 20 steps visits frames 80, 79,
..., 61. States are stored as the forward-time physical state (velocities in forward time), so a
state written by the backward policy can seed a forward rollout and vice versa.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIRECTIONS = ("forward", "backward")


@dataclass
class RolloutRecord:
    """One finished episode.

    Attributes:
        direction: ``"forward"`` or ``"backward"``.
        start_frame: forward-time index the episode was reset to.
        frames: (L,) forward-time indices of the simulated states, in visiting order
            (``frames[0] == start_frame``).
        qpos: (L, nq) simulated generalised positions at those frames (MuJoCo layout of the
            humanoid + object model).
        qvel: (L, nv) simulated velocities, forward-time sign.
        reward: (L,) per-step reward in [0, 1] (0 for the reset state).
        terminated: True if the episode ended by a failure (not a time-out or clip end).
        fidelity: optional (L,) closeness in [0, 1] of each state to the ORIGINAL input frame (not to the
            possibly updated reference the rollout tracked); the tracker fills it when kinematic updates
            are on (``repho_ros.train.fidelity``; 0 at states the buffer cannot use, see
            ``AdaptiveBuffer.fidelity_needed``). None: unknown (the buffer then uses 1).
    """

    direction: str
    start_frame: int
    frames: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    reward: np.ndarray
    terminated: bool
    fidelity: np.ndarray | None = None

    @property
    def length(self) -> int:
        """Number of simulated steps after the reset state."""
        return int(len(self.frames) - 1)


def pack_records(records: list[RolloutRecord]) -> dict[str, np.ndarray]:
    """Concatenate records into flat arrays (for messages and files).

    Returns keys ``direction`` (R,) int8 (0 fwd, 1 bwd), ``start_frame`` (R,), ``terminated`` (R,),
    ``lengths`` (R,) state counts, ``frames`` (S,), ``qpos`` (S, nq), ``qvel`` (S, nv), ``reward`` (S,),
    and ``fidelity`` (S,) when every record has one.
    """
    if not records:
        return {
            "direction": np.zeros(0, np.int8),
            "start_frame": np.zeros(0, np.int64),
            "terminated": np.zeros(0, bool),
            "lengths": np.zeros(0, np.int64),
            "frames": np.zeros(0, np.int64),
            "qpos": np.zeros((0, 0)),
            "qvel": np.zeros((0, 0)),
            "reward": np.zeros(0),
        }
    out = {
        "direction": np.array([DIRECTIONS.index(r.direction) for r in records], np.int8),
        "start_frame": np.array([r.start_frame for r in records], np.int64),
        "terminated": np.array([r.terminated for r in records], bool),
        "lengths": np.array([len(r.frames) for r in records], np.int64),
        "frames": np.concatenate([np.asarray(r.frames, np.int64) for r in records]),
        "qpos": np.concatenate([np.asarray(r.qpos, np.float64) for r in records]),
        "qvel": np.concatenate([np.asarray(r.qvel, np.float64) for r in records]),
        "reward": np.concatenate([np.asarray(r.reward, np.float64) for r in records]),
    }
    if all(r.fidelity is not None for r in records):
        out["fidelity"] = np.concatenate([np.asarray(r.fidelity, np.float64) for r in records])
    return out


def unpack_records(arrays: dict[str, np.ndarray]) -> list[RolloutRecord]:
    """Inverse of :func:`pack_records`."""
    out, pos = [], 0
    fidelity = arrays.get("fidelity")
    for i, n in enumerate(np.asarray(arrays["lengths"], np.int64)):
        sl = slice(pos, pos + int(n))
        out.append(
            RolloutRecord(
                DIRECTIONS[int(arrays["direction"][i])],
                int(arrays["start_frame"][i]),
                arrays["frames"][sl],
                arrays["qpos"][sl],
                arrays["qvel"][sl],
                arrays["reward"][sl],
                bool(arrays["terminated"][i]),
                None if fidelity is None else fidelity[sl],
            )
        )
        pos += int(n)
    return out
