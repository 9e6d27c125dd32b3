"""Outputs and inputs under attack: racing runs, garbage rotations, unwritable outputs, code-running
pickles, MCAP inputs. Every bad input ends in one line and exit code 2, never a traceback."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import numpy as np
import pytest

from repho_ros.cli.main import main
from repho_ros.data.io_repho import load_sequence, save_sequence
from repho_ros.errors import InputError
from test.fixtures import standing_box_sequence

ROOT = Path(__file__).resolve().parent.parent


def run_cli(capsys, *argv) -> tuple[int, str]:
    """``repho ARGV`` in this process: (exit code, stderr)."""
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def assert_one_line(err: str, *words: str) -> None:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.fixture
def seq_file(tmp_path) -> Path:
    return save_sequence(standing_box_sequence(12), tmp_path / "seq.npz")


# ---------------------------------------------------------------- 1: two runs on one output
def hold_lock_in_child(target: Path, folder: bool) -> subprocess.Popen:
    """A separate process that holds the lock of ``target`` until killed; returns once it holds it."""
    code = textwrap.dedent(f"""
        import sys, time
        from repho_ros.fileio import exclusive_lock
        with exclusive_lock({str(target)!r}, folder={folder}):
            print("held", flush=True)
            time.sleep(120)
    """)
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT))
    )
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_temporary_names_are_unique(tmp_path, monkeypatch):
    """Fixed temporary names (``out.npz.tmp.npz``) let two writers of one output rename each other's file away."""
    seen = []
    real = np.savez_compressed

    def spy(file, **arrays):
        seen.append(str(file))
        return real(file, **arrays)

    monkeypatch.setattr(np, "savez_compressed", spy)
    seq = standing_box_sequence(4)
    save_sequence(seq, tmp_path / "out.npz")
    save_sequence(seq, tmp_path / "out.npz")
    assert len(seen) == 2 and seen[0] != seen[1]
    assert all(Path(s).parent == tmp_path and Path(s).name != "out.npz.tmp.npz" for s in seen)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def test_concurrent_atomic_writes_both_finish_whole(tmp_path):
    """Two writers of one file at once: neither fails, the file is one of the two, whole."""
    from repho_ros.fileio import atomic_write

    target = tmp_path / "out.txt"
    both_open = threading.Barrier(2)
    errors = []

    def writer(text: str):
        def write(tmp: Path):
            tmp.write_text(text)
            both_open.wait(5)  # both temporaries exist before either is renamed

        try:
            atomic_write(target, write)
        except Exception as exc:  # noqa: BLE001 - recorded and asserted below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(t * 1000,)) for t in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert not errors
    assert target.read_text() in ("a" * 1000, "b" * 1000)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_second_refine_on_a_locked_run_folder_exits_at_once_naming_the_holder(tmp_path, seq_file, capsys):
    out = tmp_path / "c5" / "out.npz"
    holder = hold_lock_in_child(tmp_path / "c5" / "out.run", folder=True)
    try:
        code, err = run_cli(capsys, "refine", seq_file, "--out", out, "--preset", "test", "--quiet")
    finally:
        holder.kill()
        holder.wait(10)
    assert code == 2
    assert_one_line(err, "out.run", "in use by another run", f"pid {holder.pid}")
    assert not out.exists() and not (out.parent / "out.run" / "checkpoint.pt").exists()


def test_second_refine_on_a_locked_output_exits_at_once(tmp_path, seq_file, capsys):
    out = tmp_path / "out.npz"
    holder = hold_lock_in_child(out, folder=False)
    try:
        code, err = run_cli(
            capsys, "refine", seq_file, "--out", out, "--run-dir", tmp_path / "other.run", "--preset", "test", "--quiet"
        )
    finally:
        holder.kill()
        holder.wait(10)
    assert code == 2
    assert_one_line(err, "out.npz", "--out", f"pid {holder.pid}")


