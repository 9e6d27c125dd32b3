"""Bad input to the real-format readers: one clear error (or warning) naming file, key and problem."""

from __future__ import annotations

import joblib
import numpy as np
import pytest

from repho_ros.errors import InputError, UnknownObjectError
from repho_ros.formats import FormatWarning, invert_rigid, load_any, write_behave, write_vistracker
from repho_ros.formats.behave import OBJECT_FILE, SMPL_FILE
from test.test_formats_data import edit_npz, edit_pickle, moving_sequence, random_camera


@pytest.fixture
def cam(rng):
    return random_camera(rng)


@pytest.fixture
def pkl(tmp_path, cam):
    return write_vistracker(moving_sequence(20), tmp_path, cam)


@pytest.fixture
def behave_dir(tmp_path, cam):
    return write_behave(moving_sequence(20), tmp_path, cam)


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _raises(exc_type, path, key, *words):
    """Context manager: ``exc_type`` whose message names the file, the key and the given words."""
    import re

    pattern = re.escape(str(path)) + ".*" + (re.escape(f"[{key}]") if key else "") + ".*" + ".*".join(words)
    return pytest.raises(exc_type, match=pattern)


def test_truncated_pickle(pkl):
    _truncate(pkl)
    with _raises(InputError, pkl, None, "truncated"):
        load_any(pkl)


def test_truncated_behave_file(behave_dir):
    _truncate(behave_dir / SMPL_FILE)
    with _raises(InputError, behave_dir / SMPL_FILE, None, "truncated"):
        load_any(behave_dir)


def test_truncated_template(pkl):
    ply = pkl.parent.parent / "objects" / "boxmedium" / "boxmedium_f1000.ply"
    _truncate(ply, 0.6)
    with _raises(InputError, ply, None, "mesh"):
        load_any(pkl)


def test_missing_key_in_pickle(pkl):
    edit_pickle(pkl, obj_trans=None)
    with _raises(InputError, pkl, "obj_trans", "missing key"):
        load_any(pkl)


def test_missing_key_in_behave_file(behave_dir):
    edit_npz(behave_dir / OBJECT_FILE, angles=None)
    with _raises(InputError, behave_dir / OBJECT_FILE, "angles", "missing key"):
        load_any(behave_dir)


def test_missing_parameter_file(behave_dir):
    (behave_dir / OBJECT_FILE).unlink()
    with _raises(InputError, behave_dir, None, OBJECT_FILE):
        load_any(behave_dir)


@pytest.mark.parametrize(
    "key,value", [("poses", np.zeros((20, 100))), ("obj_angles", np.zeros((20, 3))), ("trans", np.zeros((20, 2)))]
)
def test_wrong_shape(pkl, key, value):
    edit_pickle(pkl, **{key: value})
    with _raises(InputError, pkl, key, "expected shape"):
        load_any(pkl)


def test_wrong_shape_in_behave_file(behave_dir):
    edit_npz(behave_dir / OBJECT_FILE, angles=np.zeros((20, 4)))
    with _raises(InputError, behave_dir / OBJECT_FILE, "angles", "expected shape"):
        load_any(behave_dir)


@pytest.mark.parametrize("key,bad", [("trans", np.nan), ("obj_trans", np.inf), ("poses", -np.inf)])
def test_non_finite_values_in_a_valid_frame(pkl, key, bad):
    arr = joblib.load(pkl)[key].copy()
    arr[4, 1] = bad
    edit_pickle(pkl, **{key: arr})
    with _raises(InputError, pkl, key, "non-finite", "frame 4"):
        load_any(pkl)


def test_non_finite_values_in_behave_file(behave_dir):
    with np.load(behave_dir / SMPL_FILE) as z:
        trans = z["trans"].copy()
    trans[2, 0] = np.nan
    edit_npz(behave_dir / SMPL_FILE, trans=trans)
    with _raises(InputError, behave_dir / SMPL_FILE, "trans", "non-finite", "frame 2"):
        load_any(behave_dir)


def test_non_finite_values_in_a_frame_without_reconstruction_are_held(pkl, cam):
    data = joblib.load(pkl)
    trans, exist = data["trans"].copy(), data["recon_exist"].copy()
    trans[4], exist[4] = np.nan, False
    edit_pickle(pkl, trans=trans, recon_exist=exist)
    seq = load_any(pkl, world_from_source=invert_rigid(cam))
    assert not seq.valid[4] and seq.valid[3]
    assert np.array_equal(seq.human.trans_m[4], seq.human.trans_m[3])


def test_non_orthonormal_rotation_is_projected_with_a_warning(pkl, cam):
    angles = joblib.load(pkl)["obj_angles"].astype(np.float64)
    angles[6] *= 1.05
    edit_pickle(pkl, obj_angles=angles)
    with pytest.warns(FormatWarning, match=r"\[obj_angles\].*non-orthonormal.*frame 6"):
        seq = load_any(pkl, world_from_source=invert_rigid(cam))
    rot = seq.obj.rot[6]
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) and np.linalg.det(rot) == pytest.approx(1.0)


