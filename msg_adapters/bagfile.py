"""MCAP bags the way rosbag2 writes them, and HOI sequences in and out of bags (ROS-free).

Writer layout (what ``ros2 bag record -s mcap`` produces): header profile ``ros2``; one schema per
type, name ``pkg/msg/Type``, encoding ``ros2msg``, data = the concatenated ``.msg`` definitions
(:func:`msg_adapters.schemas.message_definition`); one channel per topic, message encoding ``cdr``,
metadata ``offered_qos_profiles`` (rosbag2 v9 YAML with string policies) and ``topic_type_hash``;
message ``log_time`` = receive time, ``publish_time`` = send time [ns]; zstd-compressed chunks.

Readers: :func:`read_messages` (raw), :func:`read_sequences` (every sequence namespace in a bag
rebuilt into a :class:`HOISequence`), :func:`read_bag_sequence`, :func:`bag_info`; crashed recordings:
:mod:`msg_adapters.bag_recovery`. Bad bags raise one
:class:`~repho_ros.errors.InputError` naming the file (and topic).
"""

from __future__ import annotations

import os
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from msg_adapters import schemas
from msg_adapters.stream import SequenceAssembler, SequenceEncoder
from msg_adapters.topics import FRAMES, LATCHED, SEQUENCE_TOPICS, split_topic
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write

#: rmw's "infinite" duration as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}


def qos_profile_dict(
    reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last", depth: int = 10
) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) serialises it."""
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


def qos_yaml(profiles: list[dict]) -> str:
    """The ``offered_qos_profiles`` metadata string."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False)


def sequence_qos(kind: str, num_frames: int) -> dict:
    """Offered QoS of a sequence-namespace topic (see ``msg_adapters.topics``)."""
    if kind == LATCHED:
        return qos_profile_dict(durability="transient_local", depth=1)
    if kind == FRAMES:
        return qos_profile_dict(durability="transient_local", depth=max(1, num_frames))
    return qos_profile_dict(history="keep_all", depth=0)


class BagWriter:
    """Streaming rosbag2-style MCAP writer.

    Args:
        output: file path or binary stream.
        chunk_size: bytes per chunk (smaller = less held in memory before it reaches the file).
        exclusive: a path must not exist yet (InputError otherwise; it is never truncated).
    """

    def __init__(
        self,
        output: str | os.PathLike | IO[bytes],
        chunk_size: int = 256 * 1024,
        compression: CompressionType = CompressionType.ZSTD,
        exclusive: bool = False,
    ):
        self._own = not hasattr(output, "write")
        if self._own:
            try:  # exclusive: never truncate an existing file (a crashed recording's only copy)
                self._stream = open(output, "xb" if exclusive else "wb")
            except FileExistsError:
                raise InputError(output, "already exists; not overwritten") from None
            except OSError as exc:
                raise InputError(output, f"cannot write ({exc.strerror})") from None
        else:
            self._stream = output
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile="ros2", library="repho_ros")
        self._stream.flush()  # the header reaches the file now: even a recorder killed at once leaves a readable .part
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.message_count = 0
        self._finished = False

    def add_topic(
        self, topic: str, type_name: str, qos_profiles: list[dict] | None = None, type_hash: str | None = None
    ) -> int:
        """Register ``topic`` (once); returns its channel id."""
        if topic in self._channels:
            return self._channels[topic]
        name = schemas.full_type(type_name)
        if name not in self._schemas:
            self._schemas[name] = self._writer.register_schema(
                name, "ros2msg", schemas.message_definition(name).encode()
            )
        meta = {
            "offered_qos_profiles": qos_yaml(qos_profiles or []),
            "topic_type_hash": schemas.type_hash(name) if type_hash is None else type_hash,
        }
        self._channels[topic] = self._writer.register_channel(topic, "cdr", self._schemas[name], meta)
        return self._channels[topic]

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None, sequence: int = 0
    ) -> None:
        """Append one message's CDR bytes to a registered topic."""
        self._writer.add_message(
            self._channels[topic],
            int(log_time_ns),
            bytes(data),
            int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence,
        )
        self.message_count += 1

    def flush(self) -> None:
        """Write the current chunk and flush the file (bounded loss if the process dies)."""
        self._writer.flush()
        self._stream.flush()

    def finish(self) -> None:
        """Write the summary and footer and close the file (idempotent)."""
        if self._finished:
            return
        self._finished = True
        self._writer.finish()
        if self._own:
            self._stream.close()
        else:
            self._stream.flush()


