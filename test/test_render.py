"""``repho render``: a few frames of a tiny clip side by side, written as mp4 / gif and decoded back."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from repho_ros.data.io_repho import save_sequence
from test.fixtures import standing_box_sequence

ROOT = Path(__file__).resolve().parent.parent


def repho(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "repho_ros.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=240,
        env=dict(os.environ, PYTHONPATH=str(ROOT), **(env or {})),
    )


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_render_writes_a_decodable_side_by_side_video(tmp_path, suffix):
    import imageio.v2 as imageio

    seq = standing_box_sequence(12)
    refined = standing_box_sequence(12)
    refined.valid[6:] = False  # the strip and the counter show it
    src, ref = save_sequence(seq, tmp_path / "in.npz"), save_sequence(refined, tmp_path / "ref.npz")
    out = tmp_path / f"clip{suffix}"
    proc = repho(
        "render",
        str(src),
        "--refined",
        str(ref),
        "--out",
        str(out),
        "--max-frames",
        "4",
        "--width",
        "160",
        "--height",
        "128",
    )
    assert proc.returncode == 0, proc.stderr
    frames = (
        [np.asarray(f)[..., :3] for f in imageio.mimread(out)]
        if suffix == ".gif"
        else [f for f in imageio.get_reader(out)]
    )
    assert len(frames) == 4 and frames[0].shape == (128, 320, 3)
    strip = frames[0][-3].astype(int)  # a row of the validity strips (first panel, then second)
    green, red = np.array([40, 170, 60]), np.array([200, 40, 40])
    assert np.abs(strip[20] - green).max() < 40  # input: every frame valid
    assert np.abs(strip[160 + 40] - green).max() < 40 and np.abs(strip[160 + 140] - red).max() < 40
    assert frames[0][40:-20].std() > 5  # the scene is drawn, not a blank image


@pytest.mark.slow
def test_render_without_a_gl_backend_is_one_error_line(tmp_path):
    src = save_sequence(standing_box_sequence(4), tmp_path / "in.npz")
    proc = repho("render", str(src), "--out", str(tmp_path / "x.mp4"), env={"MUJOCO_GL": "nonexistent"})
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("repho render: error: no OpenGL backend"), proc.stderr
    assert "libegl1" in lines[0] and not (tmp_path / "x.mp4").exists()
    bad = repho("render", str(src), "--out", str(tmp_path / "x.avi"))
    assert bad.returncode == 2 and "must end in .mp4 or .gif" in bad.stderr
    missing = repho("render", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.gif"))
    assert (
        missing.returncode == 2
        and missing.stderr.strip() == f"repho render: error: {tmp_path / 'none.npz'}: no such file or folder"
    )