def test_reflection_is_not_a_rotation(pkl):
    angles = joblib.load(pkl)["obj_angles"].astype(np.float64)
    angles[6] = -angles[6]
    edit_pickle(pkl, obj_angles=angles)
    with _raises(InputError, pkl, "obj_angles", "frame 6 is not a rotation"):
        load_any(pkl)


def test_unknown_object_name(pkl):
    edit_pickle(pkl, obj_name="spaceship")
    with _raises(UnknownObjectError, pkl, "object", "spaceship", "known:.*boxmedium"):
        load_any(pkl)


def test_sequence_name_without_an_object(tmp_path, cam):
    seq = moving_sequence(10)
    seq.name = "clip"
    path = write_vistracker(seq, tmp_path, cam)
    edit_pickle(path, obj_name=None)
    with _raises(InputError, path, "obj_name", "cannot tell the object"):
        load_any(path)
    assert load_any(path, obj_name="boxmedium").obj.name == "boxmedium"


@pytest.mark.parametrize("key", ["trans", "obj_angles", "frames", "recon_exist"])
def test_frame_count_mismatch_in_pickle(pkl, key):
    arr = joblib.load(pkl)[key]
    edit_pickle(pkl, **{key: arr[:-1]})
    with _raises(InputError, pkl, key, "frame count mismatch: 19 frames but poses has 20"):
        load_any(pkl)


def test_frame_count_mismatch_in_behave_file(behave_dir):
    with np.load(behave_dir / SMPL_FILE) as z:
        names = z["frame_times"]
    edit_npz(behave_dir / SMPL_FILE, frame_times=names[:-2])
    with _raises(InputError, behave_dir / SMPL_FILE, "frame_times", "frame count mismatch"):
        load_any(behave_dir)


def test_bad_frame_names(pkl):
    names = joblib.load(pkl)["frames"].copy()
    names[5] = names[4]
    edit_pickle(pkl, frames=names)
    with _raises(InputError, pkl, "frames", "not strictly increasing"):
        load_any(pkl)
    names = names.astype(object)
    names[5] = "frame_five"
    edit_pickle(pkl, frames=names)
    with _raises(InputError, pkl, "frames", "frame_five"):
        load_any(pkl)


def test_unsupported_paths(tmp_path):
    with _raises(InputError, tmp_path / "nope.pkl", None, "no such file"):
        load_any(tmp_path / "nope.pkl")
    (tmp_path / "notes.txt").write_text("hi")
    with _raises(InputError, tmp_path / "notes.txt", None, "unsupported file type"):
        load_any(tmp_path / "notes.txt")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with _raises(InputError, tmp_path / "other.npz", "format", "neither"):
        load_any(tmp_path / "other.npz")
    (tmp_path / "empty").mkdir()
    with _raises(InputError, tmp_path / "empty", None, "not a sequence folder"):
        load_any(tmp_path / "empty")
    joblib.dump([1, 2, 3], tmp_path / "list.pkl")
    with _raises(InputError, tmp_path / "list.pkl", None, "expected a dict"):
        load_any(tmp_path / "list.pkl")


def test_varying_object_scale_warns(pkl):
    scales = joblib.load(pkl)["obj_scales"].copy()
    scales[3] *= 1.1
    edit_pickle(pkl, obj_scales=scales)
    with pytest.warns(FormatWarning, match=r"\[obj_scales\].*varies"):
        load_any(pkl)


def test_writes_never_leave_partial_files(tmp_path, cam, monkeypatch):
    seq = moving_sequence(10)
    path = write_vistracker(seq, tmp_path, cam)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(joblib, "dump", boom)
    with pytest.raises(InputError, match="disk full"):
        write_vistracker(seq, tmp_path, cam)
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


@pytest.mark.parametrize("defect", ["truncated", "missing key", "wrong shape", "non-finite", "reflection", "object"])
def test_bad_files_end_the_cli_in_one_line_without_a_traceback(pkl, defect, capsys):
    from repho_ros.cli.main import main

    data = joblib.load(pkl)
    if defect == "truncated":
        _truncate(pkl)
    elif defect == "missing key":
        edit_pickle(pkl, obj_trans=None)
    elif defect == "wrong shape":
        edit_pickle(pkl, trans=np.zeros((20, 2)))
    elif defect == "non-finite":
        edit_pickle(pkl, trans=np.where(np.arange(20)[:, None] == 4, np.nan, data["trans"]))
    elif defect == "reflection":
        edit_pickle(pkl, obj_angles=-data["obj_angles"].astype(np.float64))
    else:
        edit_pickle(pkl, obj_name="spaceship")
    assert main(["eval", "--gt", str(pkl), "--pred", str(pkl), "--quiet"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "error" in lines[0] and pkl.name in lines[0] and "Traceback" not in err, err