def write_sequence_bag(
    path: str | os.PathLike, sequences: dict[str, HOISequence], start_stamp_ns: int, with_markers: bool = False
) -> Path:
    """Write sequences (``{namespace: seq}``) as one bag, atomically; log time = message stamp.

    Per namespace: info, mesh, per-frame messages, end signal (``msg_adapters.topics``).
    """
    path = Path(path)
    if path.suffix != ".mcap":
        path = path.with_name(path.name + ".mcap")

    def write(tmp: Path) -> None:
        writer = BagWriter(tmp)
        try:
            for ns, seq in sequences.items():
                enc = SequenceEncoder(seq.validate(ns), ns, start_stamp_ns, with_markers=with_markers)
                for msg in enc.all_messages():
                    if not writer.has_topic(msg.topic):
                        sub = split_topic(msg.topic)[1]
                        writer.add_topic(msg.topic, msg.type, [sequence_qos(SEQUENCE_TOPICS[sub][1], seq.num_frames)])
                    writer.write(msg.topic, msg.data, msg.stamp_ns)
        finally:
            writer.finish()

    return atomic_write(path, write)


@dataclass
class RawMessage:
    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    schema_text: str


_MAGIC = b"\x89MCAP0\r\n"
_ERRORS = (McapError, ValueError, EOFError, struct.error, OSError, KeyError, IndexError)


def _open_error(path: Path, exc: Exception) -> InputError:
    return InputError(path, f"corrupt or truncated MCAP file ({exc.__class__.__name__}: {exc})")


def _is_codec_error(exc: Exception) -> bool:
    """Decompression errors of garbled chunks come in library-specific types."""
    return exc.__class__.__module__.split(".")[0] in ("zstandard", "zstd", "lz4", "mcap")


def _check_path(path: Path) -> None:
    if path.is_dir():
        raise InputError(path, "is a folder, expected an MCAP file (.mcap); rosbag2 folders hold one: pass that file")
    if not path.is_file():
        raise InputError(path, "bag file not found")


def is_complete(path: str | os.PathLike) -> bool:
    """True if the MCAP file was finished (it ends with the footer's magic); a crashed recording's
    ``.part`` is not, and is read by :func:`read_messages` up to its last complete chunk."""
    path = Path(path)
    _check_path(path)
    with open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        if size < 2 * len(_MAGIC):
            return False
        f.seek(size - len(_MAGIC))
        return f.read(len(_MAGIC)) == _MAGIC


def _raw(path: Path, schema, channel, message) -> RawMessage:
    if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
        raise InputError(
            path,
            f"not a ros2msg/cdr channel (schema encoding {getattr(schema, 'encoding', None)!r}, "
            f"message encoding {channel.message_encoding!r})",
            channel.topic,
        )
    return RawMessage(
        channel.topic,
        schemas.full_type(schema.name),
        message.log_time,
        message.publish_time,
        message.data,
        schema.data.decode(errors="replace"),
    )


def read_messages(path: str | os.PathLike, topics: list[str] | None = None) -> Iterator[RawMessage]:
    """All messages (log-time order) of an MCAP file, raw; raises :class:`InputError` on a bad file.

    A crashed recording's ``.part`` (unfinished: :func:`is_complete` False) is read up to its last
    complete chunk (:func:`msg_adapters.bag_recovery.salvage_records`); any other unfinished file is an error that
    points to
    ``repho bag recover``.
    """
    path = Path(path)
    if not is_complete(path):
        from msg_adapters.bag_recovery import salvaged_messages

        if path.name.endswith(".part"):
            yield from salvaged_messages(path, topics)
            return
        try:
            list(salvaged_messages(path, topics))
        except InputError:
            raise
        raise InputError(
            path,
            "corrupt or truncated MCAP file (no footer); if it is a cut recording, "
            "'repho bag recover' reads it up to its last complete chunk",
        )
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            header = reader.get_header()
            if header.profile != "ros2":
                raise InputError(path, f"MCAP profile is {header.profile!r}, expected 'ros2'", "header.profile")
            for schema, channel, message in reader.iter_messages(topics=topics):
                yield _raw(path, schema, channel, message)
    except InputError:
        raise
    except _ERRORS as exc:
        raise _open_error(path, exc) from None
    except Exception as exc:
        if _is_codec_error(exc):
            raise _open_error(path, exc) from None
        raise


