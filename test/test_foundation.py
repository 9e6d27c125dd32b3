"""Rotations, skeleton, the project file format and the config loader."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from repho_ros.body.geometry import sample_body_surface
from repho_ros.body.skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS, Skeleton
from repho_ros.config import doc_field, field_docs, flatten, from_dict, from_flat
from repho_ros.data import rotations as rot
from repho_ros.data.io_repho import load_sequence, save_sequence
from repho_ros.errors import InputError


def test_axis_angle_matrix_quat_round_trip(rng):
    aa = rng.normal(size=(100, 3))
    aa *= (rng.random((100, 1)) * 3.0) / np.linalg.norm(aa, axis=1, keepdims=True)  # angles < 3 rad
    mat = rot.axis_angle_to_matrix(aa)
    assert np.allclose(mat @ np.swapaxes(mat, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(rot.matrix_to_axis_angle(mat), aa, atol=1e-9)
    q = rot.axis_angle_to_quat(aa)
    assert np.allclose(rot.quat_to_matrix(q), mat, atol=1e-12)


def test_rotation_90_about_x_maps_y_to_z():
    m = rot.axis_angle_to_matrix(np.array([np.pi / 2, 0, 0]))
    assert np.allclose(m @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    assert rot.rotation_angle_between(np.eye(3), m) == pytest.approx(np.pi / 2)


def test_project_to_so3_reports_deviation():
    m = np.eye(3) * 1.1
    r, dev = rot.project_to_so3(m)
    assert np.allclose(r, np.eye(3))
    assert dev == pytest.approx(np.sqrt(3) * 0.1)


def test_skeleton_tree_and_rest_pose():
    assert len(JOINT_NAMES) == NUM_JOINTS == 52
    assert all(PARENTS[j] < j for j in range(1, 52))
    skel = Skeleton.mean_shape()
    pos, glob = skel.forward_kinematics(np.zeros((52, 3)), np.zeros(3))
    assert np.allclose(pos, skel.rest_joints())
    assert np.allclose(glob, np.eye(3))
    # left knee offset is the table value, right mirrors it
    assert np.allclose(skel.offsets_m[4], [0.0435, -0.3865, 0.0080])
    assert np.allclose(skel.offsets_m[5], [-0.0435, -0.3865, 0.0080])


def test_fk_rotating_the_root_rotates_everything():
    skel = Skeleton.mean_shape()
    pose = np.zeros((52, 3))
    pose[0] = [0, 0, np.pi / 2]
    pos, _ = skel.forward_kinematics(pose, np.zeros(3))
    rest = skel.rest_joints()
    rz = rot.rot_z(np.pi / 2)
    expected = (rest - rest[0]) @ rz.T + rest[0]
    assert np.allclose(pos, expected, atol=1e-12)


def test_standing_fixture_has_feet_on_the_floor(box_sequence):
    skel = Skeleton.mean_shape()
    pos, glob = skel.forward_kinematics(box_sequence.human.pose_aa[:1], box_sequence.human.trans_m[:1])
    pts, _ = sample_body_surface(skel, 2000).world(pos, glob)
    assert abs(pts[0, :, 2].min()) < 1e-3
    assert 1.6 < pts[0, :, 2].max() < 1.85


def test_sequence_file_round_trip_is_exact(tmp_path, box_sequence, rng):
    seq = box_sequence
    seq.human.pose_aa = rng.normal(size=seq.human.pose_aa.shape)
    seq.valid[3] = False
    seq.meta = {"source": "test", "seed": 3}
    path = save_sequence(seq, tmp_path / "s")
    back = load_sequence(path)
    assert back.name == seq.name and back.fps == seq.fps and back.meta == seq.meta
    for a, b in (
        (back.human.pose_aa, seq.human.pose_aa),
        (back.obj.rot, seq.obj.rot),
        (back.obj.trans_m, seq.obj.trans_m),
        (back.valid, seq.valid),
        (back.obj.mesh.vertices, seq.obj.mesh.vertices),
    ):
        assert np.array_equal(a, b)


def test_sequence_file_errors_name_file_and_key(tmp_path, box_sequence):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(InputError, match="bad.npz"):
        load_sequence(bad)
    box_sequence.human.trans_m[2, 1] = np.nan
    path = save_sequence(box_sequence, tmp_path / "nan.npz")
    with pytest.raises(InputError, match=r"nan.npz \[human.trans_m\]: non-finite"):
        load_sequence(path)


@dataclass
class _Inner:
    gain: float = doc_field(2.0, "a gain")


@dataclass
class _Outer:
    steps: int = doc_field(3, "number of steps")
    inner: _Inner = doc_field(_Inner, "nested")
    names: list = doc_field(["a"], "names")


def test_config_nested_flat_round_trip():
    cfg = from_dict(_Outer, {"steps": 5, "inner": {"gain": 1}})
    assert cfg.steps == 5 and cfg.inner.gain == 1.0 and isinstance(cfg.inner.gain, float)
    flat = flatten(cfg)
    assert flat == {"steps": 5, "inner.gain": 1.0, "names": ["a"]}
    assert from_flat(_Outer, flat) == cfg
    assert field_docs(_Outer)["inner.gain"] == "a gain"
    with pytest.raises(InputError, match="unknown config keys"):
        from_dict(_Outer, {"stepz": 1})


def test_smplh_model_files_wrong_path_is_one_clear_error(tmp_path):
    from repho_ros.body.smplh_model import find_model_file, load_smplh

    with pytest.raises(InputError, match="SMPL-H model directory not found"):
        load_smplh(tmp_path / "nowhere", "male")
    (tmp_path / "smplh").mkdir()
    with pytest.raises(InputError, match="no SMPLH_MALE.pkl or .npz"):
        load_smplh(tmp_path, "male")
    with pytest.raises(InputError, match="unknown gender"):
        find_model_file(tmp_path, "robot")
    (tmp_path / "smplh" / "SMPLH_FEMALE.npz").write_bytes(b"")
    assert find_model_file(tmp_path, "female").name == "SMPLH_FEMALE.npz"
