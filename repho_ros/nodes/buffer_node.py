"""``buffer_node``: the adaptive buffer shared by the forward and backward tracker nodes.

It owns one :class:`~repho_ros.buffer.adaptive.AdaptiveBuffer` (frame count from ``num_frames`` or
the latched sequence info; settings = the ``buffer`` block that
:func:`repho_ros.train.config.load_refine_config` gives for ``refine_preset`` + ``method``, the loader
the trackers and the CLI use, so the graph's nodes agree), folds in the rollout reports the trackers send once per
training
iteration (``/repho/buffer/reports``), and after each report publishes the buffer state
(``/repho/buffer/updates``: statistics, updated kinematic frames as simulator states) and the
start distributions (``/repho/buffer/probabilities``), both latched. Message layouts:
``msg_adapters.buffer``. ``state_in`` / ``state_out`` load and save the state (``.npz``, written
atomically every ``save_period_s`` and on exit).

Bad input: a report that does not decode or refers to frames outside the sequence -> one error
line naming the topic; the report is dropped and the node goes on. A ``state_in`` that does not fit
-> error, exit code 2.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from msg_adapters import buffer as bufmsg
from msg_adapters import schemas
from msg_adapters.scene import info_from_msg
from msg_adapters.topics import BUFFER_TOPICS, NS_BUFFER
from repho_ros.buffer.adaptive import AdaptiveBuffer, BufferConfig
from repho_ros.buffer.records import DIRECTIONS
from repho_ros.errors import InputError
from repho_ros.fileio import atomic_write
from repho_ros.nodes.common import LATCHED_QOS, STREAM_QOS, RephoNode, declare_config, message_class, node_main
from repho_ros.nodes.configs import BufferNodeConfig

REPORTS, UPDATES, PROBS = f"{NS_BUFFER}/reports", f"{NS_BUFFER}/updates", f"{NS_BUFFER}/probabilities"


def load_buffer_config(preset: str, path: str = "", method: str = "preset") -> BufferConfig:
    """The buffer settings of ``preset`` + ``method`` (a Table 3 row or ``preset``), through the one refine
    loader :func:`repho_ros.train.config.load_refine_config` (``path``: another refine YAML)."""
    from repho_ros.train.config import load_refine_config

    return load_refine_config(preset, path or None, method)[0].buffer


def save_state(buffer: AdaptiveBuffer, path: str | os.PathLike) -> Path:
    """Write ``buffer.state_dict()`` to ``path`` atomically."""
    state = buffer.state_dict()
    return atomic_write(path, lambda tmp: np.savez(tmp, **state))


def load_state(buffer: AdaptiveBuffer, path: str | os.PathLike) -> None:
    try:
        with np.load(path, allow_pickle=False) as z:
            state = {k: z[k] for k in z.files}
        buffer.load_state_dict(state)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(path, f"cannot load buffer state: {exc}") from None


class BufferNode(RephoNode):
    """See the module doc."""

    def __init__(self, **kwargs):
        super().__init__("buffer_node", **kwargs)
        self.cfg = cfg = declare_config(self, BufferNodeConfig)
        self.buffer_cfg = load_buffer_config(cfg.refine_preset, cfg.refine_config, cfg.method)
        self.buffer: AdaptiveBuffer | None = None
        self.version = 0
        self.acks: dict[str, int] = {}
        self._last_save = time.monotonic()
        self.pub_updates = self.create_publisher(message_class(BUFFER_TOPICS[UPDATES][0]), UPDATES, LATCHED_QOS)
        self.pub_probs = self.create_publisher(message_class(BUFFER_TOPICS[PROBS][0]), PROBS, LATCHED_QOS)
        self.create_subscription(
            message_class(BUFFER_TOPICS[REPORTS][0]), REPORTS, self._on_report, STREAM_QOS, raw=True
        )
        if cfg.num_frames > 0:
            self._make_buffer(cfg.num_frames)
        else:
            self._info_sub = self.create_subscription(
                message_class("std_msgs/msg/String"), cfg.info_topic, self._on_info, LATCHED_QOS, raw=True
            )
            self.get_logger().info(f"waiting for the frame count on {cfg.info_topic}")
        self.create_timer(1.0, self._periodic)

    def _make_buffer(self, num_frames: int) -> None:
        self.buffer = AdaptiveBuffer(num_frames, self.buffer_cfg, directions=DIRECTIONS)
        if self.cfg.state_in:
            load_state(self.buffer, self.cfg.state_in)
            self.get_logger().info(f"loaded buffer state from {self.cfg.state_in}")
        self.get_logger().info(
            f"buffer for {num_frames} frames ready (method {self.cfg.method} of preset "
            f"{self.cfg.refine_preset}: adaptive sampling {self.buffer_cfg.adaptive_sampling}, "
            f"kinematic updates {self.buffer_cfg.kinematic_updates})"
        )
        self._publish()

    def _on_info(self, data: bytes) -> None:
        if self.buffer is not None:
            return
        try:
            info = info_from_msg(schemas.decode("std_msgs/msg/String", data, self.cfg.info_topic), self.cfg.info_topic)
        except InputError as exc:
            self.get_logger().error(str(exc))
            return
        self._make_buffer(int(info["num_frames"]))

    def _on_report(self, data: bytes) -> None:
        if self.buffer is None:
            self.get_logger().error(f"{REPORTS}: report before the frame count is known; dropped")
            return
        try:
            msg = schemas.decode(BUFFER_TOPICS[REPORTS][0], data, REPORTS)
            sender, iteration, records, sampling = bufmsg.report_from_msg(msg, self.buffer.num_frames, REPORTS)
            self.buffer.report(records)
        except (InputError, ValueError) as exc:
            self.get_logger().error(f"{REPORTS}: report dropped: {exc}")
            return
        if sampling:  # the sender's own sampling progress (only it draws those start frames)
            self.buffer.load_state_dict(dict(self.buffer.state_dict(), **sampling))
        self.acks[sender] = iteration
        self._publish()

    def _publish(self) -> None:
        self.version += 1
        self.pub_updates.publish(
            schemas.encode(
                BUFFER_TOPICS[UPDATES][0], bufmsg.state_msg(self.buffer.state_dict(), self.version, self.acks)
            )
        )
        probs = {d: self.buffer.probabilities(d) for d in self.buffer.directions}
        self.pub_probs.publish(schemas.encode(BUFFER_TOPICS[PROBS][0], bufmsg.probabilities_msg(probs)))

    def _periodic(self) -> None:
        if self.buffer is None or not self.cfg.state_out:
            return
        if time.monotonic() - self._last_save >= self.cfg.save_period_s:
            save_state(self.buffer, self.cfg.state_out)
            self._last_save = time.monotonic()

    def on_shutdown(self) -> None:
        if self.buffer is None:
            return
        if self.cfg.state_out:
            save_state(self.buffer, self.cfg.state_out)
            print(f"[buffer_node] saved buffer state to {self.cfg.state_out}", flush=True)
        if self.cfg.plot:
            self.buffer.plot(self.cfg.plot)


def main(args: list[str] | None = None) -> int:
    return node_main(BufferNode, args, "buffer_node")


if __name__ == "__main__":
    sys.exit(main())
