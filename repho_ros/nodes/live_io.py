"""``tracker_node mode:=live``: the input followed frame by frame, each simulated frame published at once.

:class:`LiveRelay` subscribes to the input namespace's topics (raw, transient-local), hands each
message to :class:`msg_adapters.live.FrameFollower`, steps a :class:`repho_ros.train.live.LiveTracker`
with every frame it completes and publishes each simulated frame under ``live_namespace`` with
:class:`msg_adapters.live.LiveEncoder` (the layout of ``/repho/refined``, revision 0, the input frame's
stamps). The tracker is built when the input's ``sequence_info`` and ``object_mesh`` are in. At the
input's end (its last frame) the frames still pending are simulated and published,
then the end signal (revision 0, ``final: false``), one summary line (frames, compute per frame,
input stamp -> publish latency), and the received sequence goes to ``on_complete``: the offline
training, whose revisions 1, 2, ... replace the live frames on ``output_namespace``.

A bad stream keeps the node alive: each problem is one error line naming the topic (see
``msg_adapters/live.py``); when the input stops for ``frame_timeout_s``, the pending frames are
published and the node waits for more; after an end signal whose sequence lost frames, it ends once
no frame has come for ``END_QUIET_S``.
"""

from __future__ import annotations

import time

import numpy as np

from msg_adapters.live import FrameFollower, LiveEncoder
from msg_adapters.topics import REQUIRED_SUBTOPICS, SEQUENCE_TOPICS, topic
from repho_ros.errors import InputError
from repho_ros.nodes.common import message_class, qos_for, reader_qos
from repho_ros.train.config import load_refine_config
from repho_ros.train.live import LiveTracker  # the simulation's imports now, not when the first frame waits

#: After the input's end signal, the relay ends once no frame has come for this long [s] (its last frame
#: normally ends it first).
END_QUIET_S = 1.0


