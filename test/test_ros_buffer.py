"""Buffer exchange: message layouts, state merging, and the buffer node with two reporting senders."""

from __future__ import annotations

import numpy as np
import pytest

from msg_adapters import buffer as bufmsg
from msg_adapters import schemas
from repho_ros.buffer.adaptive import AdaptiveBuffer, BufferConfig
from repho_ros.buffer.records import RolloutRecord
from repho_ros.errors import InputError
from test.test_ros_nodes import _stop_leftover_nodes, error_lines, log_text, start_node, stop, wait_until  # noqa: F401

NQ, NV = 4, 3


def record(direction: str, start: int, length: int, terminated: bool = False) -> RolloutRecord:
    step = 1 if direction == "forward" else -1
    frames = start + step * np.arange(length + 1)
    return RolloutRecord(
        direction,
        start,
        frames,
        np.full((length + 1, NQ), float(start)),
        np.zeros((length + 1, NV)),
        np.r_[0.0, np.full(length, 0.9)],
        terminated,
    )


def roundtrip(typ: str, payload: dict):
    return schemas.decode(typ, schemas.encode(typ, payload))


def test_report_round_trip_keeps_records_and_sender_progress():
    buf = AdaptiveBuffer(30, BufferConfig())
    buf.sample_starts("forward", 5, np.random.default_rng(0))
    recs = [record("forward", 3, 10), record("forward", 7, 4, terminated=True)]
    msg = roundtrip("std_msgs/msg/UInt8MultiArray", bufmsg.report_msg(recs, "forward", 12, buf.state_dict()))
    assert msg.layout.dim[0].label == "repho-records-1" and msg.layout.dim[0].size == len(msg.data)
    sender, it, back, sampling = bufmsg.report_from_msg(msg, 30)
    assert (sender, it) == ("forward", 12)
    assert [r.start_frame for r in back] == [3, 7] and back[1].terminated and back[0].length == 10
    np.testing.assert_array_equal(back[0].qpos, recs[0].qpos)
    assert sampling["forward/start_counts"].sum() == 5 and "backward/queue" not in sampling


def test_report_errors_name_the_problem():
    msg = roundtrip("std_msgs/msg/UInt8MultiArray", bufmsg.report_msg([record("backward", 25, 10)], "backward", 1, {}))
    with pytest.raises(InputError, match=r"frame index 25 outside a 20-frame sequence"):
        bufmsg.report_from_msg(msg, 20, "/repho/buffer/reports")
    junk = roundtrip(
        "std_msgs/msg/UInt8MultiArray", {"layout": {"dim": [{"label": "repho-records-1", "size": 3}]}, "data": b"abc"}
    )
    with pytest.raises(InputError, match="not a readable npz archive"):
        bufmsg.report_from_msg(junk, 20)
    other = roundtrip("std_msgs/msg/UInt8MultiArray", bufmsg.npz_msg({"x": np.zeros(2)}, "something-else"))
    with pytest.raises(InputError, match="payload label is 'something-else'"):
        bufmsg.report_from_msg(other, 20)


def test_merge_keeps_own_sampling_progress_and_shared_statistics():
    shared, local = AdaptiveBuffer(10, BufferConfig()), AdaptiveBuffer(10, BufferConfig())
    shared.report([record("backward", 9, 5)])
    local.sample_starts("forward", 4, np.random.default_rng(1))
    merged = bufmsg.merge_shared_state(shared.state_dict(), local.state_dict(), "forward")
    local.load_state_dict(merged)
    assert local.report_counts["backward"][9] == 1  # the other direction's report arrived
    assert local.start_counts["forward"].sum() == 4  # own draws kept
    assert len(local._queue["forward"]) == 9 - 4  # the traverse permutation goes on where it was


def test_state_and_probabilities_messages():
    buf = AdaptiveBuffer(6, BufferConfig())
    msg = roundtrip(
        "std_msgs/msg/UInt8MultiArray", bufmsg.state_msg(buf.state_dict(), 7, {"forward": 3, "backward": 2})
    )
    state, version, acks = bufmsg.state_from_msg(msg)
    assert version == 7 and acks == {"forward": 3, "backward": 2} and int(state["num_frames"]) == 6
    probs = {d: buf.probabilities(d) for d in ("forward", "backward")}
    back = bufmsg.probabilities_from_msg(roundtrip("std_msgs/msg/Float64MultiArray", bufmsg.probabilities_msg(probs)))
    np.testing.assert_array_equal(back["forward"], [0.2] * 5 + [0.0])
    np.testing.assert_array_equal(back["backward"], [0.0] + [0.2] * 5)


