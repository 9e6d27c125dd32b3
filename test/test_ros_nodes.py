"""Real rclpy tests of the publisher and recorder nodes (separate processes, SHM transport).

Each node runs as ``python -m repho_ros.nodes.<module>`` with a params file, the way the graph
runner starts it; DDS stays on this machine (test/conftest.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from msg_adapters.bagfile import bag_info, read_sequences
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent
_STARTED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _stop_leftover_nodes():
    """Whatever a test leaves running (a failed assertion before its stop()) is stopped here."""
    yield
    while _STARTED:
        proc = _STARTED.pop()
        if proc.poll() is None:
            stop(proc, 10.0)


def write_params(path: Path, node: str, params: dict) -> Path:
    path.write_text(json.dumps({f"/{node}": {"ros__parameters": params}}))  # JSON is YAML
    return path


def start_node(module: str, node: str, params: dict, tmp_path: Path, tag: str = "") -> subprocess.Popen:
    """Start ``repho_ros.nodes.<module>`` with ``params``; stdout+stderr go to ``<tmp>/<tag>.log``."""
    tag = tag or node
    pfile = write_params(tmp_path / f"{tag}.params.yaml", node, params)
    log = open(tmp_path / f"{tag}.log", "w")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            f"repho_ros.nodes.{module}",
            "--ros-args",
            "-r",
            f"__node:={node}",
            "--params-file",
            str(pfile),
        ],
        cwd=tmp_path,
        stdout=log,
        stderr=subprocess.STDOUT,
        env=dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1"),
    )
    proc.log_path = tmp_path / f"{tag}.log"
    _STARTED.append(proc)
    return proc


def log_text(proc) -> str:
    return Path(proc.log_path).read_text()


def stop(proc, timeout: float = 20.0) -> int:
    """SIGINT, then wait; kill only if it hangs (the test then fails on the return code)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        return -9


def wait_until(predicate, timeout: float, period: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(period)
    return predicate()


def wait_exit(proc, timeout: float, watch: dict | None = None) -> int:
    """Wait for ``proc`` to exit; fail early (with the logs) if a watched process exits non-zero first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            return proc.returncode
        for name, other in (watch or {}).items():
            if other.poll() not in (None, 0):
                raise AssertionError(f"{name} exited with {other.returncode}:\n{log_text(other)[-4000:]}")
        time.sleep(0.1)
    raise AssertionError(
        f"timed out after {timeout} s:\n"
        + "\n".join(f"== {n}\n{log_text(p)[-2000:]}" for n, p in dict(watch or {}, main=proc).items())
    )


def error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if "error" in line.lower()]


def assert_both_readers_open(path: Path) -> int:
    """mcap_ros2 decodes and rosbags deserialises every message; returns the count."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    n1 = sum(1 for _ in read_ros2_messages(str(path)))
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        n2 = sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype) is not None)
    assert n1 == n2
    return n1


