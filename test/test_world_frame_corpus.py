"""The world-frame estimate on the independent corpus (test/independent_corpus.py, not repho_ros.synth),
the corpus itself, and the user overrides (--up/--floor, --extrinsics)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.errors import InputError
from repho_ros.formats import load_any
from repho_ros.formats.checks import FormatWarning
from repho_ros.formats.world_frame import estimate_world_frame
from repho_ros.formats.world_override import WorldOverride, load_extrinsics, override_from_values, parse_up
from test.independent_corpus import (
    KINDS,
    evaluate_clip,
    lowest_foot_z,
    make_clip,
    random_camera,
    sole_points,
    write_corpus,
)

SAMPLE = 8  # clips 0..7 of seed 0: every kind, BEHAVE folders and VisTracker pickles


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return write_corpus(tmp_path_factory.mktemp("corpus"), SAMPLE, seed=0)


@pytest.fixture(scope="module")
def results(corpus):
    return {v: [evaluate_clip(r, v) for r in corpus] for v in ("noisy", "clean")}


def test_noisy_sample_estimates_within_the_targets(results):
    for r in results["noisy"]:
        assert r["up_err_deg"] <= 2.0, r
        assert abs(r["floor_err_m"]) <= 0.02, r


def test_clean_files_give_the_exact_frame(results):
    # bones 0.9-1.1 of the built-in ones and a tilted camera: the planted soles still give up exactly
    for r in results["clean"]:
        assert r["up_err_deg"] < 0.2 and abs(r["floor_err_m"]) < 0.005, r


@pytest.mark.parametrize("variant", ["clean", "noisy"])
def test_loaded_clips_start_with_the_feet_near_the_floor(results, variant):
    for r in results[variant]:
        assert abs(r["first_foot_z_m"]) <= 0.03, r


def test_the_simulated_reference_starts_with_the_feet_on_the_floor(corpus):
    """The MuJoCo reference the Refiner builds starts (first valid frame, forward) and ends (last,
    backward) with the lowest foot point within 1 cm of the floor: the loaded frame, moved onto the
    floor when it was farther (sim.grounding)."""
    from repho_ros.sim import Reference, SimConfig, build_model_for
    from repho_ros.sim.grounding import lowest_foot_z as sim_lowest_foot_z

    for rec in corpus[:4]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FormatWarning)
            seq = load_any(rec["noisy"])
        hoi = build_model_for(seq, SimConfig(preset="body"))
        ref = Reference.from_sequence(seq, hoi)
        ids = np.flatnonzero(seq.valid)
        for end in (int(ids[0]), int(ids[-1])):
            loaded, simulated = lowest_foot_z(seq, end), sim_lowest_foot_z(hoi, ref.qpos[end])
            assert abs(simulated) <= 0.01 + 1e-9, (rec["name"], end, loaded, simulated)
            if abs(loaded) <= 0.01:  # near enough: the loaded frame as it is (the same foot boxes)
                assert abs(simulated - loaded) < 1e-6


def test_corpus_clips_do_what_they_claim():
    rng = np.random.default_rng(5)
    for kind in KINDS:
        clip = make_clip(kind, rng)
        body, pos, rot = clip["body"], clip["pos"], clip["rot"]
        assert 0.9 <= body.scale <= 1.1
        for side, ankle in enumerate((7, 8)):
            soles = sole_points(body, pos, rot, ankle)
            down = clip["planted"][:, side]
            # planted feet: flat on the floor (z = 0) and not moving
            assert np.abs(soles[down, :, 2]).max() < 1e-9
            assert np.ptp(soles[down, :, :2], axis=0).max() < 1e-6
        if "squat" in kind:
            assert pos[:, 0, 2].min() < 0.55  # deep: the pelvis comes down to ~0.45 m, heels stay down
        for lift in clip["lifts"]:
            assert 0.02 <= lift["height_m"] <= 0.05
            frames = (clip["t"] >= lift["start_s"]) & (clip["t"] <= lift["end_s"])
            rise = sole_points(body, pos, rot, (7, 8)[lift["side"]])[frames, :, 2].min(axis=1).max()
            assert abs(rise - lift["height_m"]) < 0.002
        if not clip["held"].any() or kind == "squat":
            rest = ~clip["held"]
            bottom = (clip["obj_rot"][rest] @ clip["mesh"].vertices.T)[:, 2].min(axis=1) + clip["obj_t"][rest, 2]
            assert np.abs(bottom).max() < 1e-9  # a resting box stands on the floor


def test_corpus_cameras_are_in_range():
    rng = np.random.default_rng(0)
    for _ in range(200):
        cam = random_camera(rng, np.zeros(3))
        world_from_cam = np.linalg.inv(cam)
        z, x = world_from_cam[:3, 2], world_from_cam[:3, 0]
        assert 0.6 <= world_from_cam[2, 3] <= 1.8
        pitch = np.degrees(np.arcsin(-z[2]))
        assert -1e-9 <= pitch <= 35 + 1e-9
        assert np.degrees(np.arcsin(abs(x[2]))) <= 10 + 1e-6  # roll tips the x axis out of the horizontal


def test_corpus_drops_two_percent_of_frames(corpus):
    for rec in corpus:
        assert rec["dropped"] == max(1, round(0.02 * rec["num_frames"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)
        seq = load_any(corpus[0]["noisy"])
    assert int((~seq.valid).sum()) == corpus[0]["dropped"]


# ----------------------------------------------------------------------------------------- overrides
def _truth(rec):
    cam = np.array(rec["camera_from_world"])
    up = cam[:3, :3] @ [0.0, 0.0, 1.0]
    return cam, up, float(-(up @ cam[:3, 3]))  # camera height above the floor


def _floor_points_camera(cam: np.ndarray) -> np.ndarray:
    pts = np.array([[0.3, -0.2, 0.0], [-1.0, 0.5, 0.0], [0.7, 1.1, 0.0]])
    return pts @ cam[:3, :3].T + cam[:3, 3]


def _world_of(seq, pts_cam):
    m = seq.world_from_source
    return pts_cam @ m[:3, :3].T + m[:3, 3]


def test_up_and_floor_override_gives_the_true_world(corpus):
    rec = corpus[0]
    cam, up, height = _truth(rec)
    seq = load_any(rec["noisy"], world_override=override_from_values(",".join(map(str, up)), height))
    assert np.abs(_world_of(seq, _floor_points_camera(cam))[:, 2]).max() < 1e-9
    assert seq.meta["world_frame"]["method"].startswith("given up and floor")


def test_up_override_alone_estimates_the_floor(corpus):
    rec = corpus[0]
    cam, up, _ = _truth(rec)
    seq = load_any(rec["clean"], world_override=WorldOverride(up=up))
    m = seq.world_from_source
    assert np.allclose(m[2, :3], up, atol=1e-12)  # world z is exactly the given up
    assert abs(lowest_foot_z(seq, 0)) < 0.005


@pytest.mark.parametrize("world", ["z_up", "behave_y_down"])
def test_extrinsics_file_gives_the_true_world(corpus, tmp_path, world):
    rec = corpus[1]
    cam, _, _ = _truth(rec)
    world_from_cam = np.linalg.inv(cam)
    data = {"rotation": world_from_cam[:3, :3].reshape(-1).tolist(), "translation": world_from_cam[:3, 3].tolist()}
    if world == "behave_y_down":  # a y-down world with the floor at y = 1.5 (the calibration's own frame)
        swap = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # z-up world -> y-down world
        data = {
            "rotation": (swap @ world_from_cam[:3, :3]).tolist(),
            "translation": (swap @ world_from_cam[:3, 3] + [0, 1.5, 0]).tolist(),
            "up": [0, -1, 0],
            "floor_m": -1.5,
        }
    path = tmp_path / "config.json"
    path.write_text(json.dumps(data))
    seq = load_any(rec["noisy"], world_override=load_extrinsics(path))
    assert np.abs(_world_of(seq, _floor_points_camera(cam))[:, 2]).max() < 1e-9
    assert str(path) in seq.meta["world_frame"]["method"]


def test_bad_overrides_name_the_problem(tmp_path):
    with pytest.raises(InputError, match="three finite numbers"):
        parse_up("1,2")
    with pytest.raises(InputError, match="not all zero"):
        parse_up("0,0,0")
    with pytest.raises(InputError, match="> 0"):
        override_from_values("", -1.2)
    with pytest.raises(InputError, match="not both"):
        override_from_values("0,-1,0", None, str(tmp_path / "x.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"rotation": [1, 0, 0, 0, 2, 0, 0, 0, 1], "translation": [0, 0, 0]}))
    with pytest.raises(InputError, match="bad.json.*rotation"):
        load_extrinsics(bad)
    bad.write_text(json.dumps({"rotation": np.eye(3).tolist()}))
    with pytest.raises(InputError, match="translation"):
        load_extrinsics(bad)
    with pytest.raises(InputError, match="not found"):
        load_extrinsics(tmp_path / "missing.json")
    assert override_from_values("", None, "") is None


def test_cli_rejects_a_bad_up_with_one_line(corpus, capsys):
    from repho_ros.cli.main import main

    rc = main(["eval", "--gt", corpus[0]["clean"], "--pred", corpus[0]["noisy"], "--up", "1,x,0", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--up" in err[0] and "three numbers" in err[0]


@pytest.mark.parametrize("command", ["eval", "refine"])
def test_cli_parses_the_override(command, tmp_path):
    from repho_ros.cli.main import build_parser
    from repho_ros.formats.world_override import override_from_args

    base = ["eval", "--gt", "g", "--pred", "p"] if command == "eval" else ["refine", "in", "--out", "o.npz"]
    args = build_parser().parse_args(base + ["--up", "0,-2,0", "--floor", "1.25"])
    over = override_from_args(args)
    assert np.allclose(over.up, [0, -1, 0]) and over.camera_height_m == 1.25
    up, floor = over.up_and_floor()
    assert np.allclose(up, [0, -1, 0]) and floor == -1.25  # the floor plane up . x = -1.25 in the camera
    assert override_from_args(build_parser().parse_args(base)) is None


def test_override_on_a_project_file_warns_and_is_ignored(tmp_path, box_sequence):
    from repho_ros.data.io_repho import save_sequence

    path = tmp_path / "s.npz"
    save_sequence(box_sequence, path)
    with pytest.warns(FormatWarning, match="ignored"):
        seq = load_any(path, world_override=WorldOverride(up=np.array([0.0, -1.0, 0.0])))
    assert np.allclose(seq.human.trans_m, box_sequence.human.trans_m)


# ------------------------------------------------------------------------------------------ warning
def test_disagreeing_cues_warn_once_naming_the_file(corpus):
    """Feet tilted 20 deg (toes down) against the body and the resting box: one warning line, the file named."""
    rec = next(r for r in corpus if r["kind"] == "foot_lift")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)
        seq = load_any(rec["clean"], world_from_source=np.eye(4))
    for ankle in (7, 8):
        local = axis_angle_to_matrix(seq.human.pose_aa[:, ankle]) @ axis_angle_to_matrix(np.array([0.35, 0.0, 0.0]))
        seq.human.pose_aa[:, ankle] = matrix_to_axis_angle(local)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = estimate_world_frame(seq, source="some/clip.pkl")
    lines = [str(w.message) for w in caught if issubclass(w.category, FormatWarning)]
    assert len(lines) == 1 and lines[0].startswith("some/clip.pkl [world_frame]") and "\n" not in lines[0]
    assert "cues disagree" in lines[0] and "body" in out.meta["world_frame"]["disagreeing"]
    assert out.meta["world_frame"]["confidence"] < 0.5


def test_confident_estimates_do_not_warn(corpus):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        seq = load_any(corpus[2]["noisy"])
    assert not [w for w in caught if "world_frame" in str(w.message)]
    assert seq.meta["world_frame"]["confidence"] > 0.5


def test_publisher_parameters_take_the_override(corpus):
    from repho_ros.nodes.configs import PublisherConfig
    from repho_ros.nodes.kinematics_publisher import load_source

    cfg = PublisherConfig()
    assert (cfg.up, cfg.floor_m, cfg.extrinsics) == ("", 0.0, "")  # defaults: estimate
    rec = corpus[0]
    cam, up, height = _truth(rec)
    names = ("up", "floor_m", "extrinsics")
    world = override_from_values(",".join(map(str, up)), height, "", "kinematics_publisher", names)
    seq = load_source(rec["noisy"], world=world)
    assert np.abs(_world_of(seq, _floor_points_camera(cam))[:, 2]).max() < 1e-9
    with pytest.raises(InputError, match=r"kinematics_publisher \[floor_m\]"):
        override_from_values("", -1.0, "", "kinematics_publisher", names)


def test_a_two_frame_clip_still_loads_but_warns(corpus):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FormatWarning)
        seq = load_any(corpus[0]["clean"], world_from_source=np.eye(4))
    with pytest.warns(FormatWarning, match=r"short\.pkl \[world_frame\].*confidence 0\.00"):
        out = estimate_world_frame(seq.slice(0, 2), source="short.pkl")
    assert out.meta["world_frame"]["confidence"] < 0.01
    assert np.degrees(np.arccos(out.world_from_source[2, :3] @ _truth(corpus[0])[1])) < 20
