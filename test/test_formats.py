"""Real formats: writers and readers round-trip; templates; dispatch."""

from __future__ import annotations

import json
import sys
import types

import joblib
import numpy as np
import pytest
import trimesh

from repho_ros.data.io_repho import save_sequence
from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.formats import (
    FormatWarning,
    detect_format,
    invert_rigid,
    load_any,
    load_template,
    object_from_sequence_name,
    template_filename,
    transform_sequence,
    write_behave,
    write_vistracker,
)
from repho_ros.formats.behave import OBJECT_FILE, SMPL_FILE
from test.test_formats_data import edit_npz, edit_pickle, moving_sequence, random_camera, random_pose_sequence


def _assert_same(a, b, pose_tol=1e-6, vert_tol=1e-5, frames=None):
    sel = slice(None) if frames is None else frames
    assert np.abs(a.human.pose_aa[sel, 1:] - b.human.pose_aa[sel, 1:]).max() < pose_tol
    ga, gb = axis_angle_to_matrix(a.human.pose_aa[sel, 0]), axis_angle_to_matrix(b.human.pose_aa[sel, 0])
    assert np.abs(ga - gb).max() < pose_tol
    assert np.abs(a.human.trans_m[sel] - b.human.trans_m[sel]).max() < pose_tol
    assert np.abs(a.obj.vertices(sel) - b.obj.vertices(sel)).max() < vert_tol


def test_vistracker_round_trip_with_known_camera(tmp_path, rng):
    seq = random_pose_sequence(rng)
    cam = random_camera(rng)
    path = write_vistracker(seq, tmp_path, cam)
    assert path == tmp_path / "recon_repho" / "Date01_Sub01_boxmedium_hand_k1.pkl"
    assert (tmp_path / "objects" / "boxmedium" / "boxmedium_f1000.ply").is_file()
    back = load_any(path, world_from_source=invert_rigid(cam))
    assert back.name == seq.name and back.fps == 30.0 and back.human.gender == "male"
    assert back.obj.name == "boxmedium" and back.obj.scale == pytest.approx(1.3)
    assert np.array_equal(back.valid, seq.valid)
    assert np.allclose(back.frame_times_s, seq.frame_times_s, atol=1e-12)
    assert np.allclose(back.human.betas, seq.human.betas, atol=1e-6)
    # the global orientation keeps its axis-angle form too (angles < pi)
    assert np.abs(back.human.pose_aa[:, 0] - seq.human.pose_aa[:, 0]).max() < 1e-6
    _assert_same(back, seq)
    assert np.allclose(back.world_from_source, np.eye(4) @ invert_rigid(cam))


def test_vistracker_pickle_follows_the_row_vector_convention(tmp_path, rng):
    seq = random_pose_sequence(rng, 5)
    cam = random_camera(rng)
    data = joblib.load(write_vistracker(seq, tmp_path, cam))
    assert data["poses"].shape == (5, 156) and data["betas"].shape == (5, 10) and data["obj_angles"].shape == (5, 3, 3)
    assert list(data["frames"][:2]) == ["t0000.000", "t0000.033"]
    v_c = np.asarray(seq.obj.mesh.vertices)  # the fixture box is already mean-centred
    v_cam = (v_c @ data["obj_angles"] + data["obj_trans"][:, None]) * data["obj_scales"][:, None, None]
    expected = seq.obj.vertices() @ cam[:3, :3].T + cam[:3, 3]
    assert np.abs(v_cam - expected).max() < 1e-5
    # root_joints are the pelvis in the camera frame
    cam_seq = transform_sequence(seq, cam)
    from repho_ros.body.skeleton import Skeleton

    pos, _ = Skeleton.mean_shape().forward_kinematics(cam_seq.human.pose_aa, cam_seq.human.trans_m)
    assert np.abs(data["root_joints"] - pos[:, 0]).max() < 1e-5


