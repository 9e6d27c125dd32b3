"""A sequence namespace followed frame by frame, and single frames encoded as they are simulated (ROS-free).

:class:`FrameFollower` takes the messages of an input namespace (``/repho/kinematic``) as they arrive
and returns each frame as soon as its joints, object pose and status are in (:class:`KinematicFrame`,
frames indexed through ``sequence_info``). A bad stream does not stop it: each problem comes back as
one :class:`~repho_ros.errors.InputError` naming the topic, and the frame or message is dropped (or,
after a gap, delivered so that the tracker starts a new segment):

- a message that does not decode or holds NaN (the adapters' checks);
- a frame older than the last one delivered (out of order);
- a frame more than ``gap_s`` after the previous one (the frames between never came);
- a ``sequence_info`` or ``object_mesh`` of another object (or a new sequence) than the one followed;
- a stamp that is no frame of the ``sequence_info``.

:class:`LiveEncoder` encodes one simulated frame at a time in the layout of
:class:`~msg_adapters.stream.SequenceEncoder` (``/repho/live``: the info and mesh latched, per frame
joints, joint states, object pose, ``frame_status`` with the frame's index and validity, markers; the
end signal), all as revision 0 and with the input frame's stamp.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from msg_adapters import scene, schemas
from msg_adapters.revisions import header_stamp_ns
from msg_adapters.stream import SequenceAssembler, SequenceEncoder, StreamMessage
from msg_adapters.topics import SEQUENCE_TOPICS, split_topic, topic
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.errors import InputError

_COMPLETING = ("human/joints", "object/pose", "frame_status")


@dataclass
class KinematicFrame:
    """One input frame: ``index``, ``stamp_ns``, SMPL-H ``pose_aa`` (52, 3) and ``trans_m`` (3,), object
    ``obj_rot`` (3, 3) and ``obj_trans_m`` (3,) [m], world frame; ``valid`` as the input says."""

    index: int
    stamp_ns: int
    pose_aa: np.ndarray
    trans_m: np.ndarray
    obj_rot: np.ndarray
    obj_trans_m: np.ndarray
    valid: bool


class FrameFollower:
    """Follows one input namespace frame by frame (module doc). ``gap_s``: the longest gap [s]
    between consecutive frames that is not reported."""

    def __init__(self, namespace: str, gap_s: float = 1.0):
        self.namespace, self.gap_s = namespace.rstrip("/"), float(gap_s)
        self.assembler = SequenceAssembler(self.namespace)
        self.last: int | None = None  # index of the last frame delivered
        self.delivered = 0
        self._index: dict[int, int] = {}  # stamp -> frame index
        self._info_key: tuple | None = None
        self._mesh_key: tuple | None = None

    @property
    def info(self) -> dict | None:
        return self.assembler.info

    @property
    def ready(self) -> bool:
        """The info and the mesh are in: a tracker can be built (:meth:`template`)."""
        return self.assembler.info is not None and self.assembler.mesh is not None

    @property
    def ended(self) -> bool:
        """The last frame of the info was delivered (after a lost frame: see :attr:`end_signalled`)."""
        return self.ready and self.last == self.info["num_frames"] - 1

    @property
    def end_signalled(self) -> bool:
        """The end signal arrived (frames sent before it may still be on their way: the reader's
        callbacks do not keep the order of messages across topics)."""
        return self.assembler.end is not None

    def add(self, topic_name: str, data: bytes) -> tuple[list[KinematicFrame], list[InputError]]:
        """One message; returns the frames it completes and the problems it shows (module doc)."""
        split = split_topic(topic_name)
        if split is None or split[0].rstrip("/") != self.namespace:
            return [], []
        sub = split[1]
        try:
            if sub in ("sequence_info", "object_mesh"):
                return self._latched(topic_name, sub, data)
            self.assembler.add(topic_name, data)
        except InputError as exc:
            return [], [exc]
        if sub not in _COMPLETING or self.info is None:
            return [], []
        return self._complete(topic_name, [header_stamp_ns(data)])

    def template(self) -> HOISequence:
        """A two-frame placeholder sequence with the stream's name, fps, body and object (for the model)."""
        info = self.info
        return _one_frame(info, self.assembler.mesh, np.zeros((52, 3)), np.zeros(3), np.eye(3), np.zeros(3), True, 2)

    def sequence(self) -> HOISequence:
        """The whole sequence received so far (the offline hand-over); a frame that never arrived holds the
        previous one (the next one at the start) and is invalid. Raises InputError when no frame did."""
        asm = self.assembler
        stamps = [int(s) for s in asm.frame_stamps_ns()]
        have = [s for s in stamps if _complete(asm._by_stamp.get(s))]
        if not have:
            raise InputError(topic(self.namespace, "human/joints"), "no complete frame arrived")
        filled = dict(asm._by_stamp)
        for i, s in enumerate(stamps):
            if not _complete(filled.get(s)):
                near = next((p for p in reversed(stamps[:i]) if _complete(filled.get(p))), have[0])
                src = filled[near]
                filled[s] = type(src)(src.pose_aa, src.trans_m, src.obj, dict(src.status, valid=False))
        full = SequenceAssembler(self.namespace, asm.info, asm.mesh, asm.end, filled)
        return full.to_sequence()

    # ------------------------------------------------------------------ internals
    def _latched(self, topic_name: str, sub: str, data: bytes):
        msg = schemas.decode(SEQUENCE_TOPICS[sub][0], data, topic_name)
        if sub == "sequence_info":
            info = scene.info_from_msg(msg, topic_name)
            key = (info["obj_name"], float(info["obj_scale"]), int(info["start_stamp_ns"]), int(info["num_frames"]))
            if self._info_key is not None and key != self._info_key:
                what = "another object" if key[:2] != self._info_key[:2] else "another sequence"
                raise InputError(
                    topic_name, f"{what} ({key[0]}, {key[3]} frames) while following {self._info_key[0]}; ignored"
                )
            if self._info_key is not None:
                return [], []
            self._info_key = key
            self.assembler.add(topic_name, msg=msg)
            stamps = self.assembler.frame_stamps_ns()
            self._index = {int(s): i for i, s in enumerate(stamps)}
            return self._complete(topic_name, sorted(self.assembler._by_stamp))  # frames that came first
        mesh = scene.mesh_from_msg(msg, topic_name)
        key = (len(mesh.vertices), len(mesh.faces), round(float(np.abs(mesh.vertices).sum()), 6))
        if self._mesh_key is not None and key != self._mesh_key:
            raise InputError(topic_name, "the object mesh changed while following the stream; ignored")
        if self._mesh_key is None:
            self._mesh_key = key
            self.assembler.mesh = mesh
        return [], []

    def _complete(self, topic_name: str, stamps: list[int]):
        frames: list[KinematicFrame] = []
        problems: list[InputError] = []
        times = self.info["frame_times_s"]
        for stamp in stamps:
            f = self.assembler._by_stamp.get(stamp)
            if not _complete(f):
                continue
            index = self._index.get(stamp)
            if index is None:
                problems.append(InputError(topic_name, f"stamp {stamp} ns is no frame of the sequence_info; dropped"))
                self.assembler._by_stamp.pop(stamp, None)
                continue
            if self.last is not None and index <= self.last:
                problems.append(
                    InputError(topic_name, f"frame {index} arrived after frame {self.last} (out of order); dropped")
                )
                continue
            if self.last is not None and times[index] - times[self.last] > self.gap_s:
                problems.append(
                    InputError(
                        topic_name,
                        f"a gap of {times[index] - times[self.last]:.2f} s (> {self.gap_s:g} s) after frame "
                        f"{self.last}: frames {self.last + 1}-{index - 1} never came; tracking restarts at {index}",
                    )
                )
            rot, trans = f.obj
            frames.append(KinematicFrame(index, stamp, f.pose_aa, f.trans_m, rot, trans, bool(f.status["valid"])))
            self.last = index
            self.delivered += 1
        return frames, problems


