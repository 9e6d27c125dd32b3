"""``repho_graph``: the pip runner starts the graph as processes, gets the refined bag, stops everything."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from msg_adapters.bagfile import read_sequences
from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence

# Every test here starts ROS 2 node processes.
pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent


def run_graph(tmp_path: Path, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "repho_ros.nodes.graph_runner", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=dict(os.environ, PYTHONPATH=str(ROOT), REPHO_TEST_MARK=str(tmp_path)),
    )


def node_processes(marker: str) -> list[str]:
    """Command lines of running node processes started by this test (their environment carries ``marker``)."""
    found = []
    for proc_dir in Path("/proc").iterdir():
        if not proc_dir.name.isdigit():
            continue
        try:
            cmdline = (proc_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            environ = (proc_dir / "environ").read_bytes()
        except OSError:
            continue
        if "repho_ros.nodes." in cmdline and f"REPHO_TEST_MARK={marker}".encode() in environ:
            found.append(cmdline)
    return found


@pytest.mark.slow
def test_runner_refines_a_file_and_stops_every_node(tmp_path):
    src = save_sequence(standing_box_sequence(16), tmp_path / "noisy.npz")
    out = tmp_path / "out" / "refined.mcap"
    proc = run_graph(
        tmp_path,
        "--source",
        str(src),
        "--output",
        str(out),
        "--preset",
        "test",
        "--max-samples",
        "64",
        "--max-seconds",
        "0",
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "done in" in proc.stdout and "no ground truth in the source" in proc.stdout
    assert read_sequences(out, ["/repho/refined"])["/repho/refined"].num_frames == 16
    assert node_processes(str(tmp_path)) == []


def test_runner_stops_the_graph_when_a_node_fails(tmp_path):
    bad = tmp_path / "missing.mcap"
    proc = run_graph(
        tmp_path, "--source", str(bad), "--output", str(tmp_path / "x.mcap"), "--preset", "test", timeout=120
    )
    assert proc.returncode == 2
    assert "kinematics_publisher exited with code 2; stopping the graph" in proc.stderr
    assert "missing.mcap" in proc.stderr
    assert node_processes(str(tmp_path)) == []


@pytest.mark.slow
def test_sigterm_to_the_runner_records_the_best_result_so_far(tmp_path):
    import signal
    import time

    src = save_sequence(standing_box_sequence(16), tmp_path / "noisy.npz")
    out = tmp_path / "refined.mcap"
    log = tmp_path / "graph.log"
    # a budget of 1000 iterations per tracker: only the signal ends this run
    args = ["--source", str(src), "--output", str(out), "--preset", "test", "--max-samples", "64000"]
    with open(log, "w") as f:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "repho_ros.nodes.graph_runner",
                *args,
                "--max-seconds",
                "0",
                "--live-period-s",
                "-1",
            ],
            cwd=tmp_path,
            stdout=f,
            stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONPATH=str(ROOT), REPHO_TEST_MARK=str(tmp_path), PYTHONUNBUFFERED="1"),
        )
    try:
        end = time.monotonic() + 180
        while "forward it" not in log.read_text():
            assert proc.poll() is None and time.monotonic() < end, log.read_text()[-3000:]
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(120) == 143, log.read_text()[-3000:]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    text = log.read_text()
    assert "stopping the trackers" in text and "the recorder wrote the best result so far" in text
    assert "Traceback" not in text
    refined = read_sequences(out, ["/repho/refined"])["/repho/refined"]
    assert refined.num_frames == 16 and int(refined.meta["stopped_at_iteration"]) >= 1
    assert node_processes(str(tmp_path)) == []