def test_vistracker_round_trip_with_estimated_world(tmp_path, rng):
    seq = moving_sequence(40)
    cam = random_camera(rng)
    back = load_any(write_vistracker(seq, tmp_path, cam))
    new_from_orig = back.world_from_source @ cam  # the estimated world differs by a rigid motion
    _assert_same(back, transform_sequence(seq, new_from_orig))
    assert back.meta["world_frame"]["method"] == "fused_cues"


def test_behave_round_trip_drops_invalid_frames_and_holds_them(tmp_path, rng):
    seq = random_pose_sequence(rng)
    cam = random_camera(rng)
    seq_dir = write_behave(seq, tmp_path, cam)
    assert seq_dir == tmp_path / seq.name and (seq_dir / SMPL_FILE).is_file()
    with np.load(seq_dir / OBJECT_FILE) as z:
        assert z["angles"].shape == (10, 3) and str(z["frame_times"][3]) == "t0000.133"  # frames 3, 7 left out
    assert detect_format(seq_dir) == "behave"
    back = load_any(seq_dir, world_from_source=invert_rigid(cam))
    assert back.num_frames == 12 and back.fps == 30.0 and np.array_equal(back.valid, seq.valid)
    assert np.allclose(back.frame_times_s, seq.frame_times_s, atol=1e-12)
    assert back.obj.scale == 1.0  # BEHAVE has no scale: it is baked into the written template
    _assert_same(back, seq, frames=seq.valid)
    # invalid frames hold the previous frame's values
    assert np.array_equal(back.human.pose_aa[3], back.human.pose_aa[2])
    assert np.array_equal(back.obj.rot[7], back.obj.rot[6])


def test_behave_frames_missing_from_one_file_are_invalid(tmp_path, rng):
    seq = moving_sequence(20)
    seq_dir = write_behave(seq, tmp_path, random_camera(rng))
    with np.load(seq_dir / OBJECT_FILE) as z:
        keep = np.r_[0:5, 8:20]  # object not registered in frames 5..7
        edit_npz(
            seq_dir / OBJECT_FILE, angles=z["angles"][keep], trans=z["trans"][keep], frame_times=z["frame_times"][keep]
        )
    back = load_any(seq_dir)
    assert back.num_frames == 20
    assert np.flatnonzero(~back.valid).tolist() == [5, 6, 7]
    assert back.meta["frames_missing_object"] == 3 and back.meta["frames_missing_human"] == 0
    assert np.array_equal(back.obj.trans_m[5], back.obj.trans_m[4])
    assert np.array_equal(back.obj.trans_m[7], back.obj.trans_m[4])
    assert not np.array_equal(back.human.trans_m[6], back.human.trans_m[4])  # the human is registered there


def test_intercap_names_objects_and_kinect(tmp_path, rng):
    seq = moving_sequence(20)
    seq.name = "ICapS01_sub02_obj03_Seg_1"
    seq.obj.name = "soccerball"
    cam = random_camera(rng)
    seq_dir = write_behave(seq, tmp_path / "b", cam)
    (seq_dir / "info.json").unlink()  # the object then comes from the sequence name
    assert detect_format(seq_dir) == "intercap"
    back = load_any(seq_dir / SMPL_FILE, world_from_source=invert_rigid(cam))
    assert back.obj.name == "soccerball" and back.meta["source_format"] == "intercap"
    _assert_same(back, seq)
    pkl = write_vistracker(seq, tmp_path / "v", cam)
    assert pkl.name == "ICapS01_sub02_obj03_Seg_1_k0.pkl"


def test_object_names_from_sequence_names():
    assert object_from_sequence_name("Date03_Sub04_chairwood_sit") == "chairwood"
    assert object_from_sequence_name("Date01_Sub01_boxmedium") == "boxmedium"
    assert object_from_sequence_name("ICapS02_sub01_obj08_Seg_0") == "fantabottle"
    assert object_from_sequence_name("ICapS03_sub07_obj10_Seg_3") == "stool"
    assert object_from_sequence_name("ICapS03_sub07_obj11_Seg_3") is None
    assert object_from_sequence_name("my_clip") is None


