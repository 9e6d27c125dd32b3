"""Live refinement timing: a bag replayed at 30 fps through one tracker process in ``mode:=live``.

    .venv/bin/python bench/live_latency.py [--source bags/lift_box.mcap] [--policy prior] [--json out.json]

Starts ``tracker_node`` (``mode: live``, preset ``cpu``, the live policy ``--policy``) and, once it has
warmed up, ``kinematics_publisher`` (real time, the info and mesh ``--lead-in-s`` ahead of the first
frame). A subscriber in this process records every ``/repho/live`` frame status; when the live end
signal has come the tracker is stopped (the offline training it hands over to is not timed). Reports,
as JSON: the tracker's compute per frame (p50 / p99, from its summary line), the latency from the
input frame's stamp to its live publication (the tracker's) and to its receipt here, the frames
dropped (input frames with no live frame), the live output's SR-F, and the 1-minute load average
before and after (other work on the machine slows every number).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def start(module: str, node: str, params: dict, tmp: Path) -> tuple[subprocess.Popen, Path]:
    pfile = tmp / f"{node}.yaml"
    pfile.write_text(json.dumps({f"/{node}": {"ros__parameters": params}}))
    log = tmp / f"{node}.log"
    cmd = [sys.executable, "-m", f"repho_ros.nodes.{module}", "--ros-args", "-r", f"__node:={node}"]
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    cmd += ["--params-file", str(pfile)]
    proc = subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, env=env)
    return proc, log


def percentiles(values, qs=(50, 99, 100)) -> dict:
    a = np.asarray(values, float)
    return {("max" if q == 100 else f"p{q}"): (round(float(np.percentile(a, q)), 1) if a.size else None) for q in qs}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--source", default=str(ROOT / "bags" / "lift_box.mcap"), help="bag or sequence file")
    p.add_argument("--policy", default="prior", help="live policy checkpoint (prior = the shipped prior)")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--lead-in-s", type=float, default=3.0, help="info and mesh this long before the first frame")
    p.add_argument("--timeout-s", type=float, default=600.0)
    p.add_argument("--json", default="", help="also write the result here")
    args = p.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "87")  # away from the tests' domains (60 + worker)
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "SHM")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sys.path.insert(0, str(ROOT))
    import rclpy

    from msg_adapters import scene, schemas
    from msg_adapters.revisions import header_stamp_ns
    from repho_ros.metrics import success_rates
    from repho_ros.nodes.common import message_class, reader_qos

    load_before = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="live_latency_"))
    trk, trk_log = start(
        "tracker_node",
        "tracker_forward",
        {"mode": "live", "refine_preset": args.preset, "live.policy": args.policy, "use_buffer_node": False},
        tmp,
    )
    rclpy.init()
    node = rclpy.create_node("live_latency")
    status_type = "diagnostic_msgs/msg/DiagnosticArray"
    live: dict[int, tuple[bool, int]] = {}  # frame -> (valid, receive time - stamp [ns])
    inputs: set[int] = set()
    ended: list[float] = []

    def on_live(data):
        s = scene.status_from_msg(schemas.decode(status_type, data))
        live[s["frame_index"]] = (s["valid"], node.get_clock().now().nanoseconds - header_stamp_ns(data))

    def on_input(data):
        inputs.add(scene.status_from_msg(schemas.decode(status_type, data))["frame_index"])

    qos = reader_qos("frames", 100000)
    node.create_subscription(message_class(status_type), "/repho/live/frame_status", on_live, qos, raw=True)
    node.create_subscription(message_class(status_type), "/repho/kinematic/frame_status", on_input, qos, raw=True)
    node.create_subscription(
        message_class("std_msgs/msg/String"),
        "/repho/live/end_of_sequence",
        lambda _: ended.append(time.monotonic()),
        reader_qos("latched"),
        raw=True,
    )
    pub = None
    try:
        end = time.monotonic() + args.timeout_s
        while "live: following" not in trk_log.read_text():
            if trk.poll() is not None or time.monotonic() > end:
                raise SystemExit(trk_log.read_text()[-3000:])
            time.sleep(0.2)
        pub, _ = start(
            "kinematics_publisher",
            "kinematics_publisher",
            {"source": args.source, "rate": 1.0, "lead_in_s": args.lead_in_s, "markers": True},
            tmp,
        )
        while not ended:
            if trk.poll() is not None or time.monotonic() > end:
                raise SystemExit(trk_log.read_text()[-3000:])
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        for proc in (pub, trk):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(30)
                except subprocess.TimeoutExpired:
                    proc.kill()
        node.destroy_node()
        rclpy.shutdown()
    text = trk_log.read_text()
    summary = re.search(
        r"compute per frame p50 ([\d.]+) ms, p99 ([\d.]+) ms; input stamp -> publish p50 (\d+) ms, "
        r"p99 (\d+) ms, max (\d+) ms",
        text,
    )
    lookahead = int(re.search(r"lookahead (\d+) frames", text).group(1))
    frames = sorted(live)
    valid = np.array([live[f][0] for f in frames], bool)
    result = {
        "source": args.source,
        "policy": args.policy,
        "preset": args.preset,
        "input_frames": len(inputs),
        "live_frames": len(frames),
        "frames_dropped": len(inputs - set(frames)),
        "lookahead_frames": lookahead,
        "lookahead_ms": round(1000.0 * lookahead / 30.0, 1),
        "compute_ms": {"p50": float(summary.group(1)), "p99": float(summary.group(2))} if summary else None,
        "stamp_to_publish_ms": {k: float(summary.group(i)) for k, i in (("p50", 3), ("p99", 4), ("max", 5))}
        if summary
        else None,
        "stamp_to_receive_ms": percentiles([live[f][1] / 1e6 for f in frames]),
        "invalid_frames": int((~valid).sum()),
        "live_SR-F": float(success_rates(valid, 30.0)["SR-F"]) if valid.size else None,
        "load_average_1min": {"before": round(load_before, 2), "after": round(os.getloadavg()[0], 2)},
        "cpus": os.cpu_count(),
    }
    print(json.dumps(result, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
