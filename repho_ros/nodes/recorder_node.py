"""``recorder_node``: records chosen topics to MCAP the way rosbag2 does.

Behaviour:

- Topics: every topic whose name equals or lies under one of ``topics`` (names or namespaces), found
  by polling the graph every ``discovery_period_s``; new topics are picked up while recording.
- Subscriptions are raw (the CDR bytes as they came off the wire are written, no re-serialisation),
  RELIABLE + KEEP_ALL, and TRANSIENT_LOCAL when every publisher offers it (so latched data and
  already-sent frames of transient-local publishers are recorded), the way rosbag2 adapts to offers.
- The file: ``<output>.part`` while recording, renamed to ``output`` when finished (SIGINT, SIGTERM,
  the stop topic, or shutdown), so a finished bag is always complete; chunks are flushed at least
  every ``flush_period_s`` so a crash loses at most that much: ``repho bag recover OUT.part`` (and
  ``bag info`` / ``bag export``) read a crashed ``.part`` up to its last complete chunk. An existing
  ``.part`` is never truncated: the recorder refuses with one line, or with ``overwrite`` moves it aside
  (``<name>.aside-<n>.mcap.part``).
- Bad input: an existing output without ``overwrite`` -> one error line, exit code 2, the existing
  file untouched. A publisher of another type on a recorded topic -> one error line naming the
  topic and both types; recording goes on with the first type (those messages cannot reach a
  subscription of the recorded type anyway).
- ``stop_on_topic``: after a message on that end-of-sequence topic, wait until every per-frame topic
  of its namespace holds ``num_frames`` messages (or ``stop_grace_s``), then finish and exit 0. On a
  republished namespace (live results, ``msg_adapters.revisions``) only the end signal with
  ``final: true`` stops it, once that revision is complete.
- ``keep_revisions``: ``last`` = the finished bag keeps, of a republished namespace, its last complete
  revision (the ``.part`` file holds every revision until then); ``all`` = every revision.
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from msg_adapters.bagfile import BagWriter, qos_profile_dict
from msg_adapters.revisions import RevisionCollector, keep_last_revision
from msg_adapters.scene import end_from_msg
from msg_adapters.schemas import decode
from msg_adapters.topics import FRAMES, SEQUENCE_TOPICS, matches, split_topic
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write, check_writable
from repho_ros.nodes.common import RephoNode, declare_config, message_class, node_main
from repho_ros.nodes.configs import RecorderConfig


def _qos_dict(profile) -> dict:
    """rclpy QoSProfile of an endpoint -> the rosbag2 YAML dict."""

    def enum_name(value) -> str:
        return getattr(value, "name", str(value)).lower()

    return qos_profile_dict(
        reliability=enum_name(profile.reliability),
        durability=enum_name(profile.durability),
        history=enum_name(profile.history),
        depth=int(profile.depth),
    )


def resolve_output(output: str) -> Path:
    """The output path (``.mcap`` appended if missing; a date name when empty)."""
    if not output:
        output = time.strftime("repho_%Y%m%d_%H%M%S.mcap")
    path = Path(output).expanduser()
    return path if path.suffix == ".mcap" else path.with_name(path.name + ".mcap")


def keep_unfinished(part: Path, overwrite: bool, log=print) -> Path | None:
    """Never truncate an existing ``.part`` (a crashed recording's only copy): without ``overwrite``
    refuse with one line; with it, move the file aside to ``<stem>.aside-<n>.mcap.part`` and return that."""
    if not part.exists():
        return None
    if not overwrite:
        raise InputError(
            part,
            "an unfinished recording is in the way (a crashed run?); recover it with "
            f"'repho bag recover {part}', or set overwrite:=true to move it aside",
        )
    base = part.name[: -len(".mcap.part")] if part.name.endswith(".mcap.part") else part.stem
    n = 1
    while (aside := part.with_name(f"{base}.aside-{n}.mcap.part")).exists():
        n += 1
    os.replace(part, aside)
    log(f"moved the unfinished recording {part} aside to {aside}")
    return aside


class RecorderNode(RephoNode):
    """Records matching topics; see the module doc."""

    def __init__(self, **kwargs):
        super().__init__("recorder_node", **kwargs)
        self.cfg = declare_config(self, RecorderConfig)
        if self.cfg.keep_revisions not in ("last", "all"):
            raise InputError("keep_revisions", f"must be 'last' or 'all', got {self.cfg.keep_revisions!r}")
        self.revisions: dict[str, RevisionCollector] = {}  # namespace -> live bookkeeping of its revisions
        self.output = resolve_output(self.cfg.output)
        if self.output.exists() and not self.cfg.overwrite:
            raise InputError(self.output, "output bag already exists (set overwrite:=true to replace it)")
        if not self.cfg.flush_period_s > 0:
            raise InputError("flush_period_s", f"must be > 0 s, got {self.cfg.flush_period_s}")
        check_writable(self.output, "output")
        self.part = self.output.with_name(self.output.name + ".part")
        keep_unfinished(self.part, self.cfg.overwrite, self.get_logger().warning)
        self.writer = BagWriter(self.part, chunk_size=max(1, self.cfg.chunk_size_kb) * 1024, exclusive=True)
        self.subs: dict[str, tuple[object, str]] = {}
        self.counts: Counter = Counter()
        self._warned: set[tuple[str, str]] = set()
        self._stop_deadline: float | None = None
        self._stop_frames: tuple[str, int] | None = None
        self._stop_seen = 0.0  # when the final end signal arrived (monotonic s)
        self._finished = False
        self._last_subscribe = time.monotonic()
        self.create_timer(self.cfg.discovery_period_s, self._discover)
        self.create_timer(0.1, self._housekeeping)
        self.create_timer(self.cfg.flush_period_s, self._flush)
        self.get_logger().info(f"recording {self.cfg.topics} to {self.output}")
        self._discover()

    # ------------------------------------------------------------------ discovery
    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if not matches(name, self.cfg.topics):
                continue
            if name in self.subs:
                recorded = self.subs[name][1]
                for typ in types:
                    if typ != recorded and (name, typ) not in self._warned:
                        self._warned.add((name, typ))
                        self.get_logger().error(
                            f"{name}: a publisher offers type {typ}, but the topic is recorded as "
                            f"{recorded}; its messages are not recorded"
                        )
                continue
            pubs = self.get_publishers_info_by_topic(name)
            if not pubs:
                continue
            typ = pubs[0].topic_type
            others = sorted({p.topic_type for p in pubs} - {typ})
            for other in others:
                self._warned.add((name, other))
                self.get_logger().error(f"{name}: publishers of several types {[typ] + others}; recording {typ}")
            same = [p for p in pubs if p.topic_type == typ]
            self._subscribe(name, typ, same)

    def _subscribe(self, name: str, typ: str, pubs: list) -> None:
        try:
            cls = message_class(typ)
        except InputError as exc:
            if (name, typ) not in self._warned:
                self._warned.add((name, typ))
                self.get_logger().error(f"{name}: cannot record: {exc}")
            return
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        qos = QoSProfile(
            depth=1000,
            history=HistoryPolicy.KEEP_ALL,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        if not reliable:
            self.get_logger().warning(f"{name}: not every publisher is reliable; recording best effort")
        self.writer.add_topic(name, typ, [_qos_dict(p.qos_profile) for p in pubs])
        sub = self.create_subscription(
            cls, name, lambda data, info, n=name: self._on_message(n, data, info), qos, raw=True
        )
        self.subs[name] = (sub, typ)
        self._last_subscribe = time.monotonic()
        self.get_logger().info(f"recording {name} [{typ}]")

    # ------------------------------------------------------------------ writing
    def _on_message(self, topic: str, data: bytes, info) -> None:
        self._write(topic, data, info)
        sub = self.subs[topic][0]
        # Drain what else is waiting on this subscription: one executor round trip per message is
        # the bottleneck of a Python recorder in a burst.
        for _ in range(10000):
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
            except Exception:  # noqa: BLE001 - destroyed handle during shutdown
                return
            if taken is None:
                return
            self._write(topic, taken[0], taken[1])

    def _write(self, topic: str, data: bytes, info) -> None:
        if self._finished:
            return
        received = int(info.get("received_timestamp", 0)) if isinstance(info, dict) else 0
        sent = int(info.get("source_timestamp", 0)) if isinstance(info, dict) else 0
        received = received or time.time_ns()
        self.writer.write(topic, data, received, sent or received, self.counts[topic])
        self.counts[topic] += 1
        split = split_topic(topic)
        if split is not None:
            try:
                self.revisions.setdefault(split[0], RevisionCollector(split[0], keep_data=False)).add(
                    topic, data, received
                )
            except InputError:
                pass  # not a well-formed sequence message; recorded anyway
        if self.cfg.stop_on_topic and topic == self.cfg.stop_on_topic and self._stop_deadline is None:
            try:
                end = end_from_msg(decode(self.subs[topic][1], data, topic), topic)
                num_frames = int(end["num_frames"])
            except (InputError, KeyError, TypeError, ValueError):
                end, num_frames = {}, 0
            if end.get("final", True) is False:
                return  # a live revision; the final one follows
            self._stop_seen = time.monotonic()
            self._stop_deadline = self._stop_seen + self.cfg.stop_grace_s
            if split is not None:
                self._stop_frames = (split[0], num_frames)

    def _frames_complete(self) -> bool:
        if self._stop_frames is None:
            return False
        ns, num_frames = self._stop_frames
        now = time.monotonic()
        # every topic advertised before the end signal is discovered, and the latched history of each new
        # subscription has arrived: a topic found late would otherwise look like one that is not published
        settled = now - self._last_subscribe > 0.3 and now - self._stop_seen > 2.0 * self.cfg.discovery_period_s
        ours = [t for t in self.subs if (s := split_topic(t)) and s[0] == ns]
        collector = self.revisions.get(ns)
        if collector is not None and collector.revisioned():
            complete = collector.final_revision() in collector.complete_revisions()
            return settled and complete and all(self.counts[t] > 0 for t in ours)
        frame_topics = [t for t in ours if SEQUENCE_TOPICS[split_topic(t)[1]][1] == FRAMES]
        return (
            bool(num_frames)
            and settled
            and all(self.counts[t] >= num_frames for t in frame_topics)
            and all(self.counts[t] > 0 for t in ours)
        )

    def _flush(self) -> None:
        """Write the open chunk (every ``flush_period_s``: what a SIGKILL can lose)."""
        if not self._finished:
            self.writer.flush()

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if self._stop_deadline is not None and (self._frames_complete() or now >= self._stop_deadline):
            if not self._frames_complete():
                self.get_logger().warning(
                    f"stop topic seen but frames are missing after {self.cfg.stop_grace_s} s: {dict(self.counts)}"
                )
            self.get_logger().info("stop topic recorded; finishing")
            self.request_shutdown(0)

    def finish(self) -> Path | None:
        """Finish the MCAP and move it to the output path (idempotent)."""
        if self._finished:
            return None
        self._finished = True
        for sub, _ in self.subs.values():
            self.destroy_subscription(sub)
        self.writer.finish()
        self._move_to_output()
        total = sum(self.counts.values())
        print(f"[recorder_node] wrote {self.output}: {total} messages on {len(self.counts)} topics", flush=True)
        return self.output

    def _move_to_output(self) -> None:
        """``.part`` -> ``output``; with ``keep_revisions: last`` a republished namespace keeps only its last
        complete revision (if that rewrite fails, the bag keeps every revision: nothing is lost)."""
        if self.cfg.keep_revisions == "last" and any(c.revisioned() for c in self.revisions.values()):
            kept = {}
            try:
                atomic_write(self.output, lambda tmp: kept.update(keep_last_revision(self.part, tmp)))
                self.part.unlink()
            except Exception as exc:  # noqa: BLE001 - any failure: keep the complete recording instead
                print(
                    f"[recorder_node] error: {self.output}: keeping every revision, the rewrite failed "
                    f"({exc.__class__.__name__}: {exc})",
                    file=sys.stderr,
                    flush=True,
                )
            else:
                for ns, rev in kept.items():
                    print(f"[recorder_node] {ns}: kept revision {rev} (keep_revisions: last)", flush=True)
                return
        os.replace(self.part, self.output)

    def on_shutdown(self) -> None:
        self.finish()


def main(args: list[str] | None = None) -> int:
    return node_main(RecorderNode, args, "recorder_node")


if __name__ == "__main__":
    sys.exit(main())
