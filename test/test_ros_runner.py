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
