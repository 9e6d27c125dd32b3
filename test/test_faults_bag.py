"""Crashed recordings and odd bags: a ``.part`` is read up to its last complete chunk, recovered into a
finished bag, and described; other bag mistakes end in one clear line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from msg_adapters import schemas
from msg_adapters.bagfile import BagWriter, qos_profile_dict
from msg_adapters.stream import SequenceEncoder
from repho_ros.cli.main import main
from test.fixtures import standing_box_sequence


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def assert_one_line(err: str) -> None:
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def write_messages(writer: BagWriter, msgs, num_frames: int) -> int:
    for msg in msgs:
        if not writer.has_topic(msg.topic):
            writer.add_topic(msg.topic, msg.type, [qos_profile_dict()])
        writer.write(msg.topic, msg.data, msg.stamp_ns)
    return len(msgs)


def crashed_recording(path: Path, frames_flushed: int, num_frames: int = 20) -> tuple[Path, int]:
    """A ``.part`` the way a SIGKILLed recorder leaves it: the sequence's first ``frames_flushed`` frames
    in flushed chunks, then a chunk cut in the middle. Returns (path, messages in complete chunks)."""
    seq = standing_box_sequence(num_frames)
    msgs = list(SequenceEncoder(seq, "/repho/kinematic", 0).all_messages())
    stamps = sorted({m.stamp_ns for m in msgs if m.topic.endswith("object/pose")})
    per_frame = ("object/pose", "human/joints", "human/joint_states", "frame_status", "markers", "end_of_sequence")
    if frames_flushed >= num_frames:
        early = msgs
    else:
        early = [m for m in msgs if not m.topic.endswith(per_frame) or m.stamp_ns < stamps[frames_flushed]]
    w = BagWriter(path, chunk_size=1 << 30)
    kept = write_messages(w, early, num_frames)
    w.flush()
    flushed_size = path.stat().st_size
    w.add_topic("/repho/kinematic/blob", "std_msgs/msg/String", [qos_profile_dict()])
    rng = np.random.default_rng(0)
    for i in range(20):  # incompressible, so the cut lands inside this chunk
        w.write(
            "/repho/kinematic/blob", schemas.encode("std_msgs/msg/String", {"data": rng.bytes(2000).hex()}), 10**12 + i
        )
    w.flush()
    full = path.read_bytes()
    path.write_bytes(full[: flushed_size + (len(full) - flushed_size) // 2])
    return path, kept


def test_info_export_and_recover_read_a_crashed_part(tmp_path, capsys):
    part, kept = crashed_recording(tmp_path / "rec.mcap.part", frames_flushed=20)
    before = part.read_bytes()
    code, out, err = run_cli(capsys, "bag", "info", part, "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["complete"] is False and info["messages"] == kept
    assert info["sequence_summary"]["/repho/kinematic"]["complete"] is True
    code, out, err = run_cli(capsys, "bag", "export", part, "--out", tmp_path / "seq.npz")
    assert code == 0, err
    assert "20 frames" in out
    code, out, err = run_cli(capsys, "bag", "recover", part)
    assert code == 0, err
    recovered = tmp_path / "rec.mcap"
    assert f"{kept} messages" in out and "bytes (an unfinished chunk) were lost" in out
    from mcap.reader import make_reader

    with open(recovered, "rb") as f:  # finished and indexed: the seeking reader opens it
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == kept
        assert sum(1 for _ in reader.iter_messages()) == kept
    assert part.read_bytes() == before  # the .part is left as it was
    code, out, err = run_cli(capsys, "bag", "recover", part)
    assert code == 2 and "already exists" in err
    assert_one_line(err)


def test_info_describes_a_partial_recording(tmp_path, capsys):
    part, _ = crashed_recording(tmp_path / "half.mcap.part", frames_flushed=8)
    code, out, err = run_cli(capsys, "bag", "info", part)
    assert code == 0, err
    assert "unfinished recording" in out
    line = next(ln for ln in out.splitlines() if "sequence /repho/kinematic" in ln)
    assert "incomplete: 8 of 20 frames received" in line and "12 object/pose" in line
    code, out, err = run_cli(capsys, "bag", "export", part, "--out", tmp_path / "x.npz")
    assert code == 2 and "missing" in err
    assert_one_line(err)


def test_bag_mistakes_end_in_one_clear_line(tmp_path, capsys):
    other = tmp_path / "chatter.mcap"
    w = BagWriter(other)
    w.add_topic("/chatter", "std_msgs/msg/String", [qos_profile_dict()])
    w.write("/chatter", schemas.encode("std_msgs/msg/String", {"data": "hi"}), 5)
    w.finish()
    code, _, err = run_cli(capsys, "bag", "export", other, "--out", tmp_path / "x.npz")
    assert code == 2 and "holds no sequence" in err and "[]" not in err
    assert_one_line(err)
    folder = tmp_path / "rosbag2_folder"
    folder.mkdir()
    code, _, err = run_cli(capsys, "bag", "info", folder)
    assert code == 2 and "is a folder" in err and "not found" not in err
    assert_one_line(err)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(crashed_recording(tmp_path / "c.mcap.part", 20)[0].read_bytes())
    code, _, err = run_cli(capsys, "bag", "info", cut)
    assert code == 2 and "bag recover" in err
    assert_one_line(err)


def test_recover_refuses_junk_with_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.mcap.part"
    junk.write_bytes(b"no mcap here" * 10)
    code, _, err = run_cli(capsys, "bag", "recover", junk)
    assert code == 2 and "corrupt or truncated" in err
    assert_one_line(err)
    assert not (tmp_path / "junk.mcap").exists()
