"""Shared ROS plumbing of the nodes: QoS profiles, parameters from dataclasses, message classes, main().

Only ``repho_ros/nodes`` imports rclpy; message contents are built and read in ``msg_adapters``.
"""

from __future__ import annotations

import array
import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, ParameterValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from msg_adapters.schemas import split_type
from msg_adapters.topics import FRAMES, LATCHED, STREAM
from repho_ros.config import field_docs, flatten, from_flat
from repho_ros.errors import InputError, RephoError

T = TypeVar("T")

#: One-shot data (sequence info, mesh, end signal, buffer updates).
LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
#: Lossless streams (buffer reports, recorder subscriptions).
STREAM_QOS = QoSProfile(
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_ALL,
)


def frames_qos(num_frames: int) -> QoSProfile:
    """Per-frame topics: reliable, transient-local, keeping the whole sequence for late subscribers."""
    return QoSProfile(
        depth=max(1, int(num_frames)),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
    )


def qos_for(kind: str, num_frames: int = 1) -> QoSProfile:
    """QoS of a topic kind from ``msg_adapters.topics``."""
    return {LATCHED: LATCHED_QOS, STREAM: STREAM_QOS}.get(kind) or frames_qos(num_frames)


def reader_qos(kind: str, num_frames: int = 1000) -> QoSProfile:
    """Subscriber side of a topic kind (transient-local to pick up latched / already sent data)."""
    if kind == STREAM:
        return STREAM_QOS
    return QoSProfile(
        depth=max(1, int(num_frames)),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_ALL if kind == FRAMES else HistoryPolicy.KEEP_LAST,
    )


def message_class(type_name: str):
    """``pkg/msg/Type`` -> the generated Python class; raises :class:`InputError` if unknown."""
    pkg, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise InputError(type_name, "message type not installed") from None


def _param_value(value: Any):
    """Default value for declare_parameter (empty lists need an explicit array type)."""
    if isinstance(value, (list, tuple)) and not value:
        return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=[])
    return list(value) if isinstance(value, tuple) else value


def declare_config(node: Node, cls: type[T], prefix: str = "") -> T:
    """Declare one ROS parameter per field of ``cls`` (docs as descriptions) and build the config.

    Parameter values (from ``--ros-args -p`` or a params file) are checked and coerced by
    :func:`repho_ros.config.from_flat`; a bad value raises :class:`InputError` naming the parameter.
    """
    defaults = flatten(cls())
    docs = field_docs(cls)
    values = {}
    for name, default in defaults.items():
        desc = ParameterDescriptor(description=docs.get(name, ""), dynamic_typing=True)
        param = node.declare_parameter(prefix + name, _param_value(default), desc)
        value = param.value
        if isinstance(default, list) and value is None:
            value = []
        # rclpy gives integer/double arrays as array.array: plain lists for the coercion in from_flat
        values[name] = list(value) if isinstance(value, (list, tuple, array.array)) else value
    return from_flat(cls, values, f"{node.get_fully_qualified_name()} parameters")


def wrong_type_publishers(node: Node, topic: str, expected: str) -> list[str]:
    """Types other than ``expected`` offered by publishers on ``topic`` (empty if all fine)."""
    return sorted({info.topic_type for info in node.get_publishers_info_by_topic(topic) if info.topic_type != expected})


def run_node(
    make_node: Callable[[], Node], args: list[str] | None = None, executor_threads: int = 1, name: str = "repho"
) -> int:
    """Init rclpy, build the node, spin until shutdown / SIGINT / SIGTERM, clean up.

    The node may set ``node.exit_code`` and call ``node.request_shutdown()`` (see :class:`RephoNode`).
    Bad input (:class:`RephoError`) while building or spinning logs one line and exits with code 2.
    SIGINT / SIGTERM end the spin loop after the current :meth:`RephoNode.step`; then
    :meth:`RephoNode.on_stop_signal` writes what the node has done so far, and when it says its work
    was interrupted the exit code is 128 + the signal number (130 / 143). A second signal while it
    writes stops at once if the node sets ``second_signal_stops_at_once``.
    """
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    node = None
    received: list[int] = []

    def on_signal(signum, _frame):
        if received and node is not None and node.second_signal_stops_at_once:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        received.append(signum)
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        node = make_node()
        node.stop_event = stop
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        executor = MultiThreadedExecutor(executor_threads) if executor_threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1 if node.idle() else 0.0)
            node.step()
        code = int(getattr(node, "exit_code", 0) or 0)
        if received and not code and node.on_stop_signal(signal.Signals(received[0]).name):
            code = 128 + received[0]
    except RephoError as exc:
        name = node.get_name() if node is not None else name
        print(f"[{name}] error: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            try:
                node.on_shutdown()
            except RephoError as exc:
                print(f"[{node.get_name()}] error: {exc}", file=sys.stderr, flush=True)
                code = code or 2
            node.destroy_node()
        for s, h in old.items():
            signal.signal(s, h)
        if rclpy.ok():
            rclpy.shutdown()
    return code


def exit_process(code: int) -> None:
    """Flush stdio and end the process now, skipping the interpreter teardown (torch, MuJoCo thread
    pools: ~1 s per node). Called by the nodes' ``main()`` when run as programs, after every file
    was finished and rclpy shut down."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(code))


def node_main(make_node: Callable[[], Node], args: list[str] | None, name: str) -> int:
    """Entry point of a node program: with ``args`` None (a console script) it exits the process
    fast when done; with explicit ``args`` it returns the exit code."""
    code = run_node(make_node, args, name=name)
    if args is None:
        exit_process(code)
    return code


class RephoNode(Node):
    """A node with an exit code, a shutdown request and an ``on_shutdown`` hook."""

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.exit_code = 0
        self.stop_event: threading.Event | None = None
        #: A second SIGINT / SIGTERM during :meth:`on_stop_signal` ends the process at once.
        self.second_signal_stops_at_once = False

    def request_shutdown(self, code: int = 0) -> None:
        """Ask :func:`run_node` to stop spinning and exit with ``code`` (first non-zero code wins)."""
        self.exit_code = self.exit_code or int(code)
        if self.stop_event is not None:
            self.stop_event.set()

    def fail(self, exc: Exception | str, code: int = 2) -> None:
        """Log one clear error line and exit with ``code``."""
        self.get_logger().error(str(exc))
        self.request_shutdown(code)

    def on_shutdown(self) -> None:
        """Finish files etc. (override)."""

    def on_stop_signal(self, signal_name: str) -> bool:
        """SIGINT / SIGTERM ended the spin loop (after the current :meth:`step`): write what was done so
        far (override); True if that interrupted the node's work (exit code 128 + the signal number),
        False for a normal stop (exit code 0, the default)."""
        return False

    def idle(self) -> bool:
        """True when :meth:`step` has nothing to do (the spin loop then waits for events)."""
        return True

    def step(self) -> None:
        """Long-running work between executor rounds (e.g. one training iteration; override)."""

    def spin_for(self, seconds: float, until: Callable[[], bool] | None = None) -> bool:
        """Process callbacks for up to ``seconds`` or until ``until()``; returns ``until()``'s last value."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (self.stop_event is not None and self.stop_event.is_set()):
            if until is not None and until():
                return True
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))
        return bool(until()) if until is not None else False
