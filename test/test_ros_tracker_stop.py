"""SIGTERM / SIGINT to the tracker node: the current iteration finishes, the checkpoint and the best refined
sequence so far are written (the recorder gets it as at a normal end), exit code 143 / 130."""

from __future__ import annotations

import signal

import pytest

from msg_adapters.bagfile import read_sequences
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence
from test.test_ros_nodes import _stop_leftover_nodes, log_text, start_node, stop, wait_exit, wait_until  # noqa: F401

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros

NUM_FRAMES = 16


@pytest.mark.slow
def test_sigterm_publishes_the_best_output_so_far_writes_the_checkpoint_and_exits_143(tmp_path):
    import torch

    src = save_sequence(standing_box_sequence(NUM_FRAMES), tmp_path / "noisy.npz")
    bag, ckpt = tmp_path / "refined.mcap", tmp_path / "forward.pt"
    rec = start_node(
        "recorder_node",
        "recorder_node",
        {"output": str(bag), "topics": ["/repho/refined"], "stop_on_topic": "/repho/refined/end_of_sequence"},
        tmp_path,
    )
    # a budget of 1000 iterations of the test preset: only the signal ends this run
    trk = start_node(
        "tracker_node",
        "tracker_forward",
        {
            "refine_preset": "test",
            "source": str(src),
            "max_samples": 64 * 1000,
            "max_seconds": 0.0,
            "use_buffer_node": False,
            "live_period_s": -1.0,
            "checkpoint": str(ckpt),
        },
        tmp_path,
    )
    # while the idle one waits for its sequence, SIGINT: nothing to write, exit 130
    idle = start_node(
        "tracker_node", "tracker_idle", {"input_namespace": "/nobody", "use_buffer_node": False}, tmp_path
    )
    try:
        assert wait_until(lambda: "forward it" in log_text(trk), 120), log_text(trk)
        trk.send_signal(signal.SIGTERM)
        assert wait_exit(trk, 60, {"recorder": rec}) == 143, log_text(trk)
        assert wait_exit(rec, 30) == 0, log_text(rec)  # it stopped on the tracker's final sequence
        idle.send_signal(signal.SIGINT)
        assert wait_exit(idle, 30) == 130, log_text(idle)
    finally:
        stop(trk)
        stop(rec)
        stop(idle)
    text = log_text(trk)
    assert "SIGTERM received: stopped after iteration" in text and "Traceback" not in text
    refined = read_sequences(bag, ["/repho/refined"])["/repho/refined"]
    stopped_at = int(refined.meta["stopped_at_iteration"])
    assert refined.num_frames == NUM_FRAMES and 1 <= stopped_at < 1000 and "SR-F" in refined.meta
    assert f"forward it {stopped_at:5d}" in text and f"forward it {stopped_at + 1:5d}" not in text
    assert torch.load(ckpt, weights_only=False)["iteration"] == stopped_at  # the checkpoint of that iteration
    assert "nothing to refine" in log_text(idle) and "Traceback" not in log_text(idle)
