"""tracker_node mode:=live: a short clip replayed in real time comes back simulated frame by frame on
/repho/live while it streams (with the recovery after a forced termination), then the offline training
takes over and its revision 1 arrives on /repho/refined."""

from __future__ import annotations

import time

import pytest

from msg_adapters import scene, schemas
from msg_adapters.revisions import RevisionCollector, header_stamp_ns
from msg_adapters.topics import SEQUENCE_TOPICS, topic
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence
from test.test_ros_nodes import _stop_leftover_nodes, log_text, ros_node, start_node, stop  # noqa: F401

pytestmark = pytest.mark.ros

NUM_FRAMES, JUMP, LOOKAHEAD = 45, 20, 15


def test_live_frames_while_streaming_recovery_and_hand_over_to_revision_1(tmp_path, ros_node):
    import rclpy

    from repho_ros.nodes.common import message_class, reader_qos

    seq = standing_box_sequence(NUM_FRAMES)
    seq.obj.trans_m[JUMP, 0] += 2.0  # one frame whose box jumps 2 m: a termination there
    src = save_sequence(seq, tmp_path / "noisy.npz")
    got: dict = {"live": [], "input_stamps": {}, "input_end": None, "live_end": None}
    refined = RevisionCollector("/repho/refined")

    def on_live_status(data):
        status = scene.status_from_msg(schemas.decode(SEQUENCE_TOPICS["frame_status"][0], data))
        got["live"].append((status["frame_index"], status["valid"], header_stamp_ns(data), got["input_end"]))

    def on_input_status(data):
        status = scene.status_from_msg(schemas.decode(SEQUENCE_TOPICS["frame_status"][0], data))
        got["input_stamps"][status["frame_index"]] = header_stamp_ns(data)

    def on_end(key):
        return lambda data: got.__setitem__(key, got[key] or time.monotonic())

    def sub(name, cb, kind="frames"):
        typ = SEQUENCE_TOPICS[name.split("/", 3)[3]][0]
        ros_node.create_subscription(message_class(typ), name, cb, reader_qos(kind, 4 * NUM_FRAMES), raw=True)

    sub("/repho/live/frame_status", on_live_status)
    sub("/repho/kinematic/frame_status", on_input_status)
    sub("/repho/kinematic/end_of_sequence", on_end("input_end"), "latched")
    sub("/repho/live/end_of_sequence", on_end("live_end"), "latched")
    for name, (typ, kind) in SEQUENCE_TOPICS.items():
        full = topic("/repho/refined", name)
        ros_node.create_subscription(
            message_class(typ),
            full,
            lambda data, n=full: refined.add(n, data, time.monotonic_ns()),
            reader_qos(kind, 4 * NUM_FRAMES),
            raw=True,
        )
    # test preset: tiny random networks (the preset has no prior), 64 training samples after the hand-over
    trk = start_node(
        "tracker_node",
        "tracker_forward",
        {
            "mode": "live",
            "refine_preset": "test",
            "max_samples": 64,
            "max_seconds": 0.0,
            "use_buffer_node": False,
            "live_period_s": -1.0,
            "exit_when_done": True,
        },
        tmp_path,
    )
    end = time.monotonic() + 120
    while "live: following" not in log_text(trk):  # imports done: the tracker waits for the sequence info
        assert trk.poll() is None and time.monotonic() < end, log_text(trk)[-3000:]
        time.sleep(0.1)
    # a quarter of real time (7.5 fps: a loaded 2-core machine keeps up); the info and mesh 5 s ahead of
    # the first frame, while the tracker builds the object's model
    params = {"source": str(src), "rate": 0.25, "lead_in_s": 5.0}
    pub = start_node("kinematics_publisher", "kinematics_publisher", params, tmp_path)
    try:
        while 1 not in refined.complete_revisions():
            assert trk.poll() in (None, 0) and time.monotonic() < end, log_text(trk)[-3000:]
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert trk.wait(30) == 0, log_text(trk)[-3000:]
    finally:
        stop(pub)
        stop(trk)
    log = log_text(trk)
    assert "lookahead 15 frames (500 ms)" in log
    frames = [f for f, _, _, _ in got["live"]]
    assert frames == list(range(NUM_FRAMES)), frames  # every frame once, in order
    # stamps equal the input frames'; frame t comes with input frame t + 15, so every frame up to 28 (input
    # frame 43) came before the input's end signal, which follows its last frame 44 at once
    assert all(stamp == got["input_stamps"][f] for f, _, stamp, _ in got["live"])
    early = [f for f, _, _, input_end in got["live"] if input_end is None]
    before_last = NUM_FRAMES - 1 - LOOKAHEAD
    assert early[:before_last] == list(range(before_last)), (early, log[-2000:])
    # recovery: the jump frame, the frame after it (the box re-initialised 2 m off) and the one after
    # that (re-initialised with the jump's central-difference velocity) are invalid; the rest valid
    assert [f for f, valid, _, _ in got["live"] if not valid] == [JUMP, JUMP + 1, JUMP + 2], log[-2000:]
    assert got["live_end"] is not None
    # the hand-over: the offline training's first revision, final, replaces revision 0
    assert refined.final_revision() == 1
    out = refined.sequence(1)
    assert out.num_frames == NUM_FRAMES and out.meta["revision"] == 1
    assert "handing over to offline refinement" in log and f"live: published {NUM_FRAMES} frames" in log
