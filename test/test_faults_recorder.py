"""The recorder and publisher nodes under faults: SIGKILL mid-recording, a restart on a crashed
recording's ``.part``, unwritable outputs, parameters of the wrong type (real processes, like
test_ros_nodes)."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from repho_ros.cli.main import main
from test.test_ros_nodes import (
    _stop_leftover_nodes,  # noqa: F401 - autouse fixture, applies to this module's tests
    error_lines,
    log_text,
    ros_node,  # noqa: F401 - fixture, used by parameter name
    start_node,
    stop,
    wait_until,
)

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros


def test_recorder_never_truncates_an_unfinished_part(tmp_path):
    out = tmp_path / "rec.mcap"
    part = tmp_path / "rec.mcap.part"
    part.write_bytes(b"the only copy of a crashed recording")
    refused = start_node("recorder_node", "recorder_node", {"output": str(out)}, tmp_path, "refused")
    assert refused.wait(30) == 2, log_text(refused)
    errors = error_lines(log_text(refused))
    assert len(errors) == 1 and "rec.mcap.part" in errors[0] and "repho bag recover" in errors[0], errors
    assert "Traceback" not in log_text(refused)
    assert part.read_bytes() == b"the only copy of a crashed recording"
    moved = start_node("recorder_node", "recorder_node", {"output": str(out), "overwrite": True}, tmp_path, "moved")
    aside = tmp_path / "rec.aside-1.mcap.part"
    assert wait_until(lambda: aside.exists() and "recording" in log_text(moved), 30), log_text(moved)
    assert stop(moved) == 0, log_text(moved)
    assert aside.read_bytes() == b"the only copy of a crashed recording"
    assert out.exists() and not part.exists()


def test_bad_recorder_and_publisher_parameters_are_one_line(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    cases = [
        ("recorder_node", {"output": str(tmp_path / "t.mcap"), "topics": 5}, "topics: expected list of str, got int 5"),
        (
            "recorder_node",
            {"output": str(tmp_path / "f.mcap"), "flush_period_s": "often"},
            "flush_period_s: expected float, got str 'often'",
        ),
        ("recorder_node", {"output": str(blocker / "r.mcap")}, "a_file is a file"),
        (
            "kinematics_publisher",
            {"source": str(tmp_path / "none.npz"), "rate": "fast"},
            "rate: expected float, got str 'fast'",
        ),
    ]
    procs = [start_node(module, module, params, tmp_path, f"c{i}") for i, (module, params, _) in enumerate(cases)]
    for proc, (_, _, problem) in zip(procs, cases):
        assert proc.wait(40) == 2, log_text(proc)
        text = log_text(proc)
        errors = error_lines(text)
        assert len(errors) == 1 and problem in errors[0] and "Traceback" not in text, text
    assert not list(tmp_path.glob("*.part"))  # nothing half-made


def test_sigkilled_recorder_part_is_recovered(tmp_path, ros_node, capsys):
    from std_msgs.msg import String

    from msg_adapters.bagfile import read_messages
    from msg_adapters.schemas import decode

    out = tmp_path / "killed.mcap"
    flush_s, period_s = 0.2, 0.005
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/refined"], "flush_period_s": flush_s},
        tmp_path,
    )
    pub = ros_node.create_publisher(String, "/repho/refined/chatter", 1000)
    sent: list[float] = []
    done = threading.Event()

    def publish_loop():
        while not done.is_set():
            pub.publish(String(data=str(len(sent))))
            sent.append(time.monotonic())
            time.sleep(period_s)

    assert wait_until(lambda: pub.get_subscription_count() > 0, 30), log_text(rec)
    thread = threading.Thread(target=publish_loop)
    thread.start()
    try:
        time.sleep(1.5)
        rec.send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        rec.wait(10)
    finally:
        done.set()
        thread.join(5)
    part = out.with_name(out.name + ".part")
    assert part.exists() and not out.exists()
    assert main(["bag", "recover", str(part)]) == 0
    got = [int(decode("std_msgs/msg/String", m.data).data) for m in read_messages(out)]
    assert got == list(range(len(got)))  # a gap-free prefix of what was sent
    sent_before_kill = sum(1 for t in sent if t < killed_at)
    assert len(got) > 0.3 * sent_before_kill, (len(got), sent_before_kill)
    capsys.readouterr()
