"""Revisions of a republished namespace (live results): bookkeeping and the recorder's bag rewrite (ROS-free)."""

from __future__ import annotations

import json

import numpy as np

from msg_adapters import schemas
from msg_adapters.bagfile import BagWriter, bag_info, read_messages, read_sequences, sequence_qos
from msg_adapters.revisions import RevisionCollector, header_stamp_ns, keep_last_revision
from msg_adapters.scene import end_from_msg, info_from_msg, status_from_msg
from msg_adapters.stream import SequenceEncoder
from msg_adapters.topics import SEQUENCE_TOPICS, split_topic
from test.fixtures import standing_box_sequence

NS = "/repho/refined"
T = 6
START_NS = 1_000_000_000


def revision_messages(rev: int, final: bool = False, shift_m: float = 0.0):
    seq = standing_box_sequence(T)
    seq.human.trans_m[:, 0] += shift_m  # each revision differs, so the test sees which one it got
    return SequenceEncoder(seq, NS, START_NS, with_markers=True, revision=rev, final=final).all_messages()


def test_revision_keys_in_info_status_and_end():
    msgs = {m.topic: m for m in revision_messages(3, final=True)}
    decode = lambda sub: schemas.decode(SEQUENCE_TOPICS[sub][0], msgs[f"{NS}/{sub}"].data)  # noqa: E731
    assert info_from_msg(decode("sequence_info"))["revision"] == 3
    assert status_from_msg(decode("frame_status"))["revision"] == 3
    end = end_from_msg(decode("end_of_sequence"))
    assert end["revision"] == 3 and end["final"] is True and end["num_frames"] == T
    one_off = {m.topic: m for m in SequenceEncoder(standing_box_sequence(T), NS, START_NS).all_messages()}
    assert "revision" not in json.loads(
        schemas.decode("std_msgs/msg/String", one_off[f"{NS}/end_of_sequence"].data).data
    )
    stamp = START_NS + round((T - 1) / 30.0 * 1e9)  # the last frame's message was kept per topic
    assert header_stamp_ns(msgs[f"{NS}/human/joints"].data) == stamp
    assert header_stamp_ns(msgs[f"{NS}/markers"].data, array=True) == stamp


def test_collector_finds_complete_revisions_and_skips_a_mixed_history():
    col = RevisionCollector(NS)
    t_ns = 0
    # a late subscriber's history: revision 1's frames 2.., then revision 2 complete (1 s later), revision 3 cut off
    first = [m for m in revision_messages(1, shift_m=0.1) if split_topic(m.topic)[1] not in ("sequence_info",)]
    per_topic_skip = {}
    for m in first:
        sub = split_topic(m.topic)[1]
        if SEQUENCE_TOPICS[sub][1] == "frames":
            per_topic_skip[sub] = per_topic_skip.get(sub, 0) + 1
            if per_topic_skip[sub] <= 2:
                continue
        col.add(m.topic, m.data, t_ns)
        t_ns += 1000
    t_ns += 1_000_000_000
    for m in revision_messages(2, shift_m=0.2):
        col.add(m.topic, m.data, t_ns)
        t_ns += 1000
    t_ns += 1_000_000_000
    for m in revision_messages(3, final=True, shift_m=0.3)[:-5]:  # no end signal, last frame missing
        col.add(m.topic, m.data, t_ns)
        t_ns += 1000
    assert col.revisioned() and col.complete_revisions() == [2] and col.final_revision() is None
    seq = col.sequence(2)
    assert seq.num_frames == T
    np.testing.assert_allclose(seq.human.trans_m[:, 0] - standing_box_sequence(T).human.trans_m[:, 0], 0.2, atol=1e-9)


def write_bag(path, revisions):
    writer = BagWriter(path)
    t_ns = START_NS
    for rev, final in revisions:
        for m in revision_messages(rev, final, shift_m=0.1 * rev):
            if not writer.has_topic(m.topic):
                writer.add_topic(m.topic, m.type, [sequence_qos(SEQUENCE_TOPICS[split_topic(m.topic)[1]][1], T)])
            writer.write(m.topic, m.data, t_ns)
            t_ns += 1000
        t_ns += 1_000_000_000
    writer.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
    writer.write("/diagnostics", schemas.encode("diagnostic_msgs/msg/DiagnosticArray", {"status": []}), t_ns)
    writer.finish()
    return path


def test_keep_last_revision_rewrites_the_bag(tmp_path):
    src = write_bag(tmp_path / "all.mcap", [(1, False), (2, False), (3, True)])
    assert bag_info(src)["topics"][f"{NS}/human/joints"]["count"] == 3 * T
    kept = keep_last_revision(src, tmp_path / "last.mcap")
    assert kept == {NS: 3}
    info = bag_info(tmp_path / "last.mcap")
    assert info["topics"][f"{NS}/human/joints"]["count"] == T and info["topics"][f"{NS}/end_of_sequence"]["count"] == 1
    assert info["topics"]["/diagnostics"]["count"] == 1  # other topics are kept whole
    seq = read_sequences(tmp_path / "last.mcap", [NS])[NS]
    base = standing_box_sequence(T).human.trans_m[:, 0]
    np.testing.assert_allclose(seq.human.trans_m[:, 0] - base, 0.3, atol=1e-9)
    old = {m.topic: m for m in read_messages(src)}
    new = {m.topic: m for m in read_messages(tmp_path / "last.mcap")}
    assert new[f"{NS}/human/joints"].schema_text == old[f"{NS}/human/joints"].schema_text
    # a bag without revisions is copied unchanged
    plain = tmp_path / "plain.mcap"
    writer = BagWriter(plain)
    for m in SequenceEncoder(standing_box_sequence(T), NS, START_NS, with_markers=False).all_messages():
        if not writer.has_topic(m.topic):
            writer.add_topic(m.topic, m.type)
        writer.write(m.topic, m.data, m.stamp_ns)
    writer.finish()
    assert keep_last_revision(plain, tmp_path / "plain_copy.mcap") == {}
    assert bag_info(tmp_path / "plain_copy.mcap")["messages"] == bag_info(plain)["messages"]
