"""Fault injection: killed recorders and interrupted refine runs, then recovery / resume.

    .venv/bin/python bench/fault_injection.py [--recorder-runs 100] [--flush-periods 0.1 0.25 0.5 1.0]
                                              [--refine-runs 20] [--refine-samples 512] [--seed 0]

1. Recorder: ``--recorder-runs`` runs of ``recorder_node`` (separate process, spread over the flush
   periods) while this process publishes numbered messages at ``--rate-hz``; each run is SIGKILLed at
   a random time after its first message reached the file (the start-up before that, from the
   publisher's match to the first flushed message, is DDS delivery to a starting process, not what
   the flush period bounds; it is reported on its own), then its ``.part`` is recovered with
   ``repho bag recover``. Per flush period: start-up (mean, max), kills,
   unreadable recordings after recovery (target 0), recovered messages that are not a gap-free prefix
   of what was sent (target 0), messages lost per kill (sent before the kill minus recovered: mean,
   max) against one flush period's worth (rate x period; target: max within it, up to the delivery and
   timer latency).
2. Refine: one uninterrupted ``repho refine`` (``test`` preset, ``--refine-samples``, a short synthetic
   sequence), then ``--refine-runs`` runs each SIGKILLed or SIGTERMed at a random iteration and resumed
   with ``--resume`` (from scratch when it died before its first checkpoint). Reports how many resumed
   outputs are byte-identical to the uninterrupted one (target: all).

``--recorder-runs 0`` / ``--refine-runs 0`` skip a part. DDS stays on this machine (SHM transport,
localhost discovery, a private domain id).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REPHO = [sys.executable, "-c", "import sys; from repho_ros.cli.main import main; sys.exit(main())"]


def eta_text(done: int, total: int, t0: float) -> str:
    if not done:
        return "--:--"
    left = (time.monotonic() - t0) / done * (total - done)
    return f"{int(left) // 60}:{int(left) % 60:02d}"


# ---------------------------------------------------------------- recorder
def recorder_run(tmp: Path, index: int, flush_s: float, kill_after_s: float, rate_hz: float, node) -> dict:
    """One recorder killed after ``kill_after_s`` of publishing; returns the run's figures. Each run has
    its own topic: a SIGKILLed subscriber stays matched until its DDS lease runs out."""
    from std_msgs.msg import String

    from msg_adapters.bag_recovery import recover_bag
    from msg_adapters.bagfile import read_messages
    from msg_adapters.schemas import decode
    from repho_ros.errors import InputError
    from repho_ros.nodes.common import STREAM_QOS

    pub = node.create_publisher(String, f"/bench_faults{index}/data", STREAM_QOS)

    out = tmp / f"rec{index}.mcap"
    params = tmp / f"rec{index}.yaml"
    params.write_text(
        f'/recorder_node:\n  ros__parameters:\n    output: "{out}"\n    topics: ["/bench_faults{index}"]\n'
        f"    flush_period_s: {flush_s}\n    discovery_period_s: 0.05\n"
    )
    rec = subprocess.Popen(
        [sys.executable, "-m", "repho_ros.nodes.recorder_node", "--ros-args", "--params-file", str(params)],
        cwd=tmp,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        end = time.monotonic() + 60
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.02)
        if pub.get_subscription_count() == 0:
            return {"flush_s": flush_s, "started": False}
        sent: list[float] = []
        stop = threading.Event()

        def publish():
            period = 1.0 / rate_hz
            nxt = time.monotonic()
            while not stop.is_set():
                pub.publish(String(data=str(len(sent))))
                sent.append(time.monotonic())
                nxt += period
                time.sleep(max(0.0, nxt - time.monotonic()))

        thread = threading.Thread(target=publish)
        thread.start()
        started_at = time.monotonic()
        startup_s = first_message_on_disk(out.with_name(out.name + ".part"), 30.0)
        if startup_s is None:
            stop.set()
            thread.join(5)
            return {"flush_s": flush_s, "started": False}
        startup_s -= started_at
        time.sleep(kill_after_s)
        rec.send_signal(signal.SIGKILL)
        killed_at = time.monotonic()
        rec.wait(10)
        stop.set()
        thread.join(5)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait(10)
        node.destroy_publisher(pub)
    part = out.with_name(out.name + ".part")
    sent_before = sum(1 for t in sent if t < killed_at)
    worth = sum(1 for t in sent if killed_at - flush_s <= t < killed_at)
    try:
        recover_bag(part)
        got = [int(decode("std_msgs/msg/String", m.data).data) for m in read_messages(out)]
        readable = True
    except InputError:
        got, readable = [], False
    for f in (part, out):
        f.unlink(missing_ok=True)
    return {
        "flush_s": flush_s,
        "started": True,
        "readable": readable,
        "prefix": got == list(range(len(got))),
        "sent": sent_before,
        "recovered": len(got),
        "lost": sent_before - len(got),
        "worth": worth,
        "startup_s": startup_s,
    }


def first_message_on_disk(part: Path, timeout_s: float) -> float | None:
    """``time.monotonic()`` when the recording ``part`` first holds a message in a complete chunk (None:
    not within ``timeout_s``)."""
    from msg_adapters.bagfile import read_messages
    from repho_ros.errors import InputError

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            if part.exists() and next(iter(read_messages(part)), None) is not None:
                return time.monotonic()
        except InputError:
            pass
        time.sleep(0.02)
    return None


def bench_recorder(args, rng: np.random.Generator) -> None:
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "SHM")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "96")
    import rclpy

    rclpy.init()
    node = rclpy.create_node("bench_fault_publisher")
    rows = []
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.recorder_runs):
            flush_s = args.flush_periods[i % len(args.flush_periods)]
            kill_after = float(rng.uniform(args.min_kill_s, args.max_kill_s))
            row = recorder_run(Path(tmp), i, flush_s, kill_after, args.rate_hz, node)
            rows.append(row)
            print(
                f"recorder {i + 1}/{args.recorder_runs}: flush {flush_s:g} s, "
                + (
                    f"first message on disk after {row['startup_s']:.2f} s, killed {kill_after:.2f} s later: "
                    f"{row['recovered']}/{row['sent']} recovered, lost {row['lost']} (one flush period: {row['worth']})"
                    if row["started"]
                    else "did not start"
                )
                + f" | ETA {eta_text(i + 1, args.recorder_runs, t0)}",
                flush=True,
            )
    node.destroy_node()
    rclpy.shutdown()
    print(f"\n## Recorder SIGKILL + recover ({args.rate_hz:g} msg/s published)\n")
    print(
        "| flush period [s] | start-up mean [s] | max [s] | kills | unreadable | not a prefix | lost per kill mean "
        "| max | one period's worth (mean) | kills over it |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for f in args.flush_periods:
        rs = [r for r in rows if r["flush_s"] == f and r["started"]]
        if not rs:
            continue
        lost = np.array([r["lost"] for r in rs])
        worth = np.array([r["worth"] for r in rs])
        startup = np.array([r["startup_s"] for r in rs])
        print(
            f"| {f:g} | {startup.mean():.2f} | {startup.max():.2f} | {len(rs)} | "
            f"{sum(not r['readable'] for r in rs)} | {sum(not r['prefix'] for r in rs)} | "
            f"{lost.mean():.1f} | {lost.max()} | {worth.mean():.1f} | {int((lost > worth).sum())} |"
        )
    missed = sum(not r["started"] for r in rows)
    if missed:
        print(f"\n{missed} recorder(s) did not subscribe within 60 s or record within 30 s (not counted)")


# ---------------------------------------------------------------- refine
def refine_cmd(seq: Path, out: Path, samples: int, seed: int, resume: bool = False) -> list[str]:
    return (
        REPHO
        + ["refine", str(seq), "--out", str(out), "--preset", "test", "--samples", str(samples), "--seed", str(seed)]
        + (["--resume"] if resume else [])
    )


def run_and_signal(cmd: list[str], at_iteration: int, signum: int) -> int:
    """Run ``cmd``; send ``signum`` once its progress shows ``at_iteration``; returns the exit code."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
    for line in proc.stdout:
        if line.startswith("it ") and int(line.split()[1]) >= at_iteration:
            proc.send_signal(signum)
            break
    proc.stdout.read()
    return proc.wait(600)


