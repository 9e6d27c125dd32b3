"""Forward + backward tracker processes and the buffer node exchange reports and updates (tiny run)."""

from __future__ import annotations

import numpy as np
import pytest

from msg_adapters import buffer as bufmsg
from msg_adapters import schemas
from msg_adapters.bagfile import read_messages
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence
from test.test_ros_nodes import _stop_leftover_nodes, log_text, start_node, stop, wait_exit  # noqa: F401

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros

NUM_FRAMES = 20
#: refine preset ``test`` (4 worlds x 8 steps per iteration): 64 samples = 2 iterations per tracker.
TRACKER = {"refine_preset": "test", "max_samples": 64, "max_seconds": 0.0, "buffer_wait_s": 5.0}


def buffer_traffic(bag) -> tuple[set, dict]:
    """Senders of the recorded reports and the acks of the last recorded update."""
    senders, acks = set(), {}
    for msg in read_messages(bag, ["/repho/buffer/reports", "/repho/buffer/updates"]):
        decoded = schemas.decode(msg.type, msg.data)
        if msg.topic.endswith("reports"):
            senders.add(bufmsg.report_from_msg(decoded, NUM_FRAMES)[0])
        else:
            acks = bufmsg.state_from_msg(decoded)[2]
    return senders, acks


@pytest.mark.slow
def test_forward_and_backward_trackers_share_the_buffer_node(tmp_path):
    src = save_sequence(standing_box_sequence(NUM_FRAMES), tmp_path / "noisy.npz")
    out = tmp_path / "buffer.mcap"
    state = tmp_path / "buffer_state.npz"
    rec = start_node("recorder_node", "recorder_node", {"output": str(out), "topics": ["/repho/buffer"]}, tmp_path)
    buf = start_node(
        "buffer_node",
        "buffer_node",
        {"refine_preset": "test", "num_frames": NUM_FRAMES, "state_out": str(state)},
        tmp_path,
    )
    trackers = {
        d: start_node(
            "tracker_node",
            f"tracker_{d}",
            dict(TRACKER, direction=d, source=str(src), publish_refined=False, exit_when_done=True),
            tmp_path,
        )
        for d in ("forward", "backward")
    }
    try:
        for proc in trackers.values():
            assert wait_exit(proc, 120, dict(trackers, buffer=buf)) == 0, log_text(proc)
    finally:
        assert stop(buf) == 0, log_text(buf)
        assert stop(rec) == 0, log_text(rec)
    senders, acks = buffer_traffic(out)
    probs = [
        bufmsg.probabilities_from_msg(schemas.decode(m.type, m.data))
        for m in read_messages(out, ["/repho/buffer/probabilities"])
    ]
    assert probs and all(abs(p[d].sum() - 1.0) < 1e-9 for p in probs for d in ("forward", "backward"))
    assert probs[-1]["forward"][-1] == 0.0 and probs[-1]["backward"][0] == 0.0  # no step left from there
    assert senders == {"forward", "backward"}
    assert acks["forward"] >= 2 and acks["backward"] >= 2  # 64 samples = 2 iterations of 4 worlds x 8 steps each
    for d, proc in trackers.items():
        assert f"{d} it {2:5d} |" in log_text(proc)
    with np.load(state) as z:
        counts = {d: int(z[f"{d}/report_counts"].sum()) for d in ("forward", "backward")}
    assert counts["forward"] > 0 and counts["backward"] > 0


@pytest.mark.slow
def test_full_method_on_the_cpu_preset_shares_updated_frames_between_trackers(tmp_path):
    """The shipped cpu preset has kinematic updates off; method full turns them on in every node, so
    states one tracker finds reach the other one through the buffer node."""
    src = save_sequence(standing_box_sequence(40), tmp_path / "noisy.npz")
    state = tmp_path / "buffer_state.npz"
    method = {"refine_preset": "cpu", "method": "full"}
    buf = start_node("buffer_node", "buffer_node", dict(method, num_frames=40, state_out=str(state)), tmp_path)
    # cpu preset: 64 worlds x 32 steps = 2048 samples per iteration; one iteration per tracker (the later
    # one to report adopts what the other found)
    trackers = {
        d: start_node(
            "tracker_node",
            f"tracker_{d}",
            dict(
                method,
                init_policy="none",  # from scratch as before the shipped prior: the exchange, not the prior
                direction=d,
                source=str(src),
                publish_refined=False,
                exit_when_done=True,
                max_samples=2048,
                max_seconds=0.0,
                buffer_wait_s=10.0,
            ),
            tmp_path,
        )
        for d in ("forward", "backward")
    }
    try:
        for proc in trackers.values():
            assert wait_exit(proc, 420, dict(trackers, buffer=buf)) == 0, log_text(proc)
    finally:
        assert stop(buf) == 0, log_text(buf)
    assert "kinematic updates init_target" in log_text(buf)
    with np.load(state) as z:
        filled = (z["slots/score"][:, 1:] > 0).any(1)  # a simulated start slot beside the input frame
    assert filled.sum() > 0  # the buffer node stored updated frames
    adopted = {}
    for d, proc in trackers.items():
        text = log_text(proc)
        assert "method full of preset cpu (dual two, adaptive sampling True, kinematic updates init_target)" in text
        line = [ln for ln in text.splitlines() if "updated frames adopted" in ln][-1]
        adopted[d] = int(line.split(", ")[-1].split()[0])  # "..., M of them from the other direction's tracker"
    # at least one tracker got frames the other one found (which one depends on start-up order)
    assert max(adopted.values()) > 0, adopted
