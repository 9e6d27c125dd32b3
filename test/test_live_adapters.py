"""msg_adapters/live.py: an input namespace followed frame by frame (bad streams reported, not fatal) and
single frames encoded in /repho/refined's layout."""

from __future__ import annotations

import json

import numpy as np

from msg_adapters import scene, schemas
from msg_adapters.live import FrameFollower, LiveEncoder
from msg_adapters.stream import SequenceAssembler, SequenceEncoder
from test.fixtures import standing_box_sequence

NS = "/repho/kinematic"


def frame_messages(n: int = 60):
    seq = standing_box_sequence(n)
    enc = SequenceEncoder(seq, NS, 10**9)
    return seq, enc, enc.latched(), [enc.frame(t) for t in range(n)]


def feed(follower, msgs):
    frames, problems = [], []
    for m in msgs:
        f, p = follower.add(m.topic, m.data)
        frames += f
        problems += p
    return [f.index for f in frames], [str(p) for p in problems]


def test_frames_come_as_they_complete_and_encode_back_to_the_sequence():
    seq, enc, latched, per_frame = frame_messages(10)
    fol = FrameFollower(NS)
    assert feed(fol, per_frame[0] + per_frame[1]) == ([], [])  # before the info: kept by stamp
    assert feed(fol, latched) == ([0, 1], [])
    assert feed(fol, per_frame[2][:2]) == ([], [])  # joints and joint states: not complete yet
    assert feed(fol, per_frame[2][2:]) == ([2], [])
    assert feed(fol, [m for f in per_frame[3:] for m in f]) == (list(range(3, 10)), [])
    assert fol.ended
    live = LiveEncoder("/repho/live", fol.info, fol.assembler.mesh)
    asm = SequenceAssembler("/repho/live")
    msgs = live.latched()
    h, o = seq.human, seq.obj
    for t in range(10):
        msgs += live.frame(t, int(enc.stamps_ns[t]), h.pose_aa[t], h.trans_m[t], o.rot[t], o.trans_m[t], t != 4)
    msgs.append(live.end(10))
    for m in msgs:
        asm.add(m.topic, m.data)
    out = asm.to_sequence()
    np.testing.assert_allclose(out.human.pose_aa, seq.human.pose_aa, atol=1e-9)
    assert out.valid.tolist() == [t != 4 for t in range(10)] and asm.info["revision"] == 0
    assert asm.end["revision"] == 0 and asm.end["final"] is False
    assert [m.stamp_ns for m in msgs if m.topic.endswith("frame_status")] == enc.stamps_ns.tolist()


def test_bad_streams_are_reported_with_the_topic_and_the_frame_dropped():
    seq, enc, latched, per_frame = frame_messages(60)
    fol = FrameFollower(NS, gap_s=1.0)
    feed(fol, latched + [m for f in per_frame[:5] for m in f])
    # out of order: frame 6, then frame 5
    assert feed(fol, per_frame[6]) == ([6], [])
    got, problems = feed(fol, per_frame[5])
    assert got == [] and len(problems) == 1
    assert problems[0].startswith("/repho/kinematic/frame_status: frame 5 arrived after frame 6 (out of order)")
    # a gap: frame 6 -> 40 is 34 / 30 = 1.13 s
    got, problems = feed(fol, per_frame[40])
    assert got == [40] and problems == [
        "/repho/kinematic/frame_status: a gap of 1.13 s (> 1 s) after frame 6: frames 7-39 never came; "
        "tracking restarts at 40"
    ]
    # NaN in the object pose of frame 41: one problem, the frame never completes
    bad = scene.object_pose_msg(np.eye(3), np.array([np.nan, 0.0, 0.0]), int(enc.stamps_ns[41]))
    nan_msg = [m for m in per_frame[41] if not m.topic.endswith("object/pose")]
    data = schemas.encode("geometry_msgs/msg/PoseStamped", bad)
    got, problems = feed(fol, nan_msg)
    got2, problems2 = fol.add(f"{NS}/object/pose", data)
    assert got == [] and got2 == [] and len(problems2) == 1
    assert str(problems2[0]).startswith("/repho/kinematic/object/pose [pose]: non-finite object pose")
    # another object's sequence info: reported, the stream followed goes on
    info = json.loads(schemas.decode("std_msgs/msg/String", latched[0].data).data)
    other = schemas.encode("std_msgs/msg/String", {"data": json.dumps(dict(info, obj_name="chairwood"))})
    got, problems = fol.add(f"{NS}/sequence_info", other)
    assert got == [] and problems[0].problem.startswith("another object (chairwood, 60 frames) while following")
    assert feed(fol, per_frame[42]) == ([42], [])
    # the hand-over: frames that never came hold the previous one and are invalid
    out = fol.sequence()
    assert out.num_frames == 60
    assert np.flatnonzero(out.valid).tolist() == [0, 1, 2, 3, 4, 5, 6, 40, 42]  # 5 came late, for the offline run
