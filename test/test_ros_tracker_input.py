"""Tracker node input handling: a sequence that stops arriving, a wrong-type publisher, a bad source."""

from __future__ import annotations

import numpy as np
import pytest

from msg_adapters.stream import SequenceEncoder
from msg_adapters.topics import SEQUENCE_TOPICS, split_topic
from repho_ros.nodes.common import message_class, qos_for
from test.fixtures import standing_box_sequence
from test.test_ros_nodes import _stop_leftover_nodes, error_lines, log_text, ros_node, start_node, stop  # noqa: F401

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros


def test_sequence_that_stops_arriving_fails_naming_topic(tmp_path, ros_node):
    from std_msgs.msg import Int32

    tracker = start_node("tracker_node", "tracker_node", {"frame_timeout_s": 1.5, "use_buffer_node": False}, tmp_path)
    seq = standing_box_sequence(20)
    enc = SequenceEncoder(seq, "/repho/kinematic", 1_000_000_000, with_markers=False)
    pubs = {}
    msgs = enc.latched() + [m for t in range(5) for m in enc.frame(t)]
    for m in msgs:
        if m.topic not in pubs:
            kind = SEQUENCE_TOPICS[split_topic(m.topic)[1]][1]
            pubs[m.topic] = ros_node.create_publisher(message_class(m.type), m.topic, qos_for(kind, 20))
        pubs[m.topic].publish(m.data)
    # another participant offering a wrong type on an input topic: logged once, not fatal
    import rclpy

    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    other = rclpy.create_node("wrong_type_source", context=ctx)
    other.create_publisher(Int32, "/repho/kinematic/object/pose", 10)
    try:
        code = tracker.wait(60)
    finally:
        other.destroy_node()
        rclpy.shutdown(context=ctx)
        stop(tracker)
    assert code == 2, log_text(tracker)
    errors = error_lines(log_text(tracker))
    assert any("/repho/kinematic/object/pose: a publisher offers type std_msgs/msg/Int32" in e for e in errors), errors
    fatal = [e for e in errors if "stopped arriving" in e]
    assert len(fatal) == 1 and "/repho/kinematic/human/joints" in fatal[0] and "15 of 20 frames missing" in fatal[0]
    assert len(errors) == 2 and "Traceback" not in log_text(tracker)


def test_bad_source_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "broken.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    tracker = start_node("tracker_node", "tracker_node", {"source": str(bad)}, tmp_path)
    assert tracker.wait(60) == 2, log_text(tracker)
    errors = error_lines(log_text(tracker))
    assert len(errors) == 1 and errors[0].startswith("[tracker_node] error: ") and "broken.npz" in errors[0]
    assert "Traceback" not in log_text(tracker)
    np.testing.assert_equal(bad.read_bytes(), b"PK\x03\x04 truncated")
