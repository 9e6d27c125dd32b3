"""A whole HOI sequence <-> the messages of a sequence namespace (CDR bytes, ROS-free).

:class:`SequenceEncoder` turns an :class:`~repho_ros.data.sequence.HOISequence` into the latched
messages (info, mesh), per-frame messages (joints, joint states, object pose, status, markers) and
the end signal, as :class:`StreamMessage` (topic, type, stamp, CDR bytes). Publishers send the bytes
as they are (``Publisher.publish(bytes)``) and bag writers store them, so the wire and the bags hold
identical data. :class:`SequenceAssembler` collects decoded messages back into a sequence, frames
matched by stamp, and says what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from msg_adapters import human, markers, scene, schemas
from msg_adapters.topics import REQUIRED_SUBTOPICS, SEQUENCE_TOPICS, split_topic, topic
from repho_ros.body.skeleton import Skeleton
from repho_ros.data.rotations import matrix_to_quat
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError

_FRAME_SUBS = ("human/joints", "human/joint_states", "object/pose", "frame_status", "markers")


@dataclass
class StreamMessage:
    """One serialised message: full topic name, type ``pkg/msg/Type``, stamp [ns], CDR bytes."""

    topic: str
    type: str
    stamp_ns: int
    data: bytes


class SequenceEncoder:
    """Messages of ``seq`` in ``namespace``; frame ``t`` stamped ``start_stamp_ns + frame_times_s[t]``.

    Args:
        seq: the sequence (validated).
        namespace: e.g. ``/repho/kinematic``.
        start_stamp_ns: stamp of the sequence start [ns].
        with_markers: also encode the MarkerArray per frame.
        with_joint_states: also encode the JointState per frame.
        revision: live-result number carried by the info, every frame status and the end signal
            (None: a one-off sequence, no revision keys); ``final``: no later revision follows.
    """

    def __init__(
        self,
        seq: HOISequence,
        namespace: str,
        start_stamp_ns: int,
        with_markers: bool = True,
        with_joint_states: bool = True,
        revision: int | None = None,
        final: bool = True,
    ):
        self.seq, self.namespace = seq, namespace
        self.revision, self.final = revision, bool(final)
        self.start_stamp_ns = int(start_stamp_ns)
        self.stamps_ns = scene.frame_stamps_ns(start_stamp_ns, seq.frame_times_s)
        self.with_markers, self.with_joint_states = with_markers, with_joint_states
        skel = Skeleton.mean_shape()
        self._pos, rot = skel.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
        self._quat = matrix_to_quat(rot)
        self._hand_dist = scene.hand_object_distances(seq, self._pos)
        self._triangles = None
        color_key = namespace.rstrip("/").rsplit("/", 1)[-1]
        self._color = markers.COLORS.get(color_key, markers.COLORS["kinematic"])

    @property
    def num_frames(self) -> int:
        return self.seq.num_frames

    def _msg(self, sub: str, stamp_ns: int, payload: dict) -> StreamMessage:
        typ = SEQUENCE_TOPICS[sub][0]
        return StreamMessage(topic(self.namespace, sub), typ, int(stamp_ns), schemas.encode(typ, payload))

    def latched(self) -> list[StreamMessage]:
        """Sequence info and object mesh."""
        return [
            self._msg(
                "sequence_info", self.start_stamp_ns, scene.info_msg(self.seq, self.start_stamp_ns, self.revision)
            ),
            self._msg("object_mesh", self.start_stamp_ns, scene.mesh_msg(self.seq.obj.mesh)),
        ]

    def frame(self, t: int) -> list[StreamMessage]:
        """The per-frame messages of frame ``t`` (all with the same stamp)."""
        seq, stamp = self.seq, int(self.stamps_ns[t])
        joints = {
            "header": human.header(stamp),
            "poses": [human.pose_dict(self._pos[t, j], self._quat[t, j]) for j in range(self._pos.shape[1])],
        }
        out = [self._msg("human/joints", stamp, joints)]
        if self.with_joint_states:
            out.append(self._msg("human/joint_states", stamp, human.joint_states_msg(seq.human.pose_aa[t], stamp)))
        out.append(self._msg("object/pose", stamp, scene.object_pose_msg(seq.obj.rot[t], seq.obj.trans_m[t], stamp)))
        out.append(
            self._msg(
                "frame_status",
                stamp,
                scene.status_msg(t, bool(seq.valid[t]), self._hand_dist[t], stamp, seq.name, self.revision),
            )
        )
        if self.with_markers:
            if self._triangles is None:
                self._triangles = markers.template_triangles(seq.obj.mesh.vertices, seq.obj.mesh.faces)
            out.append(
                self._msg(
                    "markers",
                    stamp,
                    markers.markers_msg(
                        self._pos[t],
                        seq.obj.rot[t],
                        seq.obj.trans_m[t],
                        seq.obj.scale,
                        self._triangles,
                        stamp,
                        self._color,
                    ),
                )
            )
        return out

    def end(self, frames_published: int | None = None, loop: int = 0) -> StreamMessage:
        """The end-of-sequence signal."""
        n = self.num_frames if frames_published is None else frames_published
        last = int(self.stamps_ns[-1])
        return self._msg(
            "end_of_sequence", last, scene.end_msg(self.seq.name, self.num_frames, n, loop, self.revision, self.final)
        )

    def all_messages(self, loop: int = 0) -> list[StreamMessage]:
        """Latched, then every frame in order, then the end signal."""
        out = self.latched()
        for t in range(self.num_frames):
            out += self.frame(t)
        out.append(self.end(loop=loop))
        return out


@dataclass
class _Frame:
    pose_aa: np.ndarray | None = None
    trans_m: np.ndarray | None = None
    obj: tuple | None = None
    status: dict | None = None


@dataclass
class SequenceAssembler:
    """Collects one sequence's messages (any order) and rebuilds the :class:`HOISequence`.

    Frames are matched to indices by their stamp (``sequence_info`` gives start and frame times);
    frames that arrive before the info are kept by stamp until it does.
    """

    namespace: str
    info: dict | None = None
    mesh: object = None
    end: dict | None = None
    _by_stamp: dict = field(default_factory=dict)

    def add(self, topic_name: str, data: bytes | None = None, msg=None) -> str | None:
        """Add one message (CDR ``data`` or an already decoded ``msg``); returns its sub-topic, None if not ours.

        Raises :class:`InputError` naming the topic for a message that does not decode or is invalid.
        """
        split = split_topic(topic_name)
        if split is None or split[0].rstrip("/") != self.namespace.rstrip("/"):
            return None
        sub = split[1]
        if msg is None:
            msg = schemas.decode(SEQUENCE_TOPICS[sub][0], data, topic_name)
        if sub == "sequence_info":
            self.info = scene.info_from_msg(msg, topic_name)
        elif sub == "object_mesh":
            self.mesh = scene.mesh_from_msg(msg, topic_name)
        elif sub == "end_of_sequence":
            self.end = scene.end_from_msg(msg, topic_name)
        elif sub in _FRAME_SUBS and sub != "markers":
            frame = self._by_stamp.setdefault(human.stamp_to_ns(msg.header.stamp), _Frame())
            if sub == "human/joints":
                pos, rot = human.joint_frames_from_msg(msg, topic_name)
                frame.pose_aa, frame.trans_m = human.smplh_from_joint_frames(pos, rot)
            elif sub == "human/joint_states":
                human.hinges_from_joint_states(msg, topic_name)  # checked; the pose comes from the joints
            elif sub == "object/pose":
                frame.obj = scene.object_pose_from_msg(msg, topic_name)
            else:
                frame.status = scene.status_from_msg(msg, topic_name)
        return sub

    def frame_stamps_ns(self) -> np.ndarray | None:
        """(T,) expected frame stamps, once the info is known."""
        if self.info is None:
            return None
        return scene.frame_stamps_ns(self.info["start_stamp_ns"], self.info["frame_times_s"])

    def missing(self) -> dict[str, list[int] | bool]:
        """What is still missing: ``{sub-topic: [frame indices]}`` for per-frame topics, True for latched."""
        out: dict[str, list[int] | bool] = {}
        if self.info is None:
            out["sequence_info"] = True
        if self.mesh is None:
            out["object_mesh"] = True
        stamps = self.frame_stamps_ns()
        if stamps is None:
            return out
        checks = {"human/joints": "pose_aa", "object/pose": "obj", "frame_status": "status"}
        for sub, attr in checks.items():
            miss = [t for t, s in enumerate(stamps) if getattr(self._by_stamp.get(int(s)), attr, None) is None]
            if miss:
                out[sub] = miss
        return out

    @property
    def num_frames_received(self) -> int:
        """Frames with joints, object pose and status."""
        stamps = self.frame_stamps_ns()
        if stamps is None:
            return 0
        return sum(
            1
            for s in stamps
            if (f := self._by_stamp.get(int(s))) is not None
            and f.pose_aa is not None
            and f.obj is not None
            and f.status is not None
        )

    @property
    def complete(self) -> bool:
        return not self.missing()

    def to_sequence(self) -> HOISequence:
        """The rebuilt sequence; raises :class:`InputError` naming the first missing topic and frames."""
        missing = self.missing()
        if missing:
            sub, frames = next(iter(missing.items()))
            what = (
                "never received"
                if frames is True
                else (f"missing {len(frames)} of {self.info['num_frames']} frames (first {frames[:5]})")
            )
            raise InputError(topic(self.namespace, sub), what)
        info = self.info
        frames = [self._by_stamp[int(s)] for s in self.frame_stamps_ns()]
        pose_aa = np.stack([f.pose_aa for f in frames])
        seq = HOISequence(
            name=str(info["name"]),
            fps=float(info["fps"]),
            frame_times_s=np.asarray(info["frame_times_s"], float),
            valid=np.array([f.status["valid"] for f in frames], bool),
            human=HumanMotion(
                pose_aa,
                np.asarray(info["betas"], float),
                np.stack([f.trans_m for f in frames]),
                str(info.get("gender", "neutral")),
            ),
            obj=ObjectMotion(
                str(info["obj_name"]),
                self.mesh,
                np.stack([f.obj[0] for f in frames]),
                np.stack([f.obj[1] for f in frames]),
                float(info["obj_scale"]),
            ),
            world_from_source=np.asarray(info.get("world_from_source", np.eye(4)), float),
            meta=dict(info.get("meta", {})),
        )
        return seq.validate(self.namespace)


__all__ = ["StreamMessage", "SequenceEncoder", "SequenceAssembler", "REQUIRED_SUBTOPICS"]
