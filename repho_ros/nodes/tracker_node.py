"""``tracker_node``: trains one direction's tracking policy on a sequence and publishes the result.

The refine settings come from :func:`repho_ros.train.config.load_refine_config` (``refine_preset``,
``refine_config``, ``method``), the loader the CLI and the buffer node use. The method's dual mode says
what this node trains (:func:`repho_ros.nodes.configs.tracker_directions`): ``two`` = its
``direction``; ``off`` = the forward policy alone; ``shared`` = one policy on both directions.

Phases: *collecting* (the sequence from ``input_namespace``, or ``source`` = a file/bag) ->
*training* (one :meth:`Refiner.iterate` per step; after each iteration
the finished rollouts go to the buffer node as one report and the node waits up to ``buffer_wait_s``
for the buffer update that folds it in, then adopts the shared buffer state — keeping its own
start-sampling progress). *Live results* (forward, ``live_period_s`` >= 0): whenever the best periodic
evaluation improved (``Refiner.best_revision``), at most once per ``live_period_s``, the current refined
sequence is published under ``output_namespace`` as a new revision (``revision`` in ``sequence_info``,
``frame_status`` and ``end_of_sequence``, ``final: false``; transient-local, so a late subscriber gets
the latest). -> *refining* (forward only: the final refined sequence, ``final: true``) -> *done*
(serves the ``~/republish`` ``std_srvs/Trigger`` service; exits if ``exit_when_done``). ``policy:=<checkpoint>``
skips training. ``mode:=live`` (forward): while the sequence arrives, every frame is simulated at once
and published under ``live_namespace`` as revision 0 (``repho_ros/nodes/live_io.py``); at its end the
node trains as above. SIGINT / SIGTERM before *done*: the current iteration finishes, the node writes its
``checkpoint`` (if set) and publishes the best refined sequence so far as the final one (``meta``
``stopped_at_iteration``), waits for its delivery like ``exit_when_done``, and exits 130 / 143.
Progress goes to ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``, status
``repho/tracker/<direction>``) and to the log.

Bad input: a sequence that stops arriving (``frame_timeout_s``), an undecodable message, a bad
``source`` or checkpoint: one error line naming the topic/file, exit code 2. A publisher of the wrong
type on an input topic: one error line, the node goes on waiting for the right data.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from msg_adapters import buffer as bufmsg
from msg_adapters import schemas
from msg_adapters.human import header
from msg_adapters.topics import BUFFER_TOPICS, DIAGNOSTICS_TOPIC, NS_BUFFER, REPUBLISH_SERVICE
from repho_ros.buffer.records import DIRECTIONS
from repho_ros.errors import InputError
from repho_ros.nodes.common import LATCHED_QOS, STREAM_QOS, RephoNode, declare_config, message_class, node_main
from repho_ros.nodes.configs import TrackerNodeConfig, tracker_directions
from repho_ros.nodes.sequence_io import SequencePublisher, SequenceSubscriber
from repho_ros.train.progress import format_progress

REPORTS, UPDATES = f"{NS_BUFFER}/reports", f"{NS_BUFFER}/updates"
_STAT_KEYS = (
    "iteration",
    "samples",
    "samples_per_s",
    "mean_rollout_len",
    "eval_sr_f",
    "eval_avg_sr_f",
    "best_sr_f",
    "coverage",
    "updated_frames",
    "updated_by_others",
    "elapsed_s",
    "eta_s",
    "exchange_s",
)


class TrackerNode(RephoNode):
    """See the module doc."""

    def __init__(self, **kwargs):
        super().__init__("tracker_node", **kwargs)
        self.cfg = cfg = declare_config(self, TrackerNodeConfig)
        if cfg.direction not in DIRECTIONS:
            raise InputError("direction", f"must be one of {DIRECTIONS}, got {cfg.direction!r}")
        if cfg.mode not in ("offline", "live"):
            raise InputError("mode", f"must be offline or live, got {cfg.mode!r}")
        self.phase = "collecting"
        self.refiner = None
        self.seq = None
        self.start_stamp_ns = 0
        self.stats: dict = {}
        self.result: dict = {}
        self.refined = None
        self.buffer_version = 0
        self.directions: tuple[str, ...] = (cfg.direction,)
        self.revision = 0  # refined sequences published so far (live results and the final one)
        self._published_best = 0  # Refiner.best_revision at the last live publication
        self._last_live = -float("inf")
        self._adopted = {"updated_frames": 0, "updated_by_others": 0}
        self._pending_update = None
        self._acked = -1
        self._last_diag = 0.0
        self.output: SequencePublisher | None = None
        self.second_signal_stops_at_once = True
        self.pub_diag = self.create_publisher(message_class(DIAGNOSTICS_TOPIC[1]), DIAGNOSTICS_TOPIC[0], 10)
        if cfg.use_buffer_node and not cfg.policy:
            self.pub_reports = self.create_publisher(message_class(BUFFER_TOPICS[REPORTS][0]), REPORTS, STREAM_QOS)
            self.create_subscription(
                message_class(BUFFER_TOPICS[UPDATES][0]), UPDATES, self._on_update, LATCHED_QOS, raw=True
            )
        self.create_service(_trigger_type(), f"~/{REPUBLISH_SERVICE}", self._on_republish)
        self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics)
        if cfg.source:
            from repho_ros.nodes.kinematics_publisher import load_source

            self._on_sequence(load_source(cfg.source), None)
        elif cfg.mode == "live" and cfg.direction == "forward":
            from repho_ros.nodes.live_io import LiveRelay

            self.input = LiveRelay(self, self._on_sequence)
        else:
            self.input = SequenceSubscriber(self, cfg.input_namespace, self._on_sequence, cfg.frame_timeout_s)

    # ------------------------------------------------------------------ setup
    def _on_sequence(self, seq, info) -> None:
        from repho_ros.train.config import load_refine_config
        from repho_ros.train.refiner import Refiner

        cfg = self.cfg
        self.seq = seq
        self.start_stamp_ns = int(info["start_stamp_ns"]) if info else self.get_clock().now().nanoseconds
        over: dict = {}  # budgets: whichever is spent first; < 0 keeps the preset's
        if cfg.max_seconds >= 0:
            over["max_seconds"] = float(cfg.max_seconds)
        if cfg.max_samples >= 0:
            over["max_samples"] = int(cfg.max_samples)
        if cfg.direction == "backward":
            over["eval_interval_iterations"] = 0  # evaluation rolls the forward policy out
        if cfg.policy:
            over["init_policy"] = ""
        elif cfg.init_policy:
            over["init_policy"] = "" if cfg.init_policy.lower() == "none" else cfg.init_policy
        refine_cfg, env_cfg = load_refine_config(
            cfg.refine_preset,
            cfg.refine_config or None,
            cfg.method,
            {"refine": over, "env": {"num_threads": int(cfg.physics_threads)}},
        )
        self.directions = tracker_directions(refine_cfg.dual, cfg.direction)
        seed = cfg.seed + DIRECTIONS.index(cfg.direction)
        self.refiner = Refiner(seq, refine_cfg, env_cfg, seed=seed, directions=self.directions)
        if cfg.policy:
            self.refiner.load(cfg.policy, weights_only=True)
        if cfg.direction == "forward" and cfg.publish_refined:
            self.output = SequencePublisher(self, cfg.output_namespace, seq.num_frames)
        self.phase = "refining" if cfg.policy else "training"
        self.get_logger().info(
            f"{cfg.direction} tracker on {seq.name}: {seq.num_frames} frames, method "
            f"{cfg.method} of preset {cfg.refine_preset} (dual {refine_cfg.dual}, adaptive "
            f"sampling {refine_cfg.buffer.adaptive_sampling}, kinematic updates "
            f"{refine_cfg.buffer.kinematic_updates}), trains {'+'.join(self.directions)}, "
            f"{env_cfg.num_threads or 'all'} physics threads, {refine_cfg.num_envs} worlds, budget "
            + (f"{refine_cfg.max_samples} samples" if refine_cfg.max_samples else f"{refine_cfg.max_seconds:g} s")
        )

    # ------------------------------------------------------------------ buffer exchange
    def _on_update(self, data: bytes) -> None:
        try:
            state, version, acks = bufmsg.state_from_msg(
                schemas.decode(BUFFER_TOPICS[UPDATES][0], data, UPDATES), UPDATES
            )
        except InputError as exc:
            self.get_logger().error(f"{UPDATES}: update ignored: {exc}")
            return
        self._pending_update = state
        self.buffer_version = version
        self._acked = acks.get(self.cfg.direction, -1)

    def _apply_update(self) -> None:
        if self._pending_update is None or self.refiner is None:
            return
        state, self._pending_update = self._pending_update, None
        if int(state["num_frames"]) != self.seq.num_frames:
            self.get_logger().error(
                f"{UPDATES}: buffer has {int(state['num_frames'])} frames, sequence {self.seq.num_frames}; ignored"
            )
            return
        local = self.refiner.buffer.state_dict()
        for d in self.directions:  # keep this node's own start-sampling progress
            state = bufmsg.merge_shared_state(state, local, d)
        had = self._updated_frames()
        try:
            self.refiner.apply_buffer_state(state)
        except InputError as exc:
            self.get_logger().error(f"{UPDATES}: update ignored: {exc}")
            return
        updated = self._updated_frames()
        # frames updated in the shared state that this tracker's own buffer did not hold: found by another tracker
        self._adopted = {"updated_frames": int(updated.sum()), "updated_by_others": int((updated & ~had).sum())}

    def _updated_frames(self) -> np.ndarray:
        """(T,) bool: frames with a simulated start slot or a simulated tracking-target segment."""
        buf = self.refiner.buffer
        return buf.slots.filled() | (buf.targets.weight > 0)

    def _exchange(self) -> None:
        records = self.refiner.take_reports()
        if not (self.cfg.use_buffer_node and not self.cfg.policy):
            return
        it = self.refiner.iteration
        msg = bufmsg.report_msg(records, self.cfg.direction, it, self.refiner.buffer.state_dict(), self.directions)
        self.pub_reports.publish(schemas.encode(BUFFER_TOPICS[REPORTS][0], msg))
        if self.pub_reports.get_subscription_count() > 0:
            self.spin_for(self.cfg.buffer_wait_s, lambda: self._acked >= it)
        self._apply_update()

    # ------------------------------------------------------------------ main loop
    def idle(self) -> bool:
        return self.phase not in ("training", "refining")

    def step(self) -> None:
        if self.phase == "training":
            if self.refiner.finished:
                self.phase = "refining"
                return
            self.stats = self.refiner.iterate()
            t0 = time.perf_counter()
            self._exchange()
            self.stats["exchange_s"] = time.perf_counter() - t0
            self.stats.update(self._adopted)
            best = self.refiner.best
            if best is not None:
                self.stats["best_sr_f"] = float(best.sr_f)
            self.get_logger().info(format_progress(self.stats, self.cfg.direction))
            self._maybe_publish_live()
            self._publish_diagnostics(force=True)
        elif self.phase == "refining":
            self._finish()

    def _finish(self) -> None:
        cfg = self.cfg
        self._apply_update()
        if cfg.checkpoint and not cfg.policy:
            self.refiner.save(cfg.checkpoint)
            self.get_logger().info(f"policy checkpoint written to {cfg.checkpoint}")
        if self.output is not None:
            self._publish_refined(final=True)
        self.get_logger().info(
            f"buffer: {self._adopted['updated_frames']} updated frames adopted, "
            f"{self._adopted['updated_by_others']} of them from the other direction's tracker"
        )
        self.phase = "done"
        self._publish_diagnostics(force=True)
        if cfg.exit_when_done:
            if self.output is not None and not self.output.wait_for_delivery(10.0):
                self.get_logger().warning(
                    "exiting although not every refined topic has a subscriber that acknowledged the sequence (10 s)"
                )
            self.request_shutdown(0)

    def on_stop_signal(self, signal_name: str) -> bool:
        """Stopped before *done*: the checkpoint and the best refined sequence so far, as at the normal end."""
        if self.phase == "done":
            return False
        if self.refiner is None:
            self.get_logger().warning(f"{signal_name} before the sequence arrived: nothing to refine")
            return True
        cfg = self.cfg
        writes = [
            w
            for w, on in (
                ("the checkpoint", cfg.checkpoint and not cfg.policy),
                ("the best refined output so far", self.output is not None),
            )
            if on
        ]
        self.get_logger().warning(
            f"{signal_name} received: stopped after iteration {self.refiner.iteration}"
            + (f"; writing {' and '.join(writes)} (send it again to stop at once)" if writes else "")
        )
        self._apply_update()
        if cfg.checkpoint and not cfg.policy:
            self.refiner.save(cfg.checkpoint)
            self.get_logger().info(f"policy checkpoint written to {cfg.checkpoint}")
        if self.output is not None:
            self._publish_refined(final=True, stopped=True)
            if not self.output.wait_for_delivery(10.0):
                self.get_logger().warning(
                    "exiting although not every refined topic has a subscriber that acknowledged the sequence (10 s)"
                )
        self.phase = "stopped"
        self._publish_diagnostics(force=True)
        return True

    def _publish_refined(self, final: bool, stopped: bool = False) -> None:
        """Roll out the current best policy and publish the refined sequence as the next revision
        (``stopped``: a stop signal ended training; ``meta["stopped_at_iteration"]`` says where)."""
        self.refined, self.result = self.refiner.refine_sequence()
        self.refined.meta.update({k: float(v) for k, v in self.result.items() if isinstance(v, (int, float))})
        self.revision += 1
        self.refined.meta.update(revision=self.revision, iteration=self.refiner.iteration)
        if stopped:
            self.refined.meta["stopped_at_iteration"] = self.refiner.iteration
        n = self.output.publish_sequence(self.refined, self.start_stamp_ns, self.revision, final)
        what = f"{'final' if final else 'live'} refined sequence{' of the stopped run' if stopped else ''}"
        self.get_logger().info(
            f"published the {what} (revision "
            f"{self.revision}, {n} messages, policy {self.result.get('policy', '?')}) under "
            f"{self.cfg.output_namespace}: SR-B {self.result.get('SR-B', float('nan')):.0f}, "
            f"SR-F {self.result.get('SR-F', float('nan')):.2f}"
        )

    def _maybe_publish_live(self) -> None:
        """Live results: a new revision when the best evaluation improved, rate-limited by ``live_period_s``."""
        if self.output is None or self.cfg.live_period_s < 0 or self.refiner.finished:
            return  # the final result follows at once when the budget is spent
        now = time.monotonic()
        if self.refiner.best_revision <= self._published_best or now - self._last_live < self.cfg.live_period_s:
            return
        self._published_best = self.refiner.best_revision
        t0 = time.perf_counter()
        self._publish_refined(final=False)
        self._last_live = time.monotonic()
        self.refiner.elapsed_s += time.perf_counter() - t0  # live results spend the training budget

    def _on_republish(self, request, response):
        if self.refined is None or self.output is None:
            response.success, response.message = False, f"nothing to republish (phase {self.phase})"
        else:
            n = self.output.publish_sequence(self.refined, self.start_stamp_ns, self.revision, self.phase == "done")
            response.success, response.message = True, f"republished {n} messages"
        return response

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_diag < self.cfg.diagnostics_period_s:
            return
        self._last_diag = now
        values = [
            {"key": "phase", "value": self.phase},
            {"key": "buffer_version", "value": str(self.buffer_version)},
            {"key": "revision", "value": str(self.revision)},
        ]
        for key in _STAT_KEYS:
            if key in self.stats:
                values.append({"key": key, "value": repr(float(self.stats[key]))})
        for key, val in self.result.items():
            if isinstance(val, (int, float, np.floating)):
                values.append({"key": f"result/{key}", "value": repr(float(val))})
        msg = {
            "header": header(self.get_clock().now().nanoseconds, ""),
            "status": [
                {
                    "level": 0,
                    "name": f"repho/tracker/{self.cfg.direction}",
                    "message": self.phase,
                    "hardware_id": self.seq.name if self.seq is not None else "",
                    "values": values,
                }
            ],
        }
        self.pub_diag.publish(schemas.encode(DIAGNOSTICS_TOPIC[1], msg))


def _trigger_type():
    from std_srvs.srv import Trigger

    return Trigger


def main(args: list[str] | None = None) -> int:
    return node_main(TrackerNode, args, "tracker_node")


if __name__ == "__main__":
    sys.exit(main())
