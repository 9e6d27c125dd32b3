"""Crashed recordings: an unfinished MCAP (a SIGKILLed recorder's ``.part``) read up to its last
complete chunk, and written out as a finished, indexed bag (``repho bag recover``)."""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from msg_adapters.bagfile import _ERRORS, RawMessage, _check_path, _is_codec_error, _open_error, _raw
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write, check_writable


@dataclass
class Salvage:
    """What :func:`salvage_records` read from an unfinished MCAP file."""

    schemas: dict  # id -> mcap Schema
    channels: dict  # id -> mcap Channel
    messages: list  # mcap Message records of complete chunks, in file order
    read_bytes: int  # bytes up to the end of the last complete record
    total_bytes: int
    stopped_by: str  # why reading stopped ("" at a clean end)


def salvage_records(path: str | os.PathLike) -> Salvage:
    """Read an unfinished (crashed) MCAP file sequentially, keeping everything in complete records.

    Chunks are written whole and carry a CRC, so a chunk cut by the crash (or garbled) ends the read;
    the messages of every earlier chunk are kept. Raises InputError when not even the MCAP header is there.
    """
    path = Path(path)
    _check_path(path)
    total = path.stat().st_size
    schemas_: dict = {}
    channels: dict = {}
    messages: list = []
    read_bytes, stopped_by = 0, ""
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=max(total, 1))
        try:
            for rec in reader.records:
                if isinstance(rec, Header):
                    if rec.profile != "ros2":
                        raise InputError(path, f"MCAP profile is {rec.profile!r}, expected 'ros2'", "header.profile")
                elif isinstance(rec, Schema):
                    schemas_[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                read_bytes = f.tell()
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - the cut: EndOfFile, a bad length or CRC, a codec error
            if not isinstance(exc, _ERRORS) and not _is_codec_error(exc):
                raise
            stopped_by = exc.__class__.__name__
            if read_bytes == 0 and not messages and not channels:
                raise _open_error(path, exc) from None
    return Salvage(schemas_, channels, messages, read_bytes, total, stopped_by)


def salvaged_messages(path: Path, topics: list[str] | None = None) -> Iterator[RawMessage]:
    """The raw messages of :func:`salvage_records` (log-time order), like ``read_messages``."""
    got = salvage_records(path)
    rows = []
    for m in got.messages:
        ch = got.channels.get(m.channel_id)
        if ch is None or (topics is not None and ch.topic not in topics):
            continue
        sc = got.schemas.get(ch.schema_id)
        rows.append((m, ch, sc))
    rows.sort(key=lambda r: r[0].log_time)  # stable: file order among equal times
    for m, ch, sc in rows:
        yield _raw(path, sc, ch, m)


def recover_bag(part: str | os.PathLike, output: str | os.PathLike | None = None, overwrite: bool = False) -> dict:
    """Write a finished, indexed MCAP from a crashed recording's ``.part`` (everything up to its last
    complete chunk, in log-time order). The ``.part`` itself is left as it is.

    Args:
        part: the unfinished file.
        output: the finished file (default: ``part`` without ``.part``; ``<name>.recovered.mcap`` for a
            file that has no ``.part`` suffix).
        overwrite: replace an existing ``output`` (otherwise InputError).
    Returns:
        ``{"output", "messages", "topics", "read_bytes", "total_bytes", "stopped_by"}``.
    """
    part = Path(part)
    if output is None:
        output = (
            part.with_name(part.name[: -len(".part")])
            if part.name.endswith(".part")
            else part.with_name(part.stem + ".recovered.mcap")
        )
    output = Path(output)
    if output.resolve() == part.resolve():
        raise InputError(output, "the recovered file must not replace the .part it is read from", "--out")
    if output.exists() and not overwrite:
        raise InputError(output, "already exists (pass --overwrite to replace it)", "--out")
    check_writable(output, "--out")
    got = salvage_records(part)
    order = sorted(range(len(got.messages)), key=lambda i: got.messages[i].log_time)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="ros2", library="repho_ros recover")
            schema_ids = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in got.schemas.items()}
            channel_ids = {
                cid: w.register_channel(
                    ch.topic, ch.message_encoding, schema_ids.get(ch.schema_id, 0), dict(ch.metadata)
                )
                for cid, ch in got.channels.items()
            }
            for i in order:
                m = got.messages[i]
                if m.channel_id in channel_ids:
                    w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
            w.finish()

    atomic_write(output, write)
    topics = Counter(got.channels[m.channel_id].topic for m in got.messages if m.channel_id in got.channels)
    return {
        "output": str(output),
        "messages": sum(topics.values()),
        "topics": dict(topics),
        "read_bytes": got.read_bytes,
        "total_bytes": got.total_bytes,
        "stopped_by": got.stopped_by,
    }