def test_stale_lock_of_a_killed_run_is_taken_over(tmp_path):
    from repho_ros.fileio import exclusive_lock, lock_path_of

    run_dir = tmp_path / "r.run"
    holder = hold_lock_in_child(run_dir, folder=True)
    holder.send_signal(signal.SIGKILL)
    holder.wait(10)
    lock = lock_path_of(run_dir, folder=True)
    assert json.loads(lock.read_text())["pid"] == holder.pid  # left behind by the killed run
    notes = []
    with exclusive_lock(run_dir, folder=True, log=notes.append):
        assert json.loads(lock.read_text())["pid"] == os.getpid()
    assert len(notes) == 1 and "stale" in notes[0] and f"pid {holder.pid}" in notes[0]
    assert not lock.exists()


# ---------------------------------------------------------------- 2: garbage rotations
def bad_rotation_file(tmp_path: Path) -> Path:
    seq = standing_box_sequence(12)
    seq.obj.rot = seq.obj.rot * 2.0  # det 8
    return save_sequence(seq, tmp_path / "scaled_rot.npz")


def test_scaled_rotations_are_refused_by_every_loader(tmp_path, capsys):
    from repho_ros.formats import load_any
    from repho_ros.nodes.kinematics_publisher import load_source

    path = bad_rotation_file(tmp_path)
    for load in (load_sequence, load_any, load_source):
        with pytest.raises(InputError, match=r"scaled_rot.npz.*\[obj.rot\]: frame 0 is not a rotation.*det 8"):
            load(path)
    code, err = run_cli(capsys, "eval", "--gt", path, "--pred", path, "--quiet")
    assert code == 2
    assert_one_line(err, "scaled_rot.npz", "not a rotation")
    code, err = run_cli(capsys, "refine", path, "--out", tmp_path / "o.npz", "--preset", "test")
    assert code == 2
    assert_one_line(err, "not a rotation")


def test_one_validation_checks_rotations_times_and_scale(tmp_path):
    ok = standing_box_sequence(6)
    ok.obj.rot = ok.obj.rot.astype(np.float32).astype(np.float64)  # float32 round trip: within the tolerance
    ok.validate()
    cases = {
        "reflection": (lambda s: s.obj.rot.__setitem__(3, np.diag([1.0, 1.0, -1.0])), r"\[obj.rot\]: frame 3 .*det -1"),
        "shear": (lambda s: s.obj.rot.__setitem__((2, 0, 1), 0.01), r"\[obj.rot\]: frame 2 is not a rotation"),
        "times": (lambda s: s.frame_times_s.__setitem__(4, s.frame_times_s[3]), r"\[frame_times_s\]: .*frame 4"),
        "scale": (lambda s: setattr(s.obj, "scale", 0.0), r"\[obj.scale\]: object scale must be positive"),
    }
    for name, (spoil, message) in cases.items():
        seq = standing_box_sequence(6)
        spoil(seq)
        with pytest.raises(InputError, match=message):
            load_sequence(save_sequence(seq, tmp_path / f"{name}.npz"))


def test_nan_message_names_plain_indices(tmp_path):
    seq = standing_box_sequence(8)
    seq.human.trans_m[5, 1] = np.nan
    with pytest.raises(InputError) as info:
        load_sequence(save_sequence(seq, tmp_path / "nan.npz"))
    assert "index (5, 1)" in str(info.value) and "np.int64" not in str(info.value)


