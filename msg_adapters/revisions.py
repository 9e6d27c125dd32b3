"""Revisions of a republished sequence namespace (live results), ROS-free.

A forward tracker republishes ``/repho/refined`` whenever its best evaluation improves: each
*revision* is a whole sequence (info, mesh, every frame, end signal) whose ``sequence_info``,
``frame_status`` and ``end_of_sequence`` carry the revision number (``msg_adapters.scene``). All
revisions share the input's frame stamps, so a reader tells them apart like this:

- per topic, messages arrive in publishing order (one reliable writer); a *run* is a stretch of a
  per-frame topic whose stamps increase, so a new revision starts where the stamp goes back;
- the ``frame_status`` runs carry the revision number; a run of another per-frame topic belongs to
  the revision whose status run started closest in (receive) time: one revision's messages go out
  within a fraction of a second, and revisions are at least one training iteration apart (a late
  subscriber's transient-local history arrives as one burst, just as close together);
- a revision is *complete* when its info, mesh and end signal arrived and every per-frame topic
  has a run of exactly one message per frame stamp.

:class:`RevisionCollector` does this bookkeeping for one namespace (live or from a bag);
:func:`keep_last_revision` rewrites a bag so that a republished namespace keeps only its last
complete revision (what ``recorder_node`` does with ``keep_revisions: last``).
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from msg_adapters import schemas
from msg_adapters.topics import FRAMES, SEQUENCE_TOPICS, split_topic, topic
from repho_ros.errors import InputError

_FRAME_SUBS = tuple(sub for sub, (_, kind) in SEQUENCE_TOPICS.items() if kind == FRAMES)


def header_stamp_ns(data: bytes, array: bool = False) -> int:
    """The ``header.stamp`` [ns] of a CDR message whose first field is a ``std_msgs/Header`` (per-frame
    topics), read without decoding the rest; ``array``: a ``MarkerArray``, whose first element's
    header is read (after the element count)."""
    offset = 8 if array else 4
    if len(data) < offset + 8:
        raise InputError("<cdr>", "message too short for a header")
    fmt = "<iI" if data[1] == 1 else ">iI"  # encapsulation: CDR little / big endian
    sec, nsec = struct.unpack_from(fmt, data, offset)
    return int(sec) * 1_000_000_000 + int(nsec)


@dataclass
class _Msg:
    index: int  # position in the input (bag order or arrival order)
    sub: str
    time_ns: int
    data: bytes | None
    stamp_ns: int = 0


@dataclass
class _Run:
    msgs: list = field(default_factory=list)

    @property
    def start_ns(self) -> int:
        return self.msgs[0].time_ns


class RevisionCollector:
    """Collects one namespace's messages and finds its complete revisions.

    Args:
        namespace: e.g. ``/repho/refined``.
        keep_data: keep the message bytes (needed by :meth:`sequence`; a bag rewrite needs indices only).
    """

    def __init__(self, namespace: str, keep_data: bool = True):
        self.namespace = namespace.rstrip("/")
        self.keep_data = keep_data
        self._latched: dict[str, list[tuple[_Msg, dict | None]]] = {
            "sequence_info": [],
            "object_mesh": [],
            "end_of_sequence": [],
        }
        self._runs: dict[str, list[_Run]] = {sub: [] for sub in _FRAME_SUBS}
        self._status_revision: dict[int, int] = {}  # message index -> revision tag
        self._count = 0

    def add(self, topic_name: str, data: bytes, time_ns: int, index: int | None = None) -> bool:
        """Add one message (in per-topic arrival order); False if it is not of this namespace."""
        split = split_topic(topic_name)
        if split is None or split[0].rstrip("/") != self.namespace:
            return False
        sub = split[1]
        idx = self._count if index is None else int(index)
        self._count += 1
        msg = _Msg(idx, sub, int(time_ns), bytes(data) if self.keep_data else None)
        if sub in self._latched:
            parsed = None
            if sub != "object_mesh":
                try:
                    parsed = json.loads(schemas.decode("std_msgs/msg/String", data, topic_name).data)
                except (InputError, ValueError):
                    parsed = None
            self._latched[sub].append((msg, parsed if isinstance(parsed, dict) else None))
            return True
        msg.stamp_ns = header_stamp_ns(data, array=sub == "markers")
        runs = self._runs[sub]
        if not runs or msg.stamp_ns <= runs[-1].msgs[-1].stamp_ns:
            runs.append(_Run())
        runs[-1].msgs.append(msg)
        if sub == "frame_status":
            decoded = schemas.decode(SEQUENCE_TOPICS[sub][0], data, topic_name)
            for status in decoded.status:
                for item in status.values:
                    if item.key == "revision":
                        self._status_revision[idx] = int(item.value)
        return True

    # ------------------------------------------------------------------ revisions
    def _tagged(self, sub: str) -> dict[int, tuple[_Msg, dict]]:
        """revision -> its last latched message of ``sub`` (info or end)."""
        out = {}
        for msg, parsed in self._latched[sub]:
            if parsed is not None and "revision" in parsed:
                out[int(parsed["revision"])] = (msg, parsed)
        return out

    def revisioned(self) -> bool:
        """True if the namespace carries revision numbers."""
        return bool(self._tagged("end_of_sequence") or self._tagged("sequence_info"))

    def _members(self, revision: int) -> list[_Msg] | None:
        """Every message of a complete ``revision`` (None if it is not complete)."""
        infos, ends = self._tagged("sequence_info"), self._tagged("end_of_sequence")
        if revision not in infos or revision not in ends or not self._latched["object_mesh"]:
            return None
        info_msg, info = infos[revision]
        num_frames = int(info.get("num_frames", 0))
        status_runs = [
            r for r in self._runs["frame_status"] if {self._status_revision.get(m.index) for m in r.msgs} == {revision}
        ]
        status_runs = [r for r in status_runs if len(r.msgs) == num_frames]
        if not num_frames or not status_runs:
            return None
        anchor = status_runs[-1]
        stamps = [m.stamp_ns for m in anchor.msgs]
        members = [
            info_msg,
            ends[revision][0],
            min((m for m, _ in self._latched["object_mesh"]), key=lambda m: abs(m.time_ns - info_msg.time_ns)),
        ]
        for sub, runs in self._runs.items():
            if not runs:
                continue  # an optional topic that is not published (markers / joint states off)
            run = anchor if sub == "frame_status" else min(runs, key=lambda r: abs(r.start_ns - anchor.start_ns))
            if [m.stamp_ns for m in run.msgs] != stamps:
                return None
            members += run.msgs
        return sorted(members, key=lambda m: m.index)

    def complete_revisions(self) -> list[int]:
        """Revision numbers that arrived complete, ascending."""
        return [r for r in sorted(self._tagged("end_of_sequence")) if self._members(r) is not None]

    def final_revision(self) -> int | None:
        """The revision whose end signal said no later revision follows (None before it arrived)."""
        finals = [r for r, (_, parsed) in self._tagged("end_of_sequence").items() if parsed.get("final", False)]
        return max(finals) if finals else None

    def member_indices(self, revision: int) -> set[int]:
        """Indices (as given to :meth:`add`) of the messages of a complete revision."""
        members = self._members(revision)
        if members is None:
            raise KeyError(revision)
        return {m.index for m in members}

    def sequence(self, revision: int):
        """The :class:`HOISequence` of a complete revision (needs ``keep_data``)."""
        from msg_adapters.stream import SequenceAssembler

        members = self._members(revision)
        if members is None:
            raise InputError(self.namespace, f"revision {revision} is not complete")
        asm = SequenceAssembler(self.namespace)
        for m in members:
            asm.add(topic(self.namespace, m.sub), m.data)
        return asm.to_sequence()


def keep_last_revision(src: str | os.PathLike, dst: str | os.PathLike) -> dict[str, int]:
    """Copy the bag ``src`` to ``dst`` keeping, of each republished namespace, only its last complete
    revision (a namespace without a complete revision is copied whole, so nothing is lost).
    Schemas, channels and their metadata are kept. Returns ``{namespace: revision kept}``."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    src, dst = Path(src), Path(dst)
    collectors: dict[str, RevisionCollector] = {}
    with open(src, "rb") as f:
        for i, (_, channel, message) in enumerate(make_reader(f).iter_messages(log_time_order=False)):
            split = split_topic(channel.topic)
            if split is not None:
                ns = split[0].rstrip("/")
                collectors.setdefault(ns, RevisionCollector(ns, keep_data=False)).add(
                    channel.topic, message.data, message.log_time, i
                )
    kept: dict[str, int] = {}
    drop: set[int] = set()
    for ns, col in collectors.items():
        complete = col.complete_revisions() if col.revisioned() else []
        if not complete:
            continue
        keep = col.member_indices(complete[-1])
        kept[ns] = complete[-1]
        drop |= {m.index for runs in col._runs.values() for r in runs for m in r.msgs} - keep
        drop |= {m.index for msgs in col._latched.values() for m, _ in msgs} - keep
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile=reader.get_header().profile, library="repho_ros")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        summary = reader.get_summary()
        for sid, schema in (summary.schemas if summary else {}).items():
            schema_ids[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
        for cid, channel in (summary.channels if summary else {}).items():
            channel_ids[cid] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0), dict(channel.metadata)
            )
        for i, (_, channel, message) in enumerate(reader.iter_messages(log_time_order=False)):
            if i in drop:
                continue
            writer.add_message(
                channel_ids[channel.id], message.log_time, message.data, message.publish_time, message.sequence
            )
        writer.finish()
    return kept


__all__ = ["RevisionCollector", "keep_last_revision", "header_stamp_ns"]
