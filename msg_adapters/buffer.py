"""Buffer exchange between the tracker nodes and the buffer node, in standard messages.

- ``/repho/buffer/reports`` (tracker -> buffer, once per training iteration):
  ``std_msgs/UInt8MultiArray`` whose ``data`` is an ``.npz`` archive and whose
  ``layout.dim[0].label`` is ``repho-records-1`` (``size`` = byte count). Arrays: the
  :func:`repho_ros.buffer.records.pack_records` keys (``direction``, ``start_frame``, ``terminated``,
  ``lengths``, ``frames``, ``qpos``, ``qvel``, ``reward``), ``meta/sender`` (direction),
  ``meta/iteration``, and the start-sampling progress of the directions the sender trains (``<d>/queue``,
  ``<d>/progress``,
  ``<d>/start_counts``, as in :meth:`AdaptiveBuffer.state_dict`), which only the sender advances.
- ``/repho/buffer/updates`` (buffer -> trackers, latched, after every report): the same npz
  encoding, label ``repho-buffer-state-1``: :meth:`AdaptiveBuffer.state_dict` plus ``meta/version``
  and ``meta/acks`` (``"forward:12,backward:11"``: the last iteration folded in per sender).
- ``/repho/buffer/probabilities`` (latched): ``std_msgs/Float64MultiArray`` with
  ``layout.dim = [("direction:forward,backward", 2, 2T), ("frame", T, T)]`` and the two start
  distributions concatenated.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from repho_ros.buffer.records import DIRECTIONS, RolloutRecord, pack_records, unpack_records
from repho_ros.errors import InputError

RECORDS_LABEL = "repho-records-1"
STATE_LABEL = "repho-buffer-state-1"
_SAMPLING_KEYS = ("queue", "progress", "start_counts")


def npz_msg(arrays: dict[str, np.ndarray], label: str) -> dict:
    """``std_msgs/UInt8MultiArray`` dict carrying ``arrays`` as an uncompressed npz archive."""
    bio = io.BytesIO()
    np.savez(bio, **{k: np.asarray(v) for k, v in arrays.items()})
    data = bio.getvalue()
    return {
        "layout": {"dim": [{"label": label, "size": len(data), "stride": len(data)}], "data_offset": 0},
        "data": data,
    }


def npz_from_msg(msg: Any, label: str, source: str) -> dict[str, np.ndarray]:
    """Arrays of an :func:`npz_msg` message; :class:`InputError` on a wrong label or bad archive."""
    dims = list(msg.layout.dim)
    got = dims[0].label if dims else "<none>"
    if got != label:
        raise InputError(source, f"payload label is {got!r}, expected {label!r}", "layout.dim[0].label")
    data = bytes(msg.data)
    if dims[0].size != len(data):
        raise InputError(source, f"payload has {len(data)} bytes, layout says {dims[0].size}", "data")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(source, f"payload is not a readable npz archive: {exc}", "data") from None


def sampling_fields(state: dict[str, np.ndarray], direction: str) -> dict[str, np.ndarray]:
    """A direction's start-sampling progress from a buffer state dict."""
    return {f"{direction}/{k}": state[f"{direction}/{k}"] for k in _SAMPLING_KEYS if f"{direction}/{k}" in state}


def report_msg(
    records: list[RolloutRecord],
    sender: str,
    iteration: int,
    local_state: dict[str, np.ndarray],
    directions: tuple[str, ...] | None = None,
) -> dict:
    """The report message of one training iteration of ``sender``, with the start-sampling progress of
    the ``directions`` it trains (default: its own)."""
    arrays = pack_records(records)
    for d in directions or (sender,):
        arrays.update(sampling_fields(local_state, d))
    arrays["meta/sender"] = np.array(sender)
    arrays["meta/iteration"] = np.array(int(iteration))
    return npz_msg(arrays, RECORDS_LABEL)


def report_from_msg(
    msg: Any, num_frames: int, source: str = "/repho/buffer/reports"
) -> tuple[str, int, list[RolloutRecord], dict]:
    """``(sender, iteration, records, sampling fields)``; frames outside [0, num_frames) raise :class:`InputError`."""
    arrays = npz_from_msg(msg, RECORDS_LABEL, source)
    for key in ("meta/sender", "meta/iteration", "lengths", "frames"):
        if key not in arrays:
            raise InputError(source, "missing array", key)
    sender = str(arrays["meta/sender"])
    if sender not in DIRECTIONS:
        raise InputError(source, f"unknown sender direction {sender!r}", "meta/sender")
    frames = np.asarray(arrays["frames"])
    if frames.size and (frames.min() < 0 or frames.max() >= num_frames):
        raise InputError(source, f"frame index {int(frames.max())} outside a {num_frames}-frame sequence", "frames")
    if int(np.asarray(arrays["lengths"]).sum()) != len(frames):
        raise InputError(source, "record lengths do not add up to the frame count", "lengths")
    records = unpack_records(arrays) if len(arrays["lengths"]) else []
    sampling = {k: v for d in DIRECTIONS for k, v in sampling_fields(arrays, d).items()}
    return sender, int(arrays["meta/iteration"]), records, sampling


def state_msg(state: dict[str, np.ndarray], version: int, acks: dict[str, int]) -> dict:
    """The buffer-state (update) message."""
    arrays = dict(state)
    arrays["meta/version"] = np.array(int(version))
    arrays["meta/acks"] = np.array(",".join(f"{d}:{i}" for d, i in sorted(acks.items())))
    return npz_msg(arrays, STATE_LABEL)


def state_from_msg(
    msg: Any, source: str = "/repho/buffer/updates"
) -> tuple[dict[str, np.ndarray], int, dict[str, int]]:
    """``(buffer state dict, version, acks)`` of an update message."""
    arrays = npz_from_msg(msg, STATE_LABEL, source)
    if "num_frames" not in arrays or "meta/version" not in arrays:
        raise InputError(source, "not a buffer state", "num_frames")
    acks = {}
    text = str(arrays.pop("meta/acks", ""))
    for item in filter(None, text.split(",")):
        d, _, i = item.partition(":")
        acks[d] = int(i)
    version = int(arrays.pop("meta/version"))
    return arrays, version, acks


def merge_shared_state(
    shared: dict[str, np.ndarray], local: dict[str, np.ndarray], direction: str
) -> dict[str, np.ndarray]:
    """The shared state with ``direction``'s own start-sampling progress kept from ``local``."""
    out = dict(shared)
    out.update(sampling_fields(local, direction))
    return out


def probabilities_msg(probs: dict[str, np.ndarray]) -> dict:
    """``std_msgs/Float64MultiArray`` dict of the per-direction start distributions."""
    dirs = [d for d in DIRECTIONS if d in probs]
    t = len(probs[dirs[0]])
    return {
        "layout": {
            "dim": [
                {"label": "direction:" + ",".join(dirs), "size": len(dirs), "stride": len(dirs) * t},
                {"label": "frame", "size": t, "stride": t},
            ],
            "data_offset": 0,
        },
        "data": [float(v) for d in dirs for v in probs[d]],
    }


def probabilities_from_msg(msg: Any, source: str = "/repho/buffer/probabilities") -> dict[str, np.ndarray]:
    dims = list(msg.layout.dim)
    if len(dims) != 2 or not dims[0].label.startswith("direction:"):
        raise InputError(source, "unexpected layout", "layout.dim")
    dirs = dims[0].label.split(":", 1)[1].split(",")
    data = np.asarray(list(msg.data), float).reshape(len(dirs), dims[1].size)
    return {d: data[i] for i, d in enumerate(dirs)}