class LiveRelay:
    """Live mode of a forward tracker node (module doc).

    Args:
        node: the :class:`~repho_ros.nodes.tracker_node.TrackerNode` (its ``cfg``: a TrackerNodeConfig).
        on_complete: called once with the received :class:`HOISequence` and the input's info dict.
    """

    def __init__(self, node, on_complete):
        self.node, self.cfg, self.on_complete = node, node.cfg, on_complete
        self.follower = FrameFollower(self.cfg.input_namespace, self.cfg.live.max_gap_s)
        self.tracker = None
        self.encoder: LiveEncoder | None = None
        self.pubs: dict = {}
        self.done = False
        self.published = 0
        self.stamps: dict[int, int] = {}  # frame -> input stamp [ns]
        self.compute_s: list[float] = []  # per input frame: tracker work [s]
        self.lag_ns: list[int] = []  # per published frame: publish time - input stamp [ns]
        self._waiting: list = []  # frames that came before the tracker was built
        self._last_rx: float | None = None
        self._stalled = False
        self._subs = []
        for sub in REQUIRED_SUBTOPICS + ("human/joint_states", "end_of_sequence"):
            typ, kind = SEQUENCE_TOPICS[sub]
            name = topic(self.cfg.input_namespace, sub)
            self._subs.append(
                node.create_subscription(
                    message_class(typ), name, lambda data, n=name: self._on_message(n, data), reader_qos(kind), raw=True
                )
            )
        self._timer = node.create_timer(0.25, self._check_stall)
        t0 = time.perf_counter()
        self._warm_up()
        node.get_logger().info(f"live: simulation warmed up in {time.perf_counter() - t0:.1f} s")
        node.get_logger().info(
            f"live: following {self.cfg.input_namespace} frame by frame, publishing under {self.cfg.live_namespace}"
        )

    # ------------------------------------------------------------------ input
    def _on_message(self, name: str, data: bytes) -> None:
        if self.done:
            return
        frames, problems = self.follower.add(name, data)
        for exc in problems:
            self.node.get_logger().error(str(exc))
        if self.tracker is None and self.follower.ready:
            try:
                self._build()
            except InputError as exc:
                self.node.fail(exc)
                self.done = True
                return
        if self.tracker is None:
            self._waiting += frames
            return
        frames, self._waiting = self._waiting + frames, []
        for f in frames:
            self._last_rx, self._stalled = time.monotonic(), False
            self.stamps[f.index] = f.stamp_ns
            t0 = time.perf_counter()
            out = self.tracker.push_pose(f.index, f.pose_aa, f.trans_m, f.obj_rot, f.obj_trans_m)
            self.compute_s.append(time.perf_counter() - t0)
            self._publish(out)
        if self.follower.ended and self.tracker is not None:
            self._finish()

    def _warm_up(self) -> None:
        """Build and step a tracker on a placeholder box once, so that the imports, the compiled kernels
        and the policy's first call are done before the input's object is known."""
        import trimesh

        from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion

        cfg = self.cfg
        refine_cfg, env_cfg = load_refine_config(cfg.refine_preset, cfg.refine_config or None, cfg.method)
        rot, zeros = np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3))
        box = HOISequence(
            "warm_up", 30.0, np.arange(2) / 30.0, np.ones(2, bool),
            HumanMotion(np.zeros((2, 52, 3)), np.zeros(10), zeros, "neutral"),
            ObjectMotion("box", trimesh.creation.box(extents=(0.1,) * 3), rot, zeros + [1.0, 0.0, 0.05], 1.0),
        )  # fmt: skip
        trk = LiveTracker.for_sequence(box, refine_cfg, env_cfg, "", cfg.live, seed=0)
        q = trk.env.reference.qpos[0]
        for t in range(trk.lookahead + 2):
            trk.push(t, q)

    def _build(self) -> None:
        cfg, info = self.cfg, self.follower.info
        refine_cfg, env_cfg = load_refine_config(cfg.refine_preset, cfg.refine_config or None, cfg.method)
        policy = cfg.live.policy or refine_cfg.init_policy
        t0 = time.perf_counter()
        self.tracker = LiveTracker.for_sequence(
            self.follower.template(), refine_cfg, env_cfg, policy, cfg.live, seed=cfg.seed
        )
        self.encoder = LiveEncoder(cfg.live_namespace, info, self.follower.assembler.mesh, revision=0)
        for sub, (typ, kind) in SEQUENCE_TOPICS.items():
            name = topic(cfg.live_namespace, sub)
            self.pubs[name] = self.node.create_publisher(message_class(typ), name, qos_for(kind, info["num_frames"]))
        for msg in self.encoder.latched():
            self.pubs[msg.topic].publish(msg.data)
        lag_ms = 1000.0 * self.tracker.lookahead / float(info["fps"])
        self.node.get_logger().info(
            f"live: tracking {info['name']} ({info['num_frames']} frames) with policy {policy or 'random (none set)'}, "
            f"lookahead {self.tracker.lookahead} frames ({lag_ms:.0f} ms); built in {time.perf_counter() - t0:.1f} s"
        )

    # ------------------------------------------------------------------ output
    def _publish(self, frames) -> None:
        for f in frames:
            pose, trans, rot, obj_t = self.tracker.to_pose(f.qpos)
            stamp = self.stamps.pop(f.frame)
            for msg in self.encoder.frame(f.frame, stamp, pose, trans, rot, obj_t, f.valid):
                self.pubs[msg.topic].publish(msg.data)
            self.lag_ns.append(self.node.get_clock().now().nanoseconds - stamp)
            self.published += 1
            if not f.valid:
                self.node.get_logger().info(f"live: frame {f.frame} invalid ({f.failed_by}); re-initialised there")

    def _check_stall(self) -> None:
        if self.done or self.tracker is None or self._last_rx is None:
            return
        quiet_s = time.monotonic() - self._last_rx
        if self.follower.end_signalled and quiet_s > END_QUIET_S:  # frames were lost before the end signal
            self._finish()
            return
        if not self._stalled and quiet_s > self.cfg.frame_timeout_s:
            self._stalled = True
            self._publish(self.tracker.finish())
            self.node.get_logger().error(
                f"{topic(self.cfg.input_namespace, 'human/joints')}: no frame for {self.cfg.frame_timeout_s:g} s; "
                "published the pending live frames, waiting for more"
            )

    def _finish(self) -> None:
        self.done = True
        self._timer.cancel()
        self._publish(self.tracker.finish())
        end = self.encoder.end(self.published)
        self.pubs[end.topic].publish(end.data)
        ms = lambda a, q: float(np.percentile(a, q)) if len(a) else float("nan")  # noqa: E731
        comp = 1000.0 * np.asarray(self.compute_s)
        lag = np.asarray(self.lag_ns) / 1e6
        self.node.get_logger().info(
            f"live: published {self.published} frames of {self.follower.info['num_frames']} under "
            f"{self.cfg.live_namespace}; compute per frame p50 {ms(comp, 50):.1f} ms, p99 {ms(comp, 99):.1f} ms; "
            f"input stamp -> publish p50 {ms(lag, 50):.0f} ms, p99 {ms(lag, 99):.0f} ms, max {ms(lag, 100):.0f} ms; "
            "handing over to offline refinement"
        )
        try:
            seq = self.follower.sequence()
        except InputError as exc:
            self.node.fail(exc)
            return
        self.on_complete(seq, self.follower.info)
