"""MCAP bags (rosbag2 layout) and ``repho bag``: round trips, both readers, bad bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msg_adapters import schemas
from msg_adapters.bagfile import (
    BagWriter,
    bag_info,
    qos_profile_dict,
    read_messages,
    read_sequences,
    write_sequence_bag,
)
from repho_ros.cli.main import main as repho_main
from repho_ros.data.io_repho import load_sequence, save_sequence
from repho_ros.errors import InputError
from test.fixtures import standing_box_sequence

START_NS = 1_000_000_000
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def bag(tmp_path):
    seq = standing_box_sequence(10)
    seq.human.trans_m[:, 0] += np.linspace(0, 0.3, 10)
    gt = standing_box_sequence(10)
    path = write_sequence_bag(tmp_path / "s.mcap", {"/repho/kinematic": seq, "/repho/ground_truth": gt}, START_NS)
    return path, seq, gt


def test_sequence_bag_round_trip_and_layout(bag):
    path, seq, gt = bag
    out = read_sequences(path)
    assert sorted(out) == ["/repho/ground_truth", "/repho/kinematic"]
    assert (
        np.abs(out["/repho/kinematic"].human.pose_aa - seq.human.pose_aa).max() < 1e-9
    )  # via the joint frames (quaternions)
    assert np.abs(out["/repho/kinematic"].human.trans_m - seq.human.trans_m).max() < 1e-12
    info = bag_info(path)
    # per namespace: info + mesh + end, and 4 per-frame topics x 10 frames (markers off in bags)
    assert info["messages"] == 2 * (3 + 4 * 10)
    assert info["topics"]["/repho/kinematic/human/joints"] == {"type": "geometry_msgs/msg/PoseArray", "count": 10}
    assert info["start_ns"] == START_NS and info["end_ns"] == START_NS + 300_000_000
    assert not path.with_name(path.name + ".part").exists()


def test_bag_has_rosbag2_mcap_records(bag):
    from mcap.reader import make_reader

    path = bag[0]
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    schema = next(s for s in summary.schemas.values() if s.name == "geometry_msgs/msg/PoseArray")
    assert schema.encoding == "ros2msg" and schema.data.decode() == schemas.message_definition(schema.name)
    chan = next(c for c in summary.channels.values() if c.topic == "/repho/kinematic/object_mesh")
    assert chan.message_encoding == "cdr"
    assert chan.metadata["topic_type_hash"] == schemas.type_hash("shape_msgs/msg/Mesh")
    assert "durability: transient_local" in chan.metadata["offered_qos_profiles"]


def test_both_readers_open_the_bag(bag):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = bag[0]
    decoded = [m for m in read_ros2_messages(str(path)) if m.channel.topic == "/repho/kinematic/object/pose"]
    assert len(decoded) == 10 and decoded[0].ros_msg.header.frame_id == "world"
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == "/repho/kinematic/human/joints"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
        qos = conns[0].ext.offered_qos_profiles[0]
    assert len(msgs) == 10 and len(msgs[0].poses) == 52
    assert qos.depth == 10 and qos.durability.name == "TRANSIENT_LOCAL"


def test_truncated_and_corrupt_bags_raise_one_error(bag, tmp_path):
    data = bag[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"cut.mcap: corrupt or truncated MCAP file"):
        read_sequences(cut)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(InputError, match=r"junk.mcap: corrupt or truncated MCAP file"):
        list(read_messages(junk))
    with pytest.raises(InputError, match="bag file not found"):
        list(read_messages(tmp_path / "none.mcap"))


def test_bag_without_sequence_and_wrong_type_topic(tmp_path):
    path = tmp_path / "other.mcap"
    w = BagWriter(path)
    w.add_topic("/chatter", "std_msgs/msg/String", [qos_profile_dict()])
    w.write("/chatter", schemas.encode("std_msgs/msg/String", {"data": "hi"}), 5)
    w.finish()
    with pytest.raises(InputError, match="no HOI sequence in this bag"):
        read_sequences(path)
    with pytest.raises(InputError, match=r"namespace not in the bag"):
        read_sequences(path, ["/repho/kinematic"])
    wrong = tmp_path / "wrong.mcap"
    w = BagWriter(wrong)
    w.add_topic("/repho/kinematic/sequence_info", "std_msgs/msg/Int32")
    w.write("/repho/kinematic/sequence_info", schemas.encode("std_msgs/msg/Int32", {"data": 3}), 5)
    w.finish()
    with pytest.raises(
        InputError,
        match=r"\[/repho/kinematic/sequence_info\]: topic has type std_msgs/msg/Int32, "
        r"expected std_msgs/msg/String",
    ):
        read_sequences(wrong)


def test_cli_import_info_export(tmp_path, capsys):
    seq = standing_box_sequence(8)
    src = save_sequence(seq, tmp_path / "in.npz")
    out_bag = tmp_path / "b.mcap"
    assert repho_main(["bag", "import", str(src), "--out", str(out_bag), "--gt", str(src)]) == 0
    assert repho_main(["bag", "info", str(out_bag)]) == 0
    text = capsys.readouterr().out
    assert "/repho/kinematic/human/joints" in text and "8 frames at 30 fps" in text
    assert repho_main(["bag", "export", str(out_bag), "--out", str(tmp_path / "back.npz")]) == 0
    back = load_sequence(tmp_path / "back.npz")
    assert np.abs(back.human.pose_aa - seq.human.pose_aa).max() < 1e-9  # via the joint frames (quaternions)
    assert (
        repho_main(["bag", "export", str(out_bag), "--out", str(tmp_path / "x.npz"), "--namespace", "/repho/refined"])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no sequence under /repho/refined" in err[0]


def test_cli_info_on_corrupt_bag_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    assert repho_main(["bag", "info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.mcap" in err[0]


def test_bundled_sample_bags():
    from repho_ros.cli.bag import MAX_SAMPLE_BYTES, SAMPLES
    from repho_ros.nodes.kinematics_publisher import default_source

    bags = sorted((ROOT / "bags").glob("*.mcap"))
    assert [b.stem for b in bags] == sorted(s[0] for s in SAMPLES)
    assert default_source() == ROOT / "bags" / f"{SAMPLES[0][0]}.mcap"
    for path in bags:
        assert path.stat().st_size < MAX_SAMPLE_BYTES
        seqs = read_sequences(path)
        noisy, gt = seqs["/repho/kinematic"], seqs["/repho/ground_truth"]
        assert noisy.num_frames == gt.num_frames >= 90 and noisy.obj.name == gt.obj.name
        assert not noisy.valid.all() and gt.valid.all()  # the noise drops frames; the ground truth has none


def test_make_samples_writes_a_readable_bag(tmp_path, capsys):
    assert repho_main(["bag", "make-samples", "--out", str(tmp_path), "--only", "sit_stool"]) == 0
    assert "sit_stool.mcap" in capsys.readouterr().out
    assert sorted(read_sequences(tmp_path / "sit_stool.mcap")) == ["/repho/ground_truth", "/repho/kinematic"]