def bench_refine(args, rng: np.random.Generator) -> None:
    from repho_ros.cli.bag import make_sample
    from repho_ros.data.io_repho import save_sequence

    iterations = args.refine_samples // 64  # test preset: 2 directions x 4 worlds x 8 steps
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _, noisy = make_sample("lift_box", 0, args.refine_seconds)
        seq = save_sequence(noisy, tmp / "seq.npz")
        ref = tmp / "ref" / "out.npz"
        t0 = time.monotonic()
        subprocess.run(
            refine_cmd(seq, ref, args.refine_samples, args.seed),
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        print(f"uninterrupted run: {iterations} iterations in {time.monotonic() - t0:.0f} s", flush=True)
        identical, codes = 0, []
        t0 = time.monotonic()
        for i in range(args.refine_runs):
            signum = signal.SIGKILL if rng.random() < 0.5 else signal.SIGTERM
            at = int(rng.integers(1, iterations))
            out = tmp / f"run{i}" / "out.npz"
            code = run_and_signal(refine_cmd(seq, out, args.refine_samples, args.seed), at, signum)
            run_dir = out.with_name("out.run")
            resume = (run_dir / "checkpoint.pt").exists() or (run_dir / "stopped.json").exists()
            done = subprocess.run(
                refine_cmd(seq, out, args.refine_samples, args.seed, resume),
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            ).returncode
            same = done == 0 and out.exists() and out.read_bytes() == ref.read_bytes()
            identical += same
            codes.append(code)
            print(
                f"refine {i + 1}/{args.refine_runs}: {signal.Signals(signum).name} at iteration {at} -> exit {code}, "
                f"{'--resume' if resume else 'restart'} -> exit {done}, output "
                f"{'identical' if same else 'DIFFERENT'} | ETA {eta_text(i + 1, args.refine_runs, t0)}",
                flush=True,
            )
    print(f"\n## Refine SIGKILL / SIGTERM + resume ({iterations} iterations, test preset)\n")
    print(
        f"identical to the uninterrupted run: {identical} of {args.refine_runs}; exit codes of the interrupted runs: "
        f"{sorted(set(codes))} (SIGTERM: 143 expected; SIGKILL: -9)"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--recorder-runs", type=int, default=100)
    p.add_argument("--flush-periods", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0])
    p.add_argument("--rate-hz", type=float, default=200.0, help="messages published per second")
    p.add_argument("--min-kill-s", type=float, default=0.5, help="earliest kill after the first message on disk [s]")
    p.add_argument("--max-kill-s", type=float, default=3.0, help="latest kill after the first message on disk [s]")
    p.add_argument("--refine-runs", type=int, default=20)
    p.add_argument("--refine-samples", type=int, default=512, help="budget of each refine run (64 per iteration)")
    p.add_argument("--refine-seconds", type=float, default=1.5, help="length of the synthetic sequence [s]")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    sys.path.insert(0, str(ROOT))
    rng = np.random.default_rng(args.seed)
    if args.recorder_runs:
        bench_recorder(args, rng)
    if args.refine_runs:
        bench_refine(args, rng)
    return 0


if __name__ == "__main__":
    sys.exit(main())
