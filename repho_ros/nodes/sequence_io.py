"""Receiving and sending a whole HOI sequence namespace from inside a node.

:class:`SequenceSubscriber` collects a sequence from a namespace's topics (raw subscriptions,
transient-local so it also gets what was sent before it started), checks for publishers of the
wrong type and for frames that stop arriving, and hands the finished sequence to a callback.
:class:`SequencePublisher` publishes an encoded sequence (latched, then frames, then the end signal)
and can do it again on request.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.duration import Duration

from msg_adapters.stream import SequenceAssembler, SequenceEncoder
from msg_adapters.topics import REQUIRED_SUBTOPICS, SEQUENCE_TOPICS, topic
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.nodes.common import message_class, qos_for, reader_qos, wrong_type_publishers


class SequenceSubscriber:
    """Collects one sequence from ``namespace`` on ``node``.

    Args:
        node: a :class:`~repho_ros.nodes.common.RephoNode`.
        namespace: e.g. ``/repho/kinematic``.
        on_complete: called once with the rebuilt :class:`HOISequence` and its info dict.
        frame_timeout_s: after the first message, fail (exit code 2, one error naming the topic and
            the missing frames) if nothing new arrives for this long before the sequence is complete.
    """

    def __init__(
        self, node, namespace: str, on_complete: Callable[[HOISequence, dict], None], frame_timeout_s: float = 10.0
    ):
        self.node, self.namespace, self.on_complete = node, namespace, on_complete
        self.frame_timeout_s = frame_timeout_s
        self.assembler = SequenceAssembler(namespace)
        self.done = False
        self._last_rx: float | None = None
        self._warned: set[tuple[str, str]] = set()
        self._subs = []
        for sub in REQUIRED_SUBTOPICS + ("human/joint_states", "end_of_sequence"):
            typ, kind = SEQUENCE_TOPICS[sub]
            name = topic(namespace, sub)
            self._subs.append(
                node.create_subscription(
                    message_class(typ), name, lambda data, n=name: self._on_message(n, data), reader_qos(kind), raw=True
                )
            )
        self._timer = node.create_timer(0.5, self._check)
        node.get_logger().info(f"waiting for a sequence on {namespace}")

    def _on_message(self, name: str, data: bytes) -> None:
        if self.done:
            return
        self._last_rx = time.monotonic()
        try:
            self.assembler.add(name, data)
        except InputError as exc:
            self.node.fail(exc)
            return
        if self.assembler.complete:
            self._finish()

    def _finish(self) -> None:
        self.done = True  # later messages (a looping publisher) are ignored
        self._timer.cancel()
        try:
            seq = self.assembler.to_sequence()
        except InputError as exc:
            self.node.fail(exc)
            return
        self.node.get_logger().info(f"received {seq.name}: {seq.num_frames} frames on {self.namespace}")
        self.on_complete(seq, self.assembler.info)

    def _check(self) -> None:
        if self.done:
            return
        for sub in REQUIRED_SUBTOPICS:
            typ = SEQUENCE_TOPICS[sub][0]
            name = topic(self.namespace, sub)
            for other in wrong_type_publishers(self.node, name, typ):
                if (name, other) not in self._warned:
                    self._warned.add((name, other))
                    self.node.get_logger().error(f"{name}: a publisher offers type {other}, expected {typ}; ignored")
        if self._last_rx is not None and time.monotonic() - self._last_rx > self.frame_timeout_s:
            missing = self.assembler.missing()
            sub, frames = next(iter(missing.items()))
            total = self.assembler.info["num_frames"] if self.assembler.info else "?"
            what = (
                "never received" if frames is True else f"{len(frames)} of {total} frames missing (first {frames[:5]})"
            )
            self.node.fail(
                InputError(
                    topic(self.namespace, sub), f"the sequence stopped arriving {self.frame_timeout_s:g} s ago: {what}"
                )
            )
            self.done = True
            self._timer.cancel()


class SequencePublisher:
    """Publishers of one sequence namespace, transient-local so late subscribers get everything."""

    def __init__(self, node, namespace: str, num_frames: int, markers: bool = True):
        self.node, self.namespace, self.markers = node, namespace, markers
        self.pubs = {}
        for sub, (typ, kind) in SEQUENCE_TOPICS.items():
            if sub == "markers" and not markers:
                continue
            self.pubs[topic(namespace, sub)] = node.create_publisher(
                message_class(typ), topic(namespace, sub), qos_for(kind, num_frames)
            )

    def publish_sequence(
        self, seq: HOISequence, start_stamp_ns: int, revision: int | None = None, final: bool = True
    ) -> int:
        """Publish ``seq`` (info, mesh, every frame, end signal); returns the number of messages.

        ``revision`` / ``final``: live-result number and whether no later revision follows (the keys
        go into the info, every frame status and the end signal; None = a one-off sequence)."""
        enc = SequenceEncoder(
            seq, self.namespace, start_stamp_ns, with_markers=self.markers, revision=revision, final=final
        )
        n = 0
        for msg in enc.all_messages():
            if msg.topic in self.pubs:
                self.pubs[msg.topic].publish(msg.data)
                n += 1
        return n

    def wait_for_delivery(self, timeout_s: float) -> bool:
        """Before exiting: wait until every topic has a subscriber and every reliable subscriber
        acknowledged what was sent (transient-local data dies with the publisher, so a subscriber
        that is still being discovered would otherwise miss it). False if ``timeout_s`` ran out."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and any(p.get_subscription_count() == 0 for p in self.pubs.values()):
            time.sleep(0.05)
        ok = True
        for pub in self.pubs.values():
            left = max(0.0, end - time.monotonic())
            ok = pub.get_subscription_count() > 0 and pub.wait_for_all_acked(Duration(seconds=left)) and ok
        return ok