def _complete(f) -> bool:
    return f is not None and f.pose_aa is not None and f.obj is not None and f.status is not None


def _one_frame(info: dict, mesh, pose_aa, trans_m, obj_rot, obj_trans_m, valid: bool, copies: int = 1):
    """A sequence of ``copies`` equal frames (times 0, 1/fps, ...) with the info's body and object."""
    fps = float(info["fps"])
    rep = lambda a: np.repeat(np.asarray(a, float)[None], copies, 0)  # noqa: E731
    return HOISequence(
        name=str(info["name"]),
        fps=fps,
        frame_times_s=np.arange(copies) / fps,
        valid=np.full(copies, bool(valid)),
        human=HumanMotion(
            rep(pose_aa), np.asarray(info["betas"], float), rep(trans_m), str(info.get("gender", "neutral"))
        ),
        obj=ObjectMotion(str(info["obj_name"]), mesh, rep(obj_rot), rep(obj_trans_m), float(info["obj_scale"])),
        world_from_source=np.asarray(info.get("world_from_source", np.eye(4)), float),
    )


class LiveEncoder:
    """Messages of single simulated frames under ``namespace`` (module doc).

    Args:
        namespace: e.g. ``/repho/live``.
        info: the input's sequence info (``FrameFollower.info``); mesh: its object template.
        revision: carried by the info, every frame status and the end signal (0: the live frames).
    """

    def __init__(self, namespace: str, info: dict, mesh, revision: int = 0, with_markers: bool = True):
        self.namespace, self.info, self.mesh = namespace.rstrip("/"), dict(info), mesh
        self.revision, self.with_markers = int(revision), with_markers
        self._triangles = None

    def _msg(self, sub: str, stamp_ns: int, payload: dict) -> StreamMessage:
        typ = SEQUENCE_TOPICS[sub][0]
        return StreamMessage(topic(self.namespace, sub), typ, int(stamp_ns), schemas.encode(typ, payload))

    def latched(self) -> list[StreamMessage]:
        """The sequence info (the input's, with ``revision``) and the object mesh."""
        stamp = int(self.info["start_stamp_ns"])
        info = dict(self.info, revision=self.revision, meta=dict(self.info.get("meta", {}), live=True))
        return [
            self._msg("sequence_info", stamp, {"data": json.dumps(info)}),
            self._msg("object_mesh", stamp, scene.mesh_msg(self.mesh)),
        ]

    def frame(self, index: int, stamp_ns: int, pose_aa, trans_m, obj_rot, obj_trans_m, valid: bool):
        """The per-frame messages of one frame, stamped ``stamp_ns``; ``frame_status`` carries ``index``."""
        from msg_adapters import markers

        seq = _one_frame(self.info, self.mesh, pose_aa, trans_m, obj_rot, obj_trans_m, valid)
        enc = SequenceEncoder(seq, self.namespace, stamp_ns, with_markers=self.with_markers, revision=self.revision)
        if self.with_markers:
            if self._triangles is None:
                self._triangles = markers.template_triangles(self.mesh.vertices, self.mesh.faces)
            enc._triangles = self._triangles
        out = []
        for msg in enc.frame(0):
            if msg.topic.endswith("/frame_status"):
                status = scene.status_msg(index, valid, enc._hand_dist[0], stamp_ns, seq.name, self.revision)
                msg = self._msg("frame_status", stamp_ns, status)
            out.append(msg)
        return out

    def end(self, frames_published: int) -> StreamMessage:
        """The end signal: revision 0 is not final (the offline revisions follow on ``/repho/refined``)."""
        stamps = scene.frame_stamps_ns(self.info["start_stamp_ns"], self.info["frame_times_s"])
        msg = scene.end_msg(self.info["name"], self.info["num_frames"], frames_published, 0, self.revision, False)
        return self._msg("end_of_sequence", int(stamps[-1]), msg)


__all__ = ["FrameFollower", "KinematicFrame", "LiveEncoder"]
