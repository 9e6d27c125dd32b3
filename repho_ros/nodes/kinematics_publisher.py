"""``kinematics_publisher``: publishes a kinematic HOI reconstruction frame by frame.

Source: a sequence file (any format ``repho_ros.formats.load_any`` reads) or an MCAP bag of
reconstructions (the ``bag_namespace`` sequence in it); by default the bundled sample bag. First the
latched sequence info and object mesh, then per frame the joints, joint states, object pose, frame
status and markers (all with the frame's stamp), then the latched end-of-sequence signal. Timing:
frame ``t`` goes out at ``frame_times_s[t] / rate`` after the start; ``rate = 0`` sends everything
at once (reliable, transient-local publishers keep the whole sequence for late subscribers);
``lead_in_s`` sends the latched messages that long before the first frame, whose stamp is then the
sequence start (a live tracker builds its model from them meanwhile). With
``loop`` the sequence starts over after the end signal, with new stamps and a new info message.

Bad input (missing/corrupt file or bag, bag without the sequence topics, wrong types in the bag):
one error line naming the file and topic, exit code 2.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from msg_adapters.stream import SequenceEncoder
from msg_adapters.topics import SEQUENCE_TOPICS, topic
from repho_ros.config import CONFIG_DIR
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.nodes.common import RephoNode, declare_config, message_class, node_main, qos_for
from repho_ros.nodes.configs import PublisherConfig

#: The bundled sample bag the publisher replays by default.
DEFAULT_SAMPLE_BAG = "lift_box.mcap"
_FRAMES_PER_TICK = 20


def sample_bag_dirs() -> list[Path]:
    """Where bundled bags live: the source tree's ``bags/`` and installed ``share/repho_ros/bags``."""
    dirs = [CONFIG_DIR.parent / "bags"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) + [sys.prefix]:
        if prefix:
            dirs.append(Path(prefix) / "share" / "repho_ros" / "bags")
    return dirs


def default_source() -> Path:
    """The bundled sample bag; :class:`InputError` if it is not installed."""
    for d in sample_bag_dirs():
        if (d / DEFAULT_SAMPLE_BAG).is_file():
            return d / DEFAULT_SAMPLE_BAG
    raise InputError(
        DEFAULT_SAMPLE_BAG,
        f"bundled sample bag not found in {[str(d) for d in sample_bag_dirs()]} "
        "(run `repho bag make-samples --out bags`)",
    )


def load_source(
    source: str | os.PathLike, bag_namespace: str = "/repho/kinematic", object_dir: str = "", world=None
) -> HOISequence:
    """A sequence from a bag (``.mcap``) or any supported sequence file (``world``: a
    :class:`repho_ros.formats.world_override.WorldOverride` for camera-frame files)."""
    path = Path(source)
    if path.suffix == ".mcap":
        from msg_adapters.bagfile import read_sequences

        return read_sequences(path, [bag_namespace])[bag_namespace]
    try:
        from repho_ros.formats import load_any
    except ImportError:
        load_any = None
    if load_any is None:
        from repho_ros.data.io_repho import load_sequence

        return load_sequence(path)
    return load_any(path, object_dir=object_dir or None, world_override=world)


