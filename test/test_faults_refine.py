"""``repho refine`` under SIGTERM / SIGINT (best output so far, exit 143 / 130, exact resume), typed YAML
settings, and resume errors in one line. The runs are in this process (``main``), on an MCAP input."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from repho_ros.cli.main import main
from repho_ros.config import CONFIG_DIR
from test.fixtures import standing_box_sequence

#: 6 iterations of the test preset (2 directions x 4 worlds x 8 steps each), checkpoints every 2.
SAMPLES = 384


def refine_argv(source: Path, out: Path, *extra) -> list[str]:
    return [
        "refine",
        str(source),
        "--out",
        str(out),
        "--preset",
        "test",
        "--samples",
        str(SAMPLES),
        "--seed",
        "5",
        "--quiet",
        *map(str, extra),
    ]


def signal_after_checkpoint(run_dir: Path, signum: int, after_iteration: int) -> threading.Thread:
    """Send ``signum`` to this process once the checkpoint of ``after_iteration`` was written."""
    import torch

    def watch():
        end = time.monotonic() + 120
        ckpt = run_dir / "checkpoint.pt"
        while time.monotonic() < end:
            try:
                if ckpt.exists() and torch.load(ckpt, weights_only=False)["iteration"] >= after_iteration:
                    os.kill(os.getpid(), signum)
                    return
            except Exception:  # noqa: BLE001 - the file is being replaced; look again
                pass
            time.sleep(0.02)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    return t


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    from msg_adapters.bagfile import write_sequence_bag

    seq = standing_box_sequence(24)
    return write_sequence_bag(tmp_path_factory.mktemp("in") / "box.mcap", {"/repho/kinematic": seq}, 0)


@pytest.fixture(scope="module")
def uninterrupted(bag, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ref") / "out.npz"
    assert main(refine_argv(bag, out)) == 0
    return out


@pytest.mark.slow
def test_sigterm_and_sigint_write_the_best_output_and_resume_exactly(bag, uninterrupted, tmp_path, capsys):
    from repho_ros.data.io_repho import load_sequence

    out = tmp_path / "out.npz"
    run_dir = tmp_path / "out.run"
    signal_after_checkpoint(run_dir, signal.SIGTERM, 2)
    assert main(refine_argv(bag, out)) == 143
    err = capsys.readouterr().err
    assert "stopped by SIGTERM after iteration" in err and "--resume continues from iteration" in err
    stopped = load_sequence(out)  # the best refined output so far
    at = stopped.meta["stopped_at_iteration"]
    assert 3 <= at < SAMPLES // 64
    assert (run_dir / "stopped.json").exists()
    signal_after_checkpoint(run_dir, signal.SIGINT, 4)
    code = main(refine_argv(bag, out, "--resume"))
    capsys.readouterr()
    if code == 130:  # stopped again (unless the run reached the end first)
        assert main(refine_argv(bag, out, "--resume")) == 0
    else:
        assert code == 0
    assert out.read_bytes() == uninterrupted.read_bytes()
    assert not (run_dir / "stopped.json").exists() and not list(tmp_path.glob("**/*.tmp*"))


def test_resume_with_another_model_is_one_line(bag, uninterrupted, tmp_path, capsys):
    """A checkpoint whose networks do not fit (other hidden sizes): torch's 8-line message, cut to one."""
    cfg = yaml.safe_load((CONFIG_DIR / "refine.yaml").read_text())
    cfg["test"]["refine"]["ppo"]["actor_hidden_dims"] = [16]
    other = tmp_path / "refine.yaml"
    other.write_text(yaml.safe_dump(cfg))
    run_dir = uninterrupted.with_name("out.run")
    code = main(refine_argv(bag, tmp_path / "o.npz", "--run-dir", run_dir, "--config", other, "--resume"))
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "checkpoint.pt" in lines[0] and "does not fit" in lines[0] and "Traceback" not in err, (
        err
    )


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("max_seconds", "soon", "expected float, got str 'soon'"),
        ("ppo.actor_hidden_dims", 32, "expected list of int, got int 32"),
        ("ppo.actor_hidden_dims", [32, "wide"], "expected list of int, got list [32, 'wide']"),
    ],
)
def test_wrong_types_in_a_refine_yaml_are_one_line(tmp_path, capsys, key, value, expected):
    cfg = yaml.safe_load((CONFIG_DIR / "refine.yaml").read_text())
    block = cfg["test"]["refine"]
    *parents, leaf = key.split(".")
    for p in parents:
        block = block[p]
    block[leaf] = value
    path = tmp_path / "refine.yaml"
    path.write_text(yaml.safe_dump(cfg))
    seq = tmp_path / "s.npz"
    from repho_ros.data.io_repho import save_sequence

    save_sequence(standing_box_sequence(6), seq)
    code = main(["refine", str(seq), "--out", str(tmp_path / "o.npz"), "--preset", "test", "--config", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert f"test.refine.{key}: {expected}" in lines[0], lines[0]


def test_typed_coercion_of_floats_lists_and_tuples():
    from repho_ros.config import from_dict
    from repho_ros.errors import InputError
    from repho_ros.synth.camera import CameraConfig
    from repho_ros.train.config import RefineConfig

    cfg = from_dict(RefineConfig, {"max_seconds": 60, "ppo": {"actor_hidden_dims": [64, 32.0]}}, "x")
    assert cfg.max_seconds == 60.0 and isinstance(cfg.max_seconds, float)
    assert cfg.ppo.actor_hidden_dims == [64, 32] and all(type(v) is int for v in cfg.ppo.actor_hidden_dims)
    assert from_dict(RefineConfig, {"max_seconds": "1e-3"}, "x").max_seconds == pytest.approx(
        1e-3
    )  # YAML reads 1e-3 as text
    assert from_dict(CameraConfig, {"distance_m": [2, 3]}, "c").distance_m == (2.0, 3.0)
    for data, message in (
        ({"max_seconds": True}, "x.max_seconds: expected float, got bool True"),
        ({"max_seconds": [1.0]}, "x.max_seconds: expected float, got list [1.0]"),
        ({"num_envs": 2.5}, "x.num_envs: expected int, got float 2.5"),
    ):
        with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
            from_dict(RefineConfig, data, "x")
    with pytest.raises(InputError, match=r"c.distance_m: expected tuple of 2 float, got list \[1, 2, 3\]"):
        from_dict(CameraConfig, {"distance_m": [1, 2, 3]}, "c")
    assert np.isclose(from_dict(CameraConfig, {"height_m": ["1.0", 2]}, "c").height_m[0], 1.0)
