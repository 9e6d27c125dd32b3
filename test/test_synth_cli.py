"""``repho synth``: listing, writing GT + noisy files, the noise YAML, and one-line errors."""

import numpy as np
import pytest

from repho_ros.cli.main import main
from repho_ros.data.io_repho import load_sequence
from repho_ros.synth import KINDS
from repho_ros.synth.long_kinds import LONG_KINDS


def test_list_names_the_kinds(capsys):
    assert main(["synth", "--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out] == list(KINDS) + list(LONG_KINDS)  # the long kinds last


def test_writes_gt_and_noisy_in_the_project_format(tmp_path, capsys):
    assert main(["synth", "--kind", "turn_ball", "--seed", "2", "--out", str(tmp_path)]) == 0
    gt, noisy = load_sequence(tmp_path / "gt.npz"), load_sequence(tmp_path / "noisy.npz")
    assert gt.meta["kind"] == "turn_ball" and gt.meta["seed"] == 2 and gt.valid.all()
    assert gt.num_frames == noisy.num_frames and not np.allclose(gt.human.trans_m, noisy.human.trans_m)
    assert noisy.meta["camera_from_world"] == gt.meta["camera_from_world"]
    assert "gt.npz" in capsys.readouterr().out


def test_noise_yaml_is_applied(tmp_path):
    cfg = tmp_path / "noise.yaml"
    keys = [
        "joint_rot_std_rad",
        "finger_rot_std_rad",
        "global_orient_std_rad",
        "root_jitter_m",
        "depth_drift_m",
        "obj_depth_drift_m",
        "obj_trans_jitter_m",
        "obj_rot_jitter_rad",
        "occlusion_rate_hz",
        "hand_offset_m",
        "floor_offset_m",
        "dropout_rate",
    ]
    cfg.write_text("/synth:\n  ros__parameters:\n    noise:\n" + "".join(f"      {k}: 0.0\n" for k in keys))
    assert (
        main(["synth", "--kind", "sit_stool", "--seed", "0", "--out", str(tmp_path / "o"), "--noise-config", str(cfg)])
        == 0
    )
    gt, noisy = load_sequence(tmp_path / "o" / "gt.npz"), load_sequence(tmp_path / "o" / "noisy.npz")
    assert np.array_equal(gt.human.pose_aa, noisy.human.pose_aa) and np.array_equal(gt.obj.trans_m, noisy.obj.trans_m)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["synth", "--kind", "juggle", "--out", "X"], "unknown kind 'juggle'"),
        (["synth", "--out", "X"], "--kind"),
        (["synth", "--kind", "lift_box"], "--out"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv, needle, tmp_path, capsys):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and err[0].startswith("repho synth: error:")


def test_bad_noise_yaml_key_exits_2(tmp_path, capsys):
    cfg = tmp_path / "noise.yaml"
    cfg.write_text("depth_drift: 0.1\n")
    assert main(["synth", "--kind", "lift_box", "--out", str(tmp_path / "o"), "--noise-config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "depth_drift" in err[0]
    assert not (tmp_path / "o").exists()  # nothing written


def test_real_formats_are_written_through_the_format_writers(tmp_path):
    pytest.importorskip("repho_ros.formats")
    for fmt in ("vistracker", "behave"):
        out = tmp_path / fmt
        assert main(["synth", "--kind", "push_box", "--seed", "1", "--out", str(out), "--format", fmt]) == 0
        for label in ("gt", "noisy"):
            written = [p for p in (out / label).rglob("*") if p.is_file()]
            suffixes = {p.suffix for p in written}
            assert ".ply" in suffixes and (".pkl" in suffixes if fmt == "vistracker" else ".npz" in suffixes)