class KinematicsPublisher(RephoNode):
    """See the module doc."""

    def __init__(self, **kwargs):
        super().__init__("kinematics_publisher", **kwargs)
        self.cfg = cfg = declare_config(self, PublisherConfig)
        if cfg.rate < 0:
            raise InputError("rate", f"rate must be >= 0, got {cfg.rate}")
        source = Path(cfg.source) if cfg.source else default_source()
        from repho_ros.formats.world_override import override_from_values

        world = override_from_values(
            cfg.up, cfg.floor_m or None, cfg.extrinsics, "kinematics_publisher", ("up", "floor_m", "extrinsics")
        )
        self.seq = load_source(source, cfg.bag_namespace, cfg.object_dir, world)
        self.get_logger().info(
            f"publishing {self.seq.name} ({self.seq.num_frames} frames at {self.seq.fps:g} fps) "
            f"from {source} under {cfg.namespace}, rate {cfg.rate:g}"
        )
        n = self.seq.num_frames
        self.pubs = {}
        for sub, (typ, kind) in SEQUENCE_TOPICS.items():
            if (sub == "markers" and not cfg.markers) or (sub == "human/joint_states" and not cfg.joint_states):
                continue
            self.pubs[topic(cfg.namespace, sub)] = self.create_publisher(
                message_class(typ), topic(cfg.namespace, sub), qos_for(kind, n)
            )
        self.loop_index = 0
        self.frames_published = 0
        self._encoder: SequenceEncoder | None = None
        self._next = 0
        self._t0 = 0.0
        self._done_at: float | None = None
        self._wait_started = time.monotonic()
        # publishing: fine ticks (real-time pacing); waiting and done: coarse ones (an idle node
        # must not take CPU from the trackers)
        self._fine_period_s = 0.005 if cfg.rate == 0 else min(0.01, 0.25 / (self.seq.fps * cfg.rate))
        self._period_s = 0.0
        self._timer = None
        self._set_period(0.05 if cfg.wait_for_subscribers > 0 else self._fine_period_s)

    def _set_period(self, period_s: float) -> None:
        if period_s == self._period_s:
            return
        self._period_s = period_s
        if self._timer is None:
            self._timer = self.create_timer(period_s, self._tick)
        else:
            self._timer.timer_period_ns = int(period_s * 1e9)

    def _start_loop(self) -> None:
        cfg = self.cfg
        lead_in_s = max(0.0, cfg.lead_in_s) if self.loop_index == 0 else 0.0
        if cfg.start_stamp_ns and self.loop_index == 0:
            start = cfg.start_stamp_ns
        else:
            start = self.get_clock().now().nanoseconds + int(lead_in_s * 1e9)
        self._encoder = SequenceEncoder(
            self.seq, cfg.namespace, start, with_markers=cfg.markers, with_joint_states=cfg.joint_states
        )
        for msg in self._encoder.latched():
            self.pubs[msg.topic].publish(msg.data)
        self._next = 0
        self._t0 = time.monotonic() + lead_in_s

    def _subscribers_ready(self) -> bool:
        want = self.cfg.wait_for_subscribers
        if want <= 0:
            return True
        have = self.pubs[topic(self.cfg.namespace, "human/joints")].get_subscription_count()
        if have >= want:
            return True
        if time.monotonic() - self._wait_started > self.cfg.wait_timeout_s:
            self.get_logger().warning(
                f"only {have} of {want} subscribers after {self.cfg.wait_timeout_s} s; publishing"
            )
            self.cfg.wait_for_subscribers = 0
            return True
        return False

    def _tick(self) -> None:
        if self._done_at is not None:
            if self.cfg.exit_after_s >= 0 and time.monotonic() - self._done_at >= self.cfg.exit_after_s:
                self.request_shutdown(0)
            return
        if self._encoder is None:
            if not self._subscribers_ready():
                return
            self._start_loop()
            self._set_period(self._fine_period_s)
        enc, seq = self._encoder, self.seq
        if time.monotonic() < self._t0:  # the lead-in before the first frame
            return
        sent = 0
        while self._next < seq.num_frames and sent < _FRAMES_PER_TICK:
            if self.cfg.rate > 0 and time.monotonic() - self._t0 < seq.frame_times_s[self._next] / self.cfg.rate:
                break
            for msg in enc.frame(self._next):
                if msg.topic in self.pubs:
                    self.pubs[msg.topic].publish(msg.data)
            self._next += 1
            self.frames_published += 1
            sent += 1
        if self._next >= seq.num_frames:
            end = enc.end(seq.num_frames, self.loop_index)
            self.pubs[end.topic].publish(end.data)
            self.get_logger().info(f"published {seq.num_frames} frames (loop {self.loop_index})")
            if self.cfg.loop:
                self.loop_index += 1
                self._encoder = None
            else:
                self._done_at = time.monotonic()
                self._set_period(0.25)


def main(args: list[str] | None = None) -> int:
    return node_main(KinematicsPublisher, args, "kinematics_publisher")


if __name__ == "__main__":
    sys.exit(main())
