"""Topic names, message types and QoS kinds of the RePHO graph (the README table comes from here).

A *sequence namespace* (``/repho/kinematic``, ``/repho/refined``, ``/repho/ground_truth``) carries
one HOI sequence with these sub-topics:

================== ===================================== ======== ==================================
sub-topic          type                                  QoS      content
================== ===================================== ======== ==================================
sequence_info      std_msgs/msg/String                   latched  JSON ``repho-sequence-info-1``
object_mesh        shape_msgs/msg/Mesh                   latched  object template (mean-centred, m)
human/joints       geometry_msgs/msg/PoseArray           frames   52 SMPL-H joint frames in world
human/joint_states sensor_msgs/msg/JointState            frames   153 hinge angles of joints 1..51 [rad]
object/pose        geometry_msgs/msg/PoseStamped         frames   object centre + rotation in world
frame_status       diagnostic_msgs/msg/DiagnosticArray   frames   frame index, validity, hand contacts
markers            visualization_msgs/msg/MarkerArray    frames   skeleton lines + object mesh
end_of_sequence    std_msgs/msg/String                   latched  JSON ``repho-end-1`` (frame count)
================== ===================================== ======== ==================================

QoS kinds: ``latched`` = RELIABLE + TRANSIENT_LOCAL + KEEP_LAST 1; ``frames`` = RELIABLE +
TRANSIENT_LOCAL + KEEP_LAST (number of frames), so a late subscriber still gets the whole sequence;
``stream`` = RELIABLE + VOLATILE + KEEP_ALL (buffer reports). Recorders subscribe RELIABLE + KEEP_ALL.
"""

from __future__ import annotations

NS_KINEMATIC = "/repho/kinematic"
NS_REFINED = "/repho/refined"
NS_GROUND_TRUTH = "/repho/ground_truth"
NS_BUFFER = "/repho/buffer"

LATCHED, FRAMES, STREAM = "latched", "frames", "stream"

#: sub-topic -> (message type, QoS kind) of a sequence namespace.
SEQUENCE_TOPICS: dict[str, tuple[str, str]] = {
    "sequence_info": ("std_msgs/msg/String", LATCHED),
    "object_mesh": ("shape_msgs/msg/Mesh", LATCHED),
    "human/joints": ("geometry_msgs/msg/PoseArray", FRAMES),
    "human/joint_states": ("sensor_msgs/msg/JointState", FRAMES),
    "object/pose": ("geometry_msgs/msg/PoseStamped", FRAMES),
    "frame_status": ("diagnostic_msgs/msg/DiagnosticArray", FRAMES),
    "markers": ("visualization_msgs/msg/MarkerArray", FRAMES),
    "end_of_sequence": ("std_msgs/msg/String", LATCHED),
}
#: Sub-topics a sequence needs to be rebuilt (markers are for viewers only).
REQUIRED_SUBTOPICS = ("sequence_info", "object_mesh", "human/joints", "object/pose", "frame_status")

#: Buffer exchange topics (see ``msg_adapters.buffer``): name -> (type, QoS kind).
BUFFER_TOPICS: dict[str, tuple[str, str]] = {
    f"{NS_BUFFER}/reports": ("std_msgs/msg/UInt8MultiArray", STREAM),
    f"{NS_BUFFER}/probabilities": ("std_msgs/msg/Float64MultiArray", LATCHED),
    f"{NS_BUFFER}/updates": ("std_msgs/msg/UInt8MultiArray", LATCHED),
}
DIAGNOSTICS_TOPIC = ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
#: std_srvs/srv/Trigger service of a tracker node that republishes its refined sequence.
REPUBLISH_SERVICE = "republish"


def topic(namespace: str, sub: str) -> str:
    """Full topic name of sub-topic ``sub`` in ``namespace`` (``/repho/refined`` + ``human/joints``)."""
    return namespace.rstrip("/") + "/" + sub


def sequence_topics(namespace: str) -> dict[str, tuple[str, str]]:
    """Full topic name -> (type, QoS kind) of a sequence namespace."""
    return {topic(namespace, sub): spec for sub, spec in SEQUENCE_TOPICS.items()}


def split_topic(name: str) -> tuple[str, str] | None:
    """``/repho/refined/human/joints`` -> (``/repho/refined``, ``human/joints``); None if not a sequence topic."""
    for sub in SEQUENCE_TOPICS:
        suffix = "/" + sub
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], sub
    return None


def matches(name: str, selectors: list[str] | tuple[str, ...]) -> bool:
    """True if topic ``name`` equals a selector or lies under one (a namespace prefix)."""
    for sel in selectors:
        sel = sel.rstrip("/") or "/"
        if name == sel or sel == "/" or name.startswith(sel + "/"):
            return True
    return False
