"""Recorder throughput: a burst of messages through ``recorder_node`` (separate process), lossless?

    .venv/bin/python bench/recorder_throughput.py [--messages 10000] [--payload string|joints]

Prints the messages recorded, the recorder's receive rate (from the recorded log times) and the
end-to-end rate (first publish -> every message acknowledged). Target: >= 5,000 msg/s, lossless.
DDS stays on this machine (SHM transport, localhost discovery, a private domain id).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_MSG_S = 5000.0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--messages", type=int, default=10000)
    p.add_argument(
        "--payload",
        choices=("string", "joints"),
        default="string",
        help="std_msgs/String of a few bytes, or a 52-pose geometry_msgs/PoseArray (~3 KB)",
    )
    args = p.parse_args()
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "SHM")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "97")
    sys.path.insert(0, str(ROOT))
    import numpy as np
    import rclpy
    from rclpy.duration import Duration

    from msg_adapters import human, schemas
    from repho_ros.nodes.common import STREAM_QOS, message_class

    typ = "std_msgs/msg/String" if args.payload == "string" else "geometry_msgs/msg/PoseArray"
    if args.payload == "string":
        payloads = [schemas.encode(typ, {"data": str(i)}) for i in range(args.messages)]
    else:
        one = schemas.encode(typ, human.joints_msg(np.zeros((52, 3)), np.zeros(3), 0))
        payloads = [one] * args.messages
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        params = Path(tmp) / "p.yaml"
        params.write_text(f'/recorder_node:\n  ros__parameters:\n    output: "{out}"\n    topics: ["/bench"]\n')
        rec = subprocess.Popen(
            [sys.executable, "-m", "repho_ros.nodes.recorder_node", "--ros-args", "--params-file", str(params)],
            cwd=tmp,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
            stdout=subprocess.DEVNULL,
            stderr=None if os.environ.get("BENCH_VERBOSE") else subprocess.DEVNULL,
        )
        try:
            rclpy.init()
            node = rclpy.create_node("bench_publisher")
            pub = node.create_publisher(message_class(typ), "/bench/data", STREAM_QOS)
            t_wait = time.monotonic()
            while pub.get_subscription_count() == 0 and time.monotonic() - t_wait < 30:
                time.sleep(0.02)
            t0 = time.perf_counter()
            retries = 0
            for data in payloads:
                while True:  # reliable keep-all: a full writer history times out; wait for acks, retry
                    try:
                        pub.publish(data)
                        break
                    except RuntimeError:  # rclpy's RCLError
                        retries += 1
                        time.sleep(0.001)
            t_pub = time.perf_counter() - t0
            acked = pub.wait_for_all_acked(Duration(seconds=120))
            t_ack = time.perf_counter() - t0
            rec.send_signal(signal.SIGINT)
            rec.wait(60)
            node.destroy_node()
            rclpy.shutdown()
        finally:
            if rec.poll() is None:
                rec.send_signal(signal.SIGINT)
                rec.wait(60)
        from mcap.reader import make_reader

        with open(out, "rb") as f:
            log_times = [m.log_time for _, _, m in make_reader(f).iter_messages()]
    n = len(log_times)
    span = (max(log_times) - min(log_times)) / 1e9 if n > 1 else float("nan")
    rx_rate = n / span if span > 0 else float("inf")
    e2e = args.messages / t_ack
    print(
        f"payload {args.payload} ({len(payloads[0])} B), {args.messages} messages in a burst "
        f"({retries} publish retries on a full writer history)"
    )
    print(f"recorded {n} / {args.messages} ({'lossless' if n == args.messages and acked else 'LOST MESSAGES'})")
    print(
        f"publish {args.messages / t_pub:8.0f} msg/s | recorder receive {rx_rate:8.0f} msg/s | "
        f"end-to-end {e2e:8.0f} msg/s (target >= {TARGET_MSG_S:.0f})"
    )
    ok = n == args.messages and acked and e2e >= TARGET_MSG_S
    print("PASS" if ok else "BELOW TARGET")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