@pytest.fixture
def ros_node():
    """An rclpy node in the test process (init/shutdown around the test)."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node(f"test_{os.getpid()}")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_publisher_to_recorder(tmp_path):
    seq = standing_box_sequence(30)
    seq.human.trans_m[:, 1] += np.linspace(0.0, 0.5, 30)
    seq.valid[5] = False
    src = save_sequence(seq, tmp_path / "seq.npz")
    out = tmp_path / "kin.mcap"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/kinematic"], "stop_on_topic": "/repho/kinematic/end_of_sequence"},
        tmp_path,
    )
    pub = start_node(
        "kinematics_publisher",
        "kinematics_publisher",
        {"source": str(src), "rate": 0.0, "start_stamp_ns": 5_000_000_000},
        tmp_path,
    )
    try:
        assert rec.wait(60) == 0, log_text(rec)
    finally:
        stop(rec)
        assert stop(pub) == 0, log_text(pub)
    info = bag_info(out)
    for sub in ("human/joints", "human/joint_states", "object/pose", "frame_status", "markers"):
        assert info["topics"][f"/repho/kinematic/{sub}"]["count"] == 30, sub
    back = read_sequences(out)["/repho/kinematic"]
    assert np.abs(back.human.pose_aa - seq.human.pose_aa).max() < 1e-9  # via the joint frames (quaternions)
    assert np.abs(back.human.trans_m - seq.human.trans_m).max() < 1e-12
    np.testing.assert_array_equal(back.valid, seq.valid)
    assert assert_both_readers_open(out) == info["messages"]


def test_recorder_loses_none_of_a_10000_message_burst(tmp_path, ros_node):
    from std_msgs.msg import String

    from repho_ros.nodes.common import STREAM_QOS

    out = tmp_path / "burst.mcap"
    rec = start_node("recorder_node", "recorder_node", {"output": str(out), "topics": ["/burst"]}, tmp_path)
    pub = ros_node.create_publisher(String, "/burst/data", STREAM_QOS)
    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 30), log_text(rec)
        for i in range(10_000):
            pub.publish(String(data=str(i)))
        # reliable + keep-all: wait for the recorder to acknowledge everything, then stop it
        assert pub.wait_for_all_acked(__import__("rclpy").duration.Duration(seconds=60))
        rec.send_signal(signal.SIGTERM)  # SIGTERM finishes the file like SIGINT
    finally:
        code = stop(rec)
    assert code == 0, log_text(rec)
    from mcap_ros2.reader import read_ros2_messages

    values = [int(m.ros_msg.data) for m in read_ros2_messages(str(out))]
    assert values == list(range(10_000))


def test_sigint_mid_run_leaves_a_bag_both_readers_open(tmp_path, ros_node):
    import rclpy
    from std_msgs.msg import Int32, String

    out = tmp_path / "mid.mcap"
    ctx = other = None
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/refined"], "chunk_size_kb": 4},
        tmp_path,
    )
    pub = ros_node.create_publisher(String, "/repho/refined/chatter", 10)
    stop_flag = threading.Event()
    sent = []

    def publish_loop():
        while not stop_flag.is_set():
            pub.publish(String(data=f"m{len(sent)}"))
            sent.append(1)
            time.sleep(0.002)

    thread = threading.Thread(target=publish_loop)
    try:
        assert wait_until(lambda: pub.get_subscription_count() > 0, 30), log_text(rec)
        thread.start()
        # a publisher of another type on a recorded topic (its own participant): one error line,
        # recording goes on
        ctx = rclpy.context.Context()
        rclpy.init(context=ctx)
        other = rclpy.create_node("wrong_type", context=ctx)
        wrong = other.create_publisher(Int32, "/repho/refined/chatter", 10)
        assert wait_until(lambda: "offers type std_msgs/msg/Int32" in log_text(rec), 20), log_text(rec)
        wrong.publish(Int32(data=1))
        time.sleep(0.5)
        code = stop(rec)  # while messages are still flowing
    finally:
        stop_flag.set()
        if thread.is_alive():
            thread.join(5)
        if ctx is not None:
            other.destroy_node()
            rclpy.shutdown(context=ctx)
    assert code == 0, log_text(rec)
    assert out.exists() and not out.with_name(out.name + ".part").exists()
    n = assert_both_readers_open(out)
    assert 50 < n <= len(sent)
    errors = error_lines(log_text(rec))
    assert len(errors) == 1 and "/repho/refined/chatter" in errors[0] and "std_msgs/msg/String" in errors[0]


def test_recorder_keeps_an_existing_output(tmp_path):
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"precious")
    rec = start_node("recorder_node", "recorder_node", {"output": str(out)}, tmp_path)
    assert rec.wait(30) == 2
    errors = error_lines(log_text(rec))
    assert len(errors) == 1 and "keep.mcap" in errors[0] and "already exists" in errors[0]
    assert "Traceback" not in log_text(rec)
    assert out.read_bytes() == b"precious"


def test_publisher_bad_sources_exit_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 64)
    from msg_adapters.bagfile import write_sequence_bag

    other = write_sequence_bag(tmp_path / "gt_only.mcap", {"/repho/ground_truth": standing_box_sequence(4)}, 0)
    cases = [
        (bad, "corrupt or truncated MCAP"),
        (other, "namespace not in the bag"),
        (tmp_path / "missing.npz", "no such file"),
    ]
    procs = [
        start_node("kinematics_publisher", "kinematics_publisher", {"source": str(src)}, tmp_path, f"p{i}")
        for i, (src, _) in enumerate(cases)
    ]
    for proc, (src, problem) in zip(procs, cases):
        assert proc.wait(30) == 2, log_text(proc)
        errors = error_lines(log_text(proc))
        assert len(errors) == 1 and src.name in errors[0] and problem in errors[0], errors
        assert "Traceback" not in log_text(proc)
        assert errors[0].startswith("[kinematics_publisher] error: ")


def test_publisher_replays_a_bag_in_real_time(tmp_path):
    from mcap.reader import make_reader

    from msg_adapters.bagfile import write_sequence_bag

    seq = standing_box_sequence(16)  # 0.5 s at 30 fps
    src = write_sequence_bag(tmp_path / "src.mcap", {"/repho/kinematic": seq, "/repho/ground_truth": seq}, 0)
    out = tmp_path / "replay.mcap"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/kinematic"], "stop_on_topic": "/repho/kinematic/end_of_sequence"},
        tmp_path,
    )
    pub = start_node(
        "kinematics_publisher",
        "kinematics_publisher",
        {"source": str(src), "rate": 1.0, "wait_for_subscribers": 1, "markers": False},
        tmp_path,
    )
    try:
        assert rec.wait(60) == 0, log_text(rec)
    finally:
        assert stop(pub) == 0, log_text(pub)
    with open(out, "rb") as f:
        times = [m.log_time for _, c, m in make_reader(f).iter_messages() if c.topic.endswith("/human/joints")]
    assert len(times) == 16
    spread_s = (max(times) - min(times)) / 1e9
    assert 0.4 < spread_s < 2.0  # 15 frame intervals of 1/30 s at real time (0.5 s), not a burst
    assert "/repho/kinematic/markers" not in bag_info(out)["topics"]


def test_publisher_loop_restarts_with_new_stamps(tmp_path):
    from msg_adapters.bagfile import read_messages
    from msg_adapters.scene import end_from_msg, info_from_msg
    from msg_adapters.schemas import decode

    src = save_sequence(standing_box_sequence(4), tmp_path / "short.npz")
    out = tmp_path / "loop.mcap"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/kinematic/end_of_sequence", "/repho/kinematic/sequence_info"]},
        tmp_path,
    )
    pub = start_node(
        "kinematics_publisher",
        "kinematics_publisher",
        {"source": str(src), "rate": 4.0, "loop": True, "markers": False, "wait_for_subscribers": 0},
        tmp_path,
    )
    try:
        # The recorder subscribes once it has discovered the publisher's topics; loops published
        # before that are not in the bag. 4 frames at 30 fps x4 real time: a loop every ~25 ms.
        subscribed = "recording /repho/kinematic/end_of_sequence"
        assert wait_until(lambda: subscribed in log_text(rec), 30), log_text(rec)
        loops_then = log_text(pub).count("published 4 frames")
        assert wait_until(lambda: log_text(pub).count("published 4 frames") >= loops_then + 4, 30), log_text(pub)
        time.sleep(1.0)
    finally:
        assert stop(pub) == 0
        assert stop(rec) == 0, log_text(rec)
    ends = [end_from_msg(decode(m.type, m.data)) for m in read_messages(out, ["/repho/kinematic/end_of_sequence"])]
    infos = [info_from_msg(decode(m.type, m.data)) for m in read_messages(out, ["/repho/kinematic/sequence_info"])]
    loops = [e["loop"] for e in ends]
    assert loops == sorted(loops) and len(set(loops)) >= 2 and all(e["frames_published"] == 4 for e in ends)
    starts = [i["start_stamp_ns"] for i in infos]
    assert len(set(starts)) == len(starts) >= 2  # each loop announces its own start stamp
