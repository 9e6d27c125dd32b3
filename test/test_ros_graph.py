"""The whole graph on a tiny run: publisher -> forward + backward trackers + buffer -> recorder.

Every node is its own process (as ``repho_graph`` starts them). The refine preset ``test`` and a
budget of 64 samples per tracker keep it to a few training iterations.
"""

from __future__ import annotations

import numpy as np
import pytest

from msg_adapters import schemas
from msg_adapters.bagfile import bag_info, read_messages, read_sequences
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence
from test.test_ros_exchange import NUM_FRAMES, TRACKER, buffer_traffic
from test.test_ros_nodes import (
    _stop_leftover_nodes,  # noqa: F401 - autouse fixture, applies to this module's tests
    assert_both_readers_open,
    log_text,
    start_node,
    stop,
    wait_exit,
)

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros


@pytest.mark.slow
def test_graph_refines_records_and_exchanges_buffer_updates(tmp_path):
    seq = standing_box_sequence(NUM_FRAMES)
    src = save_sequence(seq, tmp_path / "noisy.npz")
    out = tmp_path / "refined.mcap"
    ckpt = tmp_path / "forward.pt"
    procs = {
        "rec": start_node(
            "recorder_node",
            "recorder_node",
            {
                "output": str(out),
                "topics": ["/repho/refined", "/repho/buffer", "/repho/kinematic/sequence_info", "/diagnostics"],
                "stop_on_topic": "/repho/refined/end_of_sequence",
            },
            tmp_path,
        ),
        "buf": start_node("buffer_node", "buffer_node", {"refine_preset": "test"}, tmp_path),
        "fwd": start_node(
            "tracker_node", "tracker_forward", dict(TRACKER, direction="forward", checkpoint=str(ckpt)), tmp_path
        ),
        "bwd": start_node(
            "tracker_node", "tracker_backward", dict(TRACKER, direction="backward", publish_refined=False), tmp_path
        ),
        "pub": start_node("kinematics_publisher", "kinematics_publisher", {"source": str(src), "rate": 0.0}, tmp_path),
    }
    try:
        assert wait_exit(procs["rec"], 150, procs) == 0, log_text(procs["rec"])
        republish = call_trigger("/tracker_forward/republish")
    finally:
        codes = {name: stop(proc) for name, proc in procs.items()}
    assert republish.success and republish.message == f"republished {2 + 5 * NUM_FRAMES + 1} messages"
    # the backward tracker may still be training when the forward one's result ended the run: interrupted, 130
    assert codes.pop("bwd") in (0, 130), log_text(procs["bwd"])[-1500:]
    assert all(c == 0 for c in codes.values()), (codes, {n: log_text(p)[-1500:] for n, p in procs.items()})
    # one refined message per frame per per-frame topic, the latched ones once
    topics = bag_info(out)["topics"]
    for sub in ("human/joints", "human/joint_states", "object/pose", "frame_status", "markers"):
        assert topics[f"/repho/refined/{sub}"]["count"] == NUM_FRAMES, sub
    for sub in ("sequence_info", "object_mesh", "end_of_sequence"):
        assert topics[f"/repho/refined/{sub}"]["count"] == 1, sub
    n = assert_both_readers_open(out)
    assert n == bag_info(out)["messages"]
    refined = read_sequences(out, ["/repho/refined"])["/repho/refined"]
    assert refined.num_frames == NUM_FRAMES and "SR-F" in refined.meta
    np.testing.assert_array_equal(refined.frame_times_s, seq.frame_times_s)
    # the forward tracker reported to the buffer node and got its updates (whether the backward one
    # got a report in before the forward one finished depends on start-up order; both trackers
    # exchanging is test_ros_exchange's job)
    senders, acks = buffer_traffic(out)
    assert "forward" in senders and acks.get("forward", 0) >= 1, (senders, acks)
    assert "forward it" in log_text(procs["fwd"]) and "received" in log_text(procs["bwd"])
    assert ckpt.is_file()
    # progress on /diagnostics: the forward tracker's status while training, with its statistics
    statuses = [st for m in read_messages(out, ["/diagnostics"]) for st in schemas.decode(m.type, m.data).status]
    forward = [st for st in statuses if st.name == "repho/tracker/forward"]
    training = [st for st in forward if st.message == "training" and any(kv.key == "samples" for kv in st.values)]
    assert training and {kv.key for kv in training[-1].values} >= {"iteration", "samples", "samples_per_s", "phase"}


def call_trigger(service: str, timeout_s: float = 30.0):
    """Call a std_srvs/Trigger service from a throw-away node; returns the response."""
    import rclpy
    from std_srvs.srv import Trigger

    rclpy.init()
    try:
        node = rclpy.create_node("trigger_client")
        client = node.create_client(Trigger, service)
        assert client.wait_for_service(timeout_sec=timeout_s), f"{service} not available"
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
        assert future.done(), f"{service} did not answer"
        return future.result()
    finally:
        rclpy.shutdown()


@pytest.mark.slow
def test_inference_only_tracker_from_a_file(tmp_path):
    """policy:=<checkpoint> skips training; source:= reads the sequence from a file."""
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.refiner import Refiner

    seq = standing_box_sequence(NUM_FRAMES)
    src = save_sequence(seq, tmp_path / "noisy.npz")
    cfg, env_cfg = load_refine_config("test")
    ckpt = Refiner(seq, cfg, env_cfg, seed=0, directions=("forward",)).save(tmp_path / "policy.pt")
    out = tmp_path / "inference.mcap"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(out), "topics": ["/repho/refined"], "stop_on_topic": "/repho/refined/end_of_sequence"},
        tmp_path,
    )
    trk = start_node(
        "tracker_node",
        "tracker_node",
        {"source": str(src), "policy": str(ckpt), "refine_preset": "test", "exit_when_done": True},
        tmp_path,
    )
    try:
        assert wait_exit(rec, 120, {"tracker": trk}) == 0, log_text(rec)
        assert trk.wait(60) == 0, log_text(trk)
    finally:
        stop(rec)
        stop(trk)
    assert "forward it" not in log_text(trk)  # no training iteration
    refined = read_sequences(out, ["/repho/refined"])["/repho/refined"]
    assert refined.num_frames == NUM_FRAMES