def bag_info(path: str | os.PathLike) -> dict:
    """``{"path", "complete", "messages", "start_ns", "end_ns", "topics": {topic: {"type", "count"}},
    "sequences": [ns]}``; ``complete`` False for an unfinished recording (read up to its last complete chunk)."""
    counts: Counter = Counter()
    types: dict[str, str] = {}
    start = end = None
    complete = is_complete(path)
    for msg in read_messages(path):
        counts[msg.topic] += 1
        types.setdefault(msg.topic, msg.type)
        start = msg.log_time_ns if start is None else min(start, msg.log_time_ns)
        end = msg.log_time_ns if end is None else max(end, msg.log_time_ns)
    sequences = sorted({s[0] for t in types if (s := split_topic(t)) and s[1] == "sequence_info"})
    return {
        "path": str(path),
        "complete": complete,
        "messages": sum(counts.values()),
        "start_ns": start,
        "end_ns": end,
        "topics": {t: {"type": types[t], "count": counts[t]} for t in sorted(types)},
        "sequences": sequences,
    }


def assemble(path: str | os.PathLike, namespaces: list[str] | None = None) -> dict[str, SequenceAssembler]:
    """Every sequence namespace of a bag fed into a :class:`SequenceAssembler` (complete or not):
    ``{namespace: assembler}``. Raises InputError for a bad file or a topic of the wrong type."""
    path = Path(path)
    assemblers: dict[str, SequenceAssembler] = {}
    for msg in read_messages(path):
        split = split_topic(msg.topic)
        if split is None:
            continue
        ns, sub = split
        if namespaces is not None and ns not in namespaces:
            continue
        expected = SEQUENCE_TOPICS[sub][0]
        if msg.type != expected:
            raise InputError(path, f"topic has type {msg.type}, expected {expected}", msg.topic)
        asm = assemblers.setdefault(ns, SequenceAssembler(ns))
        try:
            asm.add(msg.topic, msg.data)
        except InputError as exc:
            raise InputError(path, exc.problem, msg.topic) from None
    return assemblers


def read_sequences(path: str | os.PathLike, namespaces: list[str] | None = None) -> dict[str, HOISequence]:
    """Rebuild the sequences in a bag: ``{namespace: HOISequence}``.

    Args:
        namespaces: the namespaces to read (all that have a ``sequence_info`` topic by default).
    Raises:
        InputError: bad file; no sequence; a topic with the wrong type; frames missing.
    """
    path = Path(path)
    assemblers = assemble(path, namespaces)
    found = sorted(ns for ns, asm in assemblers.items() if asm.info is not None)
    wanted = namespaces if namespaces is not None else found
    if not wanted:
        raise InputError(
            path,
            "no HOI sequence in this bag (no <namespace>/sequence_info topic); topics: "
            f"{sorted({m for m in assemblers})}",
        )
    out: dict[str, HOISequence] = {}
    for ns in wanted:
        asm = assemblers.get(ns)
        if asm is None:
            raise InputError(path, "namespace not in the bag", f"{ns}/sequence_info")
        try:
            out[ns] = asm.to_sequence()
        except InputError as exc:
            raise InputError(path, exc.problem, exc.source) from None
    return out


def read_bag_sequence(path: str | os.PathLike, namespace: str = "/repho/kinematic") -> HOISequence:
    """The one sequence under ``namespace`` of a bag (validated); InputError naming the namespaces present
    when it is not there."""
    path = Path(path)
    assemblers = assemble(path)
    present = sorted(ns for ns, asm in assemblers.items() if asm.info is not None)
    if namespace not in present:
        what = f"the bag has {', '.join(present)}" if present else "the bag holds no sequence"
        raise InputError(path, f"no sequence under {namespace}; {what}", "--namespace")
    try:
        seq = assemblers[namespace].to_sequence()
    except InputError as exc:
        raise InputError(path, exc.problem, exc.source) from None
    return seq.validate(f"{path}:{namespace}")
