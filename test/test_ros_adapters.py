"""Message adapters: frame <-> standard messages round trips, CDR compatibility with rclpy and rosbags."""

from __future__ import annotations

import numpy as np
import pytest

from msg_adapters import human, scene, schemas
from msg_adapters.stream import SequenceAssembler, SequenceEncoder
from msg_adapters.topics import matches, sequence_topics, split_topic
from repho_ros.body.skeleton import LEFT_HAND, Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, rotation_angle_between
from repho_ros.errors import InputError
from test.fixtures import standing_box_sequence

START_NS = 1_700_000_000_123_456_789


def random_pose(rng, num_frames=1, max_angle=2.5):
    axis = rng.normal(size=(num_frames, 52, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return axis * rng.uniform(0.0, max_angle, size=(num_frames, 52, 1))


def test_joint_frames_recover_smplh_params(rng):
    skel = Skeleton.mean_shape()
    pose = random_pose(rng)[0]
    trans = np.array([0.3, -1.2, 0.05])
    msg = schemas.decode(
        "geometry_msgs/msg/PoseArray",
        schemas.encode("geometry_msgs/msg/PoseArray", human.joints_msg(pose, trans, START_NS)),
    )
    assert msg.header.frame_id == "world" and human.stamp_to_ns(msg.header.stamp) == START_NS
    pos, rot = human.joint_frames_from_msg(msg)
    pose_back, trans_back = human.smplh_from_joint_frames(pos, rot)
    # SMPL-H params: every local rotation within 1e-6 rad, the axis-angle vectors too (angles < pi here)
    angle = rotation_angle_between(axis_angle_to_matrix(pose), axis_angle_to_matrix(pose_back))
    assert angle.max() < 1e-6
    assert np.abs(pose_back - pose).max() < 1e-6
    assert np.abs(trans_back - trans).max() < 1e-12
    # the poses rebuilt from the recovered params match the published ones within 1e-9
    pos2, rot2 = skel.forward_kinematics(pose_back, trans_back)
    assert np.abs(pos2 - pos).max() < 1e-9 and np.abs(rot2 - rot).max() < 1e-9


def test_joint_states_are_the_hinge_angles(rng):
    pose = random_pose(rng, max_angle=3.0)[0]
    msg = schemas.decode(
        "sensor_msgs/msg/JointState",
        schemas.encode("sensor_msgs/msg/JointState", human.joint_states_msg(pose, START_NS)),
    )
    assert list(msg.name[:4]) == ["left_hip_x", "left_hip_z", "left_hip_y", "right_hip_x"] and len(msg.name) == 153
    back = human.pose_aa_from_joint_states(msg, pose[0])
    angle = rotation_angle_between(axis_angle_to_matrix(back), axis_angle_to_matrix(pose))
    assert angle.max() < 1e-6
    # hand-checkable: 0.4 rad about the left knee's x axis is hinge (0.4, 0, 0) (joint 4 = 4th hinge triple)
    pose[4] = [0.4, 0.0, 0.0]
    knee = human.hinges_from_joint_states(
        schemas.decode(
            "sensor_msgs/msg/JointState",
            schemas.encode("sensor_msgs/msg/JointState", human.joint_states_msg(pose, START_NS)),
        )
    )[9:12]
    assert np.abs(knee - [0.4, 0.0, 0.0]).max() < 1e-12


def test_joint_states_missing_joint_is_named():
    msg = schemas.decode(
        "sensor_msgs/msg/JointState",
        schemas.encode("sensor_msgs/msg/JointState", {"name": ["pelvis_x"], "position": [0.0]}),
    )
    with pytest.raises(InputError, match=r"joint_states \[name\]: missing joint names"):
        human.hinges_from_joint_states(msg, "joint_states")


def test_pose_array_wrong_count_and_bad_quaternion_are_errors():
    msg = schemas.decode(
        "geometry_msgs/msg/PoseArray", schemas.encode("geometry_msgs/msg/PoseArray", {"poses": [{}] * 3})
    )
    with pytest.raises(InputError, match="expected 52 joint poses, got 3"):
        human.joint_frames_from_msg(msg, "/t")
    bad = {"poses": [{"orientation": {"w": 2.0}}] * 52}
    msg = schemas.decode("geometry_msgs/msg/PoseArray", schemas.encode("geometry_msgs/msg/PoseArray", bad))
    with pytest.raises(InputError, match="unit quaternion"):
        human.joint_frames_from_msg(msg, "/t")


def test_object_pose_mesh_info_end_round_trip(rng):
    seq = standing_box_sequence(5)
    rot = axis_angle_to_matrix(np.array([0.3, -0.2, 1.1]))
    msg = schemas.decode(
        "geometry_msgs/msg/PoseStamped",
        schemas.encode(
            "geometry_msgs/msg/PoseStamped", scene.object_pose_msg(rot, np.array([1.0, 2.0, 0.15]), START_NS)
        ),
    )
    rot2, t2 = scene.object_pose_from_msg(msg)
    assert np.abs(rot2 - rot).max() < 1e-12 and np.array_equal(t2, [1.0, 2.0, 0.15])
    mesh = scene.mesh_from_msg(
        schemas.decode("shape_msgs/msg/Mesh", schemas.encode("shape_msgs/msg/Mesh", scene.mesh_msg(seq.obj.mesh)))
    )
    np.testing.assert_array_equal(mesh.vertices, seq.obj.mesh.vertices)
    np.testing.assert_array_equal(mesh.faces, seq.obj.mesh.faces)
    seq.human.betas = rng.normal(size=10)
    info = scene.info_from_msg(
        schemas.decode("std_msgs/msg/String", schemas.encode("std_msgs/msg/String", scene.info_msg(seq, START_NS)))
    )
    assert info["num_frames"] == 5 and info["start_stamp_ns"] == START_NS and info["obj_name"] == "boxmedium"
    np.testing.assert_array_equal(info["betas"], seq.human.betas)  # JSON keeps float64 exactly
    end = scene.end_from_msg(
        schemas.decode("std_msgs/msg/String", schemas.encode("std_msgs/msg/String", scene.end_msg("x", 5, 5)))
    )
    assert end["num_frames"] == 5 and end["frames_published"] == 5


def test_frame_stamps_are_start_plus_frame_time():
    stamps = scene.frame_stamps_ns(START_NS, np.arange(4) / 30.0)
    assert list(stamps - START_NS) == [0, 33_333_333, 66_666_667, 100_000_000]


def test_hand_contact_distance_against_a_box_above_the_left_hand():
    seq = standing_box_sequence(2, box_size_m=1.0)
    joints, _ = Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    left = joints[0, list(LEFT_HAND)]
    # a 1 m box whose bottom face is 4 cm above the highest left-hand joint, centred over the wrist
    bottom = left[:, 2].max() + 0.04
    seq.obj.trans_m[:] = [left[0, 0] + 0.1, left[0, 1], bottom + 0.5]
    dist = scene.hand_object_distances(seq, joints)
    assert dist[0, 0] == pytest.approx(0.04, abs=1e-9)
    assert dist[0, 1] > 0.3  # the right hand is on the other side of the body
    status = scene.status_from_msg(
        schemas.decode(
            "diagnostic_msgs/msg/DiagnosticArray",
            schemas.encode(
                "diagnostic_msgs/msg/DiagnosticArray", scene.status_msg(7, False, np.array([0.01, 0.4]), START_NS)
            ),
        )
    )
    assert status == {
        "frame_index": 7,
        "valid": False,
        "contact_left_hand": True,
        "contact_right_hand": False,
        "hand_object_dist_left_m": 0.01,
        "hand_object_dist_right_m": 0.4,
    }


def test_sequence_stream_round_trip_any_order(rng):
    seq = standing_box_sequence(12)
    seq.human.pose_aa = seq.human.pose_aa + 0.3 * random_pose(rng, 12, 1.0)
    seq.valid[[3, 4]] = False
    seq.meta = {"source": "test"}
    enc = SequenceEncoder(seq, "/repho/kinematic", START_NS)
    msgs = enc.all_messages()
    assert len(msgs) == 2 + 12 * 5 + 1
    frame3 = enc.frame(3)
    assert len({m.stamp_ns for m in frame3}) == 1 and frame3[0].stamp_ns == START_NS + 100_000_000
    asm = SequenceAssembler("/repho/kinematic")
    order = rng.permutation(len(msgs))
    for i in order[: len(msgs) // 2]:
        asm.add(msgs[i].topic, msgs[i].data)
    assert not asm.complete
    for i in order[len(msgs) // 2 :]:
        asm.add(msgs[i].topic, msgs[i].data)
    assert asm.complete and asm.end["num_frames"] == 12
    out = asm.to_sequence()
    assert np.abs(out.human.pose_aa - seq.human.pose_aa).max() < 1e-9  # via the joint frames (quaternions)
    assert np.abs(out.human.trans_m - seq.human.trans_m).max() < 1e-12
    assert np.abs(out.obj.rot - seq.obj.rot).max() < 1e-12
    np.testing.assert_array_equal(out.obj.trans_m, seq.obj.trans_m)
    np.testing.assert_array_equal(out.valid, seq.valid)
    np.testing.assert_array_equal(out.frame_times_s, seq.frame_times_s)
    assert out.meta == {"source": "test"} and out.name == seq.name


def test_assembler_names_the_missing_topic_and_frames():
    seq = standing_box_sequence(6)
    enc = SequenceEncoder(seq, "/repho/kinematic", START_NS, with_markers=False)
    asm = SequenceAssembler("/repho/kinematic")
    for m in enc.latched() + [m for t in range(4) for m in enc.frame(t)]:
        asm.add(m.topic, m.data)
    assert asm.missing()["human/joints"] == [4, 5] and asm.num_frames_received == 4
    with pytest.raises(InputError, match=r"/repho/kinematic/human/joints: missing 2 of 6 frames \(first \[4, 5\]\)"):
        asm.to_sequence()
    assert asm.add("/other/topic", b"") is None


def test_bad_bytes_raise_input_error_naming_topic():
    with pytest.raises(InputError, match="/repho/kinematic/human/joints: cannot decode"):
        SequenceAssembler("/repho/kinematic").add("/repho/kinematic/human/joints", b"\x00\x01\x00\x00\xff")


@pytest.mark.ros
def test_cdr_bytes_match_rclpy_and_rosbags(rng):
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore

    pose = random_pose(rng)[0]
    data = schemas.encode("geometry_msgs/msg/PoseArray", human.joints_msg(pose, np.zeros(3), START_NS))
    ros_msg = deserialize_message(data, PoseArray)
    assert ros_msg.header.frame_id == "world" and len(ros_msg.poses) == 52
    typestore = get_typestore(Stores.ROS2_JAZZY)
    rb = typestore.deserialize_cdr(data, "geometry_msgs/msg/PoseArray")
    assert rb.poses[5].orientation.w == ros_msg.poses[5].orientation.w


def test_message_definitions_parse_in_rosbags_and_have_hashes():
    from rosbags.typesys import get_types_from_msg

    for typ in {spec[0] for spec in sequence_topics("/repho/kinematic").values()}:
        text = schemas.message_definition(typ)
        assert text.count("=" * 80) == text.count("\nMSG: ")
        types = get_types_from_msg(text, typ)
        assert typ in types
        assert schemas.type_hash(typ).startswith("RIHS01_")
    assert "MSG: geometry_msgs/Point" in schemas.message_definition("visualization_msgs/msg/MarkerArray")


def test_topic_helpers():
    assert split_topic("/repho/refined/human/joints") == ("/repho/refined", "human/joints")
    assert split_topic("/repho/refined/other") is None
    assert matches("/repho/refined/human/joints", ["/repho/refined"])
    assert not matches("/repho/refinedx/a", ["/repho/refined"])
    assert matches("/repho/kinematic/sequence_info", ["/repho/kinematic/sequence_info"])


def test_markers_message_counts():
    seq = standing_box_sequence(2)
    enc = SequenceEncoder(seq, "/repho/refined", START_NS)
    data = [m for m in enc.frame(0) if m.topic.endswith("/markers")][0].data
    msg = schemas.decode("visualization_msgs/msg/MarkerArray", data)
    lines, spheres, mesh = msg.markers
    assert (lines.type, len(lines.points)) == (5, 2 * 51)
    assert (spheres.type, len(spheres.points)) == (7, 52)
    assert (mesh.type, len(mesh.points)) == (11, 3 * len(seq.obj.mesh.faces))
    assert mesh.pose.position.y == pytest.approx(-0.6) and lines.color.g > lines.color.b  # refined = green