# ---------------------------------------------------------------- 3: unwritable outputs
def test_unwritable_refine_outputs_fail_before_any_work(tmp_path, seq_file, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    run_dir = tmp_path / "writable.run"
    code, err = run_cli(
        capsys, "refine", seq_file, "--out", blocker / "out.npz", "--run-dir", run_dir, "--preset", "test", "--quiet"
    )
    assert code == 2
    assert_one_line(err, "out.npz", "a_file is a file")
    assert not run_dir.exists() or not any(run_dir.iterdir())  # nothing trained
    code, err = run_cli(
        capsys,
        "refine",
        seq_file,
        "--out",
        tmp_path / "ok.npz",
        "--run-dir",
        blocker / "run",
        "--preset",
        "test",
        "--quiet",
    )
    assert code == 2
    assert_one_line(err, "--run-dir")
    (tmp_path / "d.npz").mkdir()
    code, err = run_cli(capsys, "refine", seq_file, "--out", tmp_path / "d.npz", "--preset", "test", "--quiet")
    assert code == 2
    assert_one_line(err, "d.npz", "is a folder")


def test_read_only_folder_is_reported_before_work(tmp_path, seq_file, capsys, monkeypatch):
    import tempfile

    def read_only(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "TemporaryFile", read_only)  # the probe a read-only folder fails
    code, err = run_cli(capsys, "refine", seq_file, "--out", tmp_path / "ro" / "out.npz", "--preset", "test")
    assert code == 2
    assert_one_line(err, "out.npz", "permission denied")


def test_eval_and_bag_writers_check_their_outputs_first(tmp_path, seq_file, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    bag = tmp_path / "seq.mcap"
    assert main(["bag", "import", str(seq_file), "--out", str(bag)]) == 0
    capsys.readouterr()
    for argv in (
        ["eval", "--gt", seq_file, "--pred", seq_file, "--json", blocker / "m.json", "--quiet"],
        ["eval", "--gt", seq_file, "--pred", seq_file, "--csv", blocker / "m.csv", "--quiet"],
        ["bag", "export", bag, "--out", blocker / "x.npz"],
        ["bag", "import", seq_file, "--out", blocker / "x.mcap"],
    ):
        code, err = run_cli(capsys, *argv)
        assert code == 2, argv
        assert_one_line(err, "a_file is a file")


# ---------------------------------------------------------------- 9: pickles that run code
class _RunsCode:
    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_pickle_that_would_run_code_is_refused(tmp_path, capsys):
    import joblib

    from repho_ros.formats import load_any

    marker = tmp_path / "code_ran"
    pkl = tmp_path / "Date03_Sub03_boxmedium_k1.pkl"
    joblib.dump({"poses": np.zeros((3, 156), np.float32), "extra": _RunsCode(str(marker))}, pkl)
    with pytest.raises(InputError, match=r"Date03_Sub03_boxmedium_k1.pkl: refusing to load: .*posix.system"):
        load_any(pkl)
    code, err = run_cli(capsys, "eval", "--gt", pkl, "--pred", pkl, "--quiet")
    assert code == 2
    assert_one_line(err, "refusing to load", "system")
    assert not marker.exists()


def test_restricted_unpickler_reads_what_vistracker_writes(tmp_path):
    """Arrays of every dtype VisTracker files hold, plain containers, and a compressed joblib file."""
    import joblib

    from repho_ros.formats.safe_pickle import safe_load

    data = {
        "poses": np.random.default_rng(0).normal(size=(4, 156)).astype(np.float32),
        "frames": np.array(["t0001.000"]),
        "recon_exist": np.ones(4, bool),
        "gender": "male",
        "n": 3,
        "nested": [1.5, (2, "a")],
        "s": np.float32(2.0),
    }
    for compress in (0, 3):
        path = tmp_path / f"ok{compress}.pkl"
        joblib.dump(data, path, compress=compress)
        got = safe_load(path)
        assert np.array_equal(got["poses"], data["poses"]) and got["poses"].dtype == np.float32
        assert got["frames"][0] == "t0001.000" and got["nested"] == [1.5, (2, "a")] and got["s"] == 2.0


# ---------------------------------------------------------------- 10: MCAP bags as inputs
def test_eval_and_refine_read_an_mcap_bag(tmp_path, capsys):
    from msg_adapters.bagfile import write_sequence_bag
    from repho_ros.cli.inputs import load_input

    gt = standing_box_sequence(10)
    noisy = standing_box_sequence(10)
    noisy.human.trans_m += 0.01
    bag = write_sequence_bag(tmp_path / "pair.mcap", {"/repho/kinematic": noisy, "/repho/ground_truth": gt}, 0)
    code = main(["eval", "--gt", str(bag), "--pred", str(bag), "--quiet", "--json", str(tmp_path / "m.json")])
    assert code == 0
    metrics = json.loads((tmp_path / "m.json").read_text())["pair"]
    assert metrics["CD-H"] == pytest.approx(1.0, abs=0.05)  # every vertex 1 cm off [cm]
    got = load_input(str(bag))
    assert np.allclose(got.human.trans_m, noisy.human.trans_m, atol=1e-6)
    capsys.readouterr()
    code, err = run_cli(
        capsys, "refine", bag, "--namespace", "/repho/refined", "--out", tmp_path / "o.npz", "--preset", "test"
    )
    assert code == 2
    assert_one_line(err, "no sequence under /repho/refined", "/repho/ground_truth, /repho/kinematic")
