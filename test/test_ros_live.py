"""Live results: the forward tracker republishes /repho/refined as revisions while it trains; a subscriber
that joins mid-run gets the latest one from the transient-local history and every later one."""

from __future__ import annotations

import re
import time

import pytest

from msg_adapters.bagfile import bag_info, read_sequences
from msg_adapters.revisions import RevisionCollector
from msg_adapters.topics import SEQUENCE_TOPICS, topic
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence
from test.test_ros_nodes import _stop_leftover_nodes, log_text, ros_node, start_node, stop, wait_exit  # noqa: F401

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros

NUM_FRAMES = 16


@pytest.mark.slow
def test_late_subscriber_gets_complete_revisions_and_progress_carries_sr_f(tmp_path, ros_node):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    from repho_ros.nodes.common import message_class, reader_qos

    src = save_sequence(standing_box_sequence(NUM_FRAMES), tmp_path / "noisy.npz")
    bag = tmp_path / "refined.mcap"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {
            "output": str(bag),
            "topics": ["/repho/refined"],
            "stop_on_topic": "/repho/refined/end_of_sequence",
            "keep_revisions": "last",
        },
        tmp_path,
    )
    # test preset: tiny networks, 4 worlds x 8 steps per iteration (40 iterations), an evaluation every 2;
    # live_period_s 0 = a revision at every improvement
    trk = start_node(
        "tracker_node",
        "tracker_forward",
        {
            "refine_preset": "test",
            "source": str(src),
            "max_samples": 32 * 40,
            "max_seconds": 0.0,
            "use_buffer_node": False,
            "live_period_s": 0.0,
            "exit_when_done": False,
        },
        tmp_path,
    )
    collector = RevisionCollector("/repho/refined")
    progress: list[dict] = []
    subs = []
    try:
        end = time.monotonic() + 180
        while "published the live refined sequence (revision 1" not in log_text(trk):  # join mid-run
            assert trk.poll() is None and time.monotonic() < end, log_text(trk)
            time.sleep(0.2)
        assert "published the final" not in log_text(trk), "the run ended before the subscriber joined"
        for sub, (typ, kind) in SEQUENCE_TOPICS.items():
            name = topic("/repho/refined", sub)
            subs.append(
                ros_node.create_subscription(
                    message_class(typ),
                    name,
                    lambda data, n=name: collector.add(n, data, time.monotonic_ns()),
                    reader_qos(kind, 4 * NUM_FRAMES),
                    raw=True,
                )
            )

        def on_diag(msg):
            for status in msg.status:
                if status.name == "repho/tracker/forward":
                    progress.append({v.key: v.value for v in status.values})

        subs.append(ros_node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10))
        while collector.final_revision() not in collector.complete_revisions():
            assert trk.poll() is None and time.monotonic() < end, log_text(trk)
            rclpy.spin_once(ros_node, timeout_sec=0.1)
        for _ in range(10):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert wait_exit(rec, 60, {"tracker": trk}) == 0, log_text(rec)  # stops on the final revision only
    finally:
        assert stop(trk) == 0, log_text(trk)
        stop(rec)
    revisions = collector.complete_revisions()
    assert len(revisions) >= 2, (revisions, log_text(trk)[-3000:])
    assert revisions == sorted(set(revisions)) and revisions[-1] == collector.final_revision()
    published = log_text(trk).count("refined sequence (revision")
    assert revisions[-1] == published  # the final one is the last revision published
    for rev in revisions:
        seq = collector.sequence(rev)
        assert seq.num_frames == NUM_FRAMES and seq.meta["revision"] == rev
    # the recorder saw every revision and its finished bag keeps the last complete one
    assert f"kept revision {revisions[-1]}" in log_text(rec)
    assert bag_info(bag)["topics"]["/repho/refined/human/joints"]["count"] == NUM_FRAMES
    recorded = int(re.search(r"wrote .*: (\d+) messages", log_text(rec)).group(1))  # every revision
    assert recorded > bag_info(bag)["messages"]
    assert read_sequences(bag, ["/repho/refined"])["/repho/refined"].meta["revision"] == revisions[-1]
    evaluated = [p for p in progress if p.get("eval_sr_f", "nan") != "nan"]
    assert evaluated, progress[-3:]
    assert 0.0 <= float(evaluated[-1]["eval_sr_f"]) <= 1.0 and "best_sr_f" in evaluated[-1]