def test_template_files_are_found_and_mean_centred(tmp_path):
    assert template_filename("chairblack") == "chairblack_f2500.ply"
    assert template_filename("tablesquare") == "tablesquare_f2000.ply"
    assert template_filename("monitor") == "monitor_closed_f1000.ply"
    assert template_filename("yogaball") == "yogaball_f1000.ply"
    box = trimesh.creation.box(extents=(0.4, 0.2, 0.1))
    box.apply_translation([1.0, 2.0, 3.0])
    (tmp_path / "chairwood").mkdir()
    box.export(tmp_path / "chairwood" / "chairwood_f2500.ply")
    mesh, where = load_template("chairwood", tmp_path)
    assert where.endswith("chairwood_f2500.ply")
    assert np.allclose(np.asarray(mesh.vertices).mean(axis=0), 0.0, atol=1e-6)
    assert np.allclose(mesh.extents, [0.4, 0.2, 0.1], atol=1e-6)
    # InterCap's numbered files (objs/NN.ply) are accepted as well
    box.export(tmp_path / "07.ply")
    assert load_template("chair", tmp_path)[1].endswith("07.ply")


def test_procedural_fallback_is_used_without_template_files(tmp_path, monkeypatch):
    fake = types.ModuleType("repho_ros.synth.objects")
    fake.OBJECT_NAMES = ("widget",)
    fake.make_object = lambda name: trimesh.creation.box(extents=(0.2, 0.2, 0.2)).apply_translation([0, 0, 0.1])
    monkeypatch.setitem(sys.modules, "repho_ros.synth.objects", fake)
    mesh, where = load_template("widget", tmp_path)
    assert where == "procedural" and np.allclose(np.asarray(mesh.vertices).mean(axis=0), 0.0)


def test_loader_uses_procedural_template_when_none_is_written(tmp_path, rng):
    pytest.importorskip("repho_ros.synth.objects")
    from repho_ros.synth.objects import make_object

    seq = moving_sequence(10)
    seq.obj.mesh = make_object("boxmedium")
    cam = random_camera(rng)
    path = write_vistracker(seq, tmp_path, cam, template=False)
    back = load_any(path, world_from_source=invert_rigid(cam))
    assert back.meta["template_source"] == "procedural"
    _assert_same(back, seq)
    with pytest.warns(FormatWarning, match="no template for 'boxmedium'"):
        load_any(path, object_dir=tmp_path / "elsewhere", world_from_source=invert_rigid(cam))


def test_load_any_reads_project_files_unchanged(tmp_path, box_sequence):
    path = save_sequence(box_sequence, tmp_path / "s.npz")
    assert detect_format(path) == "repho"
    back = load_any(path)
    assert np.array_equal(back.human.pose_aa, box_sequence.human.pose_aa)
    assert np.array_equal(back.world_from_source, np.eye(4))


def test_smpl_72_poses_are_accepted_with_a_warning(tmp_path, rng):
    seq = random_pose_sequence(rng, 6)
    cam = random_camera(rng)
    path = write_vistracker(seq, tmp_path, cam)
    data = joblib.load(path)
    edit_pickle(path, poses=data["poses"][:, :72])
    with pytest.warns(FormatWarning, match=r"poses.*SMPL poses"):
        back = load_any(path, world_from_source=invert_rigid(cam))
    assert np.all(back.human.pose_aa[:, 22:] == 0)
    assert np.abs(back.human.pose_aa[:, 1:22] - seq.human.pose_aa[:, 1:22]).max() < 1e-6


def test_behave_info_json_names_the_object(tmp_path, rng):
    seq = moving_sequence(10)
    seq.name = "my_capture"
    cam = random_camera(rng)
    seq_dir = write_behave(seq, tmp_path, cam)
    assert json.loads((seq_dir / "info.json").read_text()) == {"cat": "boxmedium", "gender": "female"}
    assert load_any(seq_dir, world_from_source=invert_rigid(cam)).obj.name == "boxmedium"
