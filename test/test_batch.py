"""``repho batch``: mixed inputs finish and are summarised, a corrupt one fails alone, a killed batch
resumes without redoing finished sequences. Tiny sequences, the ``test`` preset, one local Ray
instance of 2 CPUs for the module (the kill test's first run starts its own, as a user's would)."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from repho_ros.batch import BatchOptions, Manifest, RefineSettings, discover, run_batch
from repho_ros.cli.main import main
from repho_ros.data.io_repho import load_sequence, save_sequence
from repho_ros.errors import InputError
from test.fixtures import standing_box_sequence

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 24
#: A camera 3 m in front of the scene, looking along world +Y (the real formats are in camera frames).
CAMERA_FROM_WORLD = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 3.0], [0, 0, 0, 1]])


def _seq(name: str):
    seq = standing_box_sequence(FRAMES)
    seq.name = name
    return seq


def _write_inputs(root: Path) -> dict[str, Path]:
    """A project .npz, a VisTracker folder, a BEHAVE-layout root and a corrupt .npz; GT copies in root/gt."""
    from repho_ros.formats import write_behave, write_vistracker

    save_sequence(_seq("seq_npz"), root / "in" / "a.npz")
    write_vistracker(_seq("Date01_Sub01_boxmedium"), root / "in" / "vistracker", CAMERA_FROM_WORLD)
    behave = root / "in" / "behave_root"
    write_behave(_seq("Date02_Sub02_boxmedium"), behave / "sequences", CAMERA_FROM_WORLD)
    shutil.move(behave / "sequences" / "objects", behave / "objects")
    (root / "in" / "broken.npz").write_bytes(b"PK\x03\x04 this is not a zip archive")
    for name in ("seq_npz", "Date01_Sub01_boxmedium", "Date02_Sub02_boxmedium"):
        save_sequence(_seq(name), root / "gt" / f"{name}.npz")
    return {"in": root / "in", "gt": root / "gt"}


@pytest.fixture(scope="module")
def local_ray():
    import ray

    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        _node_ip_address="127.0.0.1",
        log_to_driver=False,
        logging_level=logging.WARNING,
        object_store_memory=128 * 1024 * 1024,
    )
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def mixed_batch(tmp_path_factory, local_ray):
    root = tmp_path_factory.mktemp("batch_mixed")
    paths = _write_inputs(root)
    lines: list[str] = []
    opts = BatchOptions(root / "out", RefineSettings(preset="test"), gt_root=str(paths["gt"]), workers=2)
    rc = run_batch([str(paths["in"])], opts, echo=lines.append)
    return root / "out", rc, lines


def test_discovery_names_every_format_and_keeps_unreadable_files(tmp_path):
    paths = _write_inputs(tmp_path)
    units = {u.name: u for u in discover([paths["in"]])}
    assert {n: u.kind for n, u in units.items()} == {
        "seq_npz": "repho",
        "Date01_Sub01_boxmedium": "vistracker",
        "Date02_Sub02_boxmedium": "behave",
        "broken": "other",
    }
    assert units["Date02_Sub02_boxmedium"].object_dir == str(paths["in"] / "behave_root" / "objects")
    save_sequence(_seq("seq_npz"), tmp_path / "other" / "b.npz")
    with pytest.raises(InputError, match="also the name of"):
        discover([paths["in"], tmp_path / "other"])


@pytest.mark.slow
def test_mixed_formats_finish_and_are_summarised(mixed_batch):
    out, rc, lines = mixed_batch
    manifest = json.loads((out / "batch.json").read_text())["sequences"]
    good = ("seq_npz", "Date01_Sub01_boxmedium", "Date02_Sub02_boxmedium")
    for name in good:
        entry = manifest[name]
        assert entry["state"] == "done" and entry["attempts"] == 1 and entry["error"] is None
        refined = load_sequence(out / name / "refined.npz")
        assert refined.num_frames == FRAMES
        assert (out / name / "run" / "checkpoint.pt").is_file() and (out / name / "run" / "curves.csv").is_file()
        assert "finished: SR-B" in (out / name / "log.txt").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["evaluated_sequences"]) == sorted(good)
    # the inputs are their own ground truth: zero error, every frame successful
    assert summary["table1"]["input"]["CD-H"] == pytest.approx(0.0, abs=1e-6)
    assert summary["table2"]["input"]["SR-B"] == 1.0 and summary["table2"]["input"]["SR-F"] == 1.0
    # pooled SR-B of the refined output = the fraction of its sequences refined whole
    whole = [manifest[n]["result"]["SR-B"] for n in good]
    assert summary["table2"]["refined"]["SR-B"] == pytest.approx(sum(whole) / 3)
    md = (out / "summary.md").read_text()
    assert "## Table 1" in md and "## Table 2" in md and all(f"| {n} | done |" in md for n in good)
    assert any("ETA" in ln for ln in lines)


@pytest.mark.slow
def test_a_corrupt_sequence_fails_alone_with_its_error_line(mixed_batch):
    out, rc, lines = mixed_batch
    assert rc == 1
    entry = json.loads((out / "batch.json").read_text())["sequences"]["broken"]
    assert entry["state"] == "failed" and "broken.npz" in entry["error"] and "\n" not in entry["error"]
    assert "| broken | failed |" in (out / "summary.md").read_text()


def test_bad_arguments_end_with_one_line_and_exit_code_2(tmp_path, capsys):
    assert main(["batch", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing" in err[0] and "no such file" in err[0] and "Traceback" not in err[0]
    save_sequence(_seq("seq_npz"), tmp_path / "a.npz")
    assert main(["batch", str(tmp_path / "a.npz"), "--out", str(tmp_path / "o2"), "--address", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "no Ray cluster answers" in err[-1] and not (tmp_path / "o2").exists()
    Manifest(tmp_path / "o", RefineSettings(preset="test").as_dict()).save()
    with pytest.raises(InputError, match="other settings.*samples None -> 64"):
        Manifest(tmp_path / "o", RefineSettings(preset="test", samples=64).as_dict())


def _wait_for(predicate, timeout_s: float, what: str):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


def _states(out: Path) -> dict:
    try:
        return {n: e["state"] for n, e in json.loads((out / "batch.json").read_text())["sequences"].items()}
    except (OSError, ValueError):
        return {}


@pytest.mark.slow
def test_a_killed_batch_resumes_without_redoing_finished_sequences(tmp_path, local_ray):
    from msg_adapters.bagfile import write_sequence_bag

    write_sequence_bag(tmp_path / "in" / "c.mcap", {"/repho/kinematic": _seq("seq_bag")}, 0)
    save_sequence(_seq("seq_two"), tmp_path / "in" / "d.npz")
    out = tmp_path / "out"
    # 10 iterations of 64 samples each, a checkpoint every 2
    args = ["batch", str(tmp_path / "in"), "--out", str(out), "--preset", "test", "--samples", "640", "--workers", "1"]
    env = dict(os.environ, PYTHONPATH=str(ROOT), RAY_USAGE_STATS_ENABLED="0")
    proc = subprocess.Popen(
        [sys.executable, "-m", "repho_ros.cli.main", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        _wait_for(
            lambda: (
                sorted(_states(out).values()) == ["done", "running"]
                and any(
                    (out / n / "run" / "checkpoint.pt").is_file() for n, s in _states(out).items() if s == "running"
                )
            ),
            240,
            "one sequence done and the other checkpointed",
        )
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the batch process and the local Ray instance it started
        proc.wait(30)
    states = _states(out)
    first = next(n for n, s in states.items() if s == "done")
    second = next(n for n, s in states.items() if s == "running")
    first_mtime = (out / first / "refined.npz").stat().st_mtime_ns
    worker_pid = int((out / second / "log.txt").read_text().split(" pid ")[-1].split()[0])

    def worker_gone() -> bool:
        try:
            os.kill(worker_pid, 0)
        except ProcessLookupError:
            return True
        return False

    _wait_for(worker_gone, 30, f"the orphaned worker {worker_pid} to exit")
    lines: list[str] = []
    opts = BatchOptions(out, RefineSettings(preset="test", samples=640), workers=1)
    assert run_batch([str(tmp_path / "in")], opts, echo=lines.append) == 0
    manifest = json.loads((out / "batch.json").read_text())["sequences"]
    assert (out / first / "refined.npz").stat().st_mtime_ns == first_mtime
    assert manifest[first]["attempts"] == 1 and manifest[second]["attempts"] == 2
    assert manifest[second]["state"] == "done" and manifest[second]["resumed"] is True
    assert "resumed at iteration" in (out / second / "log.txt").read_text()
    assert any("1 already done, 1 to refine" in ln for ln in lines)


@pytest.mark.slow
def test_a_worker_that_dies_is_retried_and_resumes_from_its_checkpoint(tmp_path, local_ray):
    import threading

    save_sequence(_seq("seq_retry"), tmp_path / "in" / "r.npz")
    out = tmp_path / "out"
    opts = BatchOptions(out, RefineSettings(preset="test", samples=960), workers=1, retries=1)
    result: list[int] = []
    runner = threading.Thread(
        target=lambda: result.append(run_batch([str(tmp_path / "in")], opts, echo=lambda s: None))
    )
    runner.start()
    log = out / "seq_retry" / "log.txt"
    _wait_for(lambda: (out / "seq_retry" / "run" / "checkpoint.pt").is_file(), 240, "the first checkpoint")
    worker_pid = int(log.read_text().split(" pid ")[1].split()[0])
    os.kill(worker_pid, signal.SIGKILL)
    runner.join(240)
    assert result == [0]
    headers = [ln for ln in log.read_text().splitlines() if ln.startswith("== ")]
    assert len(headers) == 2 and "starting" in headers[0] and "resuming" in headers[1]
    entry = json.loads((out / "batch.json").read_text())["sequences"]["seq_retry"]
    assert entry["state"] == "done" and entry["resumed"] is True


@pytest.mark.slow
def test_sigterm_stops_a_batch_with_the_best_outputs_so_far_and_a_rerun_resumes(tmp_path, local_ray, capsys):
    import threading

    import torch

    for name in ("seq_a", "seq_b"):
        save_sequence(_seq(name), tmp_path / "in" / f"{name}.npz")
    out = tmp_path / "out"
    # 15 iterations of 64 samples each per sequence (room for the stop to arrive on a loaded machine),
    # a checkpoint every 2; both sequences at once
    args = ["batch", str(tmp_path / "in"), "--out", str(out), "--preset", "test", "--samples", "960", "--workers", "2"]

    def sigterm_after_a_first_iteration():
        # the first iteration of either sequence: the other may not have started yet on a loaded machine
        _wait_for(lambda: any((out / n / "progress.json").is_file() for n in ("seq_a", "seq_b")), 120, "iterations")
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=sigterm_after_a_first_iteration, daemon=True).start()
    assert main(args) == 143
    err = capsys.readouterr().err
    assert "SIGTERM" in err and "run the same command again to resume" in err and "Traceback" not in err
    manifest = json.loads((out / "batch.json").read_text())["sequences"]
    resume_from = {}
    for name in ("seq_a", "seq_b"):
        entry = manifest[name]
        if entry["state"] == "pending":  # not started before the stop: nothing written, nothing to resume
            assert entry["attempts"] == 0 and not (out / name / "refined.npz").exists()
            resume_from[name] = 0
            continue
        assert entry["state"] == "interrupted" and entry["attempts"] == 1
        stopped_at, resume_from[name] = entry["stopped"]["iteration"], entry["stopped"]["resume_iteration"]
        assert 0 <= stopped_at < 15 and resume_from[name] == stopped_at // 2 * 2
        # the best output so far, and the checkpoint of the last boundary (none before iteration 2)
        assert load_sequence(out / name / "refined.npz").meta["stopped_at_iteration"] == stopped_at
        ckpt = out / name / "run" / "checkpoint.pt"
        assert ckpt.is_file() == (resume_from[name] > 0)
        if ckpt.is_file():
            assert torch.load(ckpt, weights_only=False)["iteration"] == resume_from[name]
        assert json.loads((out / name / "run" / "stopped.json").read_text())["signal"] == "SIGTERM"
        assert f"stopped after iteration {stopped_at}" in (out / name / "log.txt").read_text()
    interrupted = sum(manifest[n]["state"] == "interrupted" for n in ("seq_a", "seq_b"))
    assert interrupted >= 1 and f"{interrupted} interrupted" in (out / "summary.md").read_text()

    manifest_before = {n: manifest[n]["state"] for n in ("seq_a", "seq_b")}
    assert main(args) == 0
    capsys.readouterr()
    manifest = json.loads((out / "batch.json").read_text())["sequences"]
    for name in ("seq_a", "seq_b"):
        entry = manifest[name]
        attempts = 1 if manifest_before[name] == "pending" else 2
        assert entry["state"] == "done" and entry["attempts"] == attempts and entry["stopped"] is None
        assert entry["resumed"] is (resume_from[name] > 0)
        log = (out / name / "log.txt").read_text()
        assert (f"resumed at iteration {resume_from[name]}" in log) is (resume_from[name] > 0)
        assert "stopped_at_iteration" not in load_sequence(out / name / "refined.npz").meta
        assert not (out / name / "run" / "stopped.json").exists()
    # resumed = uninterrupted: the same task, in this process, without a stop
    from repho_ros.batch import refine_task

    reference = refine_task(_seq("seq_a"), None, RefineSettings(preset="test", samples=960), 1, str(tmp_path / "ref"))
    save_sequence(reference["refined"], tmp_path / "ref.npz")
    assert (tmp_path / "ref.npz").read_bytes() == (out / "seq_a" / "refined.npz").read_bytes()