@pytest.mark.ros
def test_buffer_node_folds_reports_of_both_senders(tmp_path):
    import rclpy
    from std_msgs.msg import UInt8MultiArray

    from repho_ros.nodes.common import LATCHED_QOS, STREAM_QOS

    state_out = tmp_path / "buffer_state.npz"
    node_proc = start_node(
        "buffer_node", "buffer_node", {"num_frames": 20, "refine_preset": "test", "state_out": str(state_out)}, tmp_path
    )
    rclpy.init()
    node = rclpy.create_node("fake_trackers")
    updates = []
    node.create_subscription(
        UInt8MultiArray,
        "/repho/buffer/updates",
        lambda d: updates.append(bufmsg.state_from_msg(schemas.decode("std_msgs/msg/UInt8MultiArray", d))),
        LATCHED_QOS,
        raw=True,
    )
    pub = node.create_publisher(UInt8MultiArray, "/repho/buffer/reports", STREAM_QOS)

    def spin_until(pred, timeout=30.0):
        return wait_until(lambda: (rclpy.spin_once(node, timeout_sec=0.02), pred())[1], timeout, 0.0)

    def send(payload):
        pub.publish(schemas.encode("std_msgs/msg/UInt8MultiArray", payload))

    try:
        assert spin_until(lambda: pub.get_subscription_count() > 0 and updates), log_text(node_proc)
        send(bufmsg.report_msg([record("forward", 2, 8), record("forward", 5, 8)], "forward", 1, {}))
        send(bufmsg.npz_msg({"x": np.zeros(1)}, "wrong-label"))  # dropped with one error line
        send(bufmsg.report_msg([record("backward", 15, 8)], "backward", 4, {}))
        assert spin_until(lambda: updates[-1][2] == {"forward": 1, "backward": 4}), log_text(node_proc)
        state = updates[-1][0]
        assert state["forward/report_counts"][[2, 5]].tolist() == [1, 1]
        assert state["backward/report_counts"][15] == 1 and int(state["num_reports"]) == 2
        # kinematic updates: long good rollouts gave start-slot states (qpos rows = start frame) to later frames
        filled = state["slots/score"][:, 1:] > 0
        assert filled.any() and set(np.unique(state["slots/qpos"][filled][:, 0])) <= {2.0, 5.0, 15.0}
    finally:
        code = stop(node_proc)
        node.destroy_node()
        rclpy.shutdown()
    assert code == 0, log_text(node_proc)
    errors = error_lines(log_text(node_proc))
    assert len(errors) == 1 and "/repho/buffer/reports" in errors[0] and "wrong-label" in errors[0]
    assert "Traceback" not in log_text(node_proc)
    saved = AdaptiveBuffer(20, BufferConfig())
    with np.load(state_out) as z:
        saved.load_state_dict({k: z[k] for k in z.files})
    assert saved.report_counts["backward"][15] == 1
    # a new buffer node resumes from the saved state and publishes it
    resumed = start_node(
        "buffer_node",
        "buffer_node",
        {"num_frames": 20, "refine_preset": "test", "state_in": str(state_out)},
        tmp_path,
        "resumed",
    )
    rclpy.init()
    node = rclpy.create_node("resume_check")
    got = []
    node.create_subscription(
        UInt8MultiArray,
        "/repho/buffer/updates",
        lambda d: got.append(bufmsg.state_from_msg(schemas.decode("std_msgs/msg/UInt8MultiArray", d))[0]),
        LATCHED_QOS,
        raw=True,
    )
    try:
        assert wait_until(lambda: (rclpy.spin_once(node, timeout_sec=0.02), bool(got))[1], 30, 0.0), log_text(resumed)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        assert stop(resumed) == 0
    assert got[0]["backward/report_counts"][15] == 1 and int(got[0]["num_reports"]) == 2
