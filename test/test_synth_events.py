"""Reconstruction failure events of the noise model: each changes only the frames it records, by its size;
the ground truth is untouched; the same seed gives the same events; off by default."""

from dataclasses import asdict, replace
from functools import cache

import numpy as np
import pytest
import trimesh

from repho_ros.cli.synth import load_noise_config
from repho_ros.data.rotations import rotation_angle_between
from repho_ros.data.sequence import ObjectMotion
from repho_ros.errors import InputError
from repho_ros.synth import NoiseConfig, apply_noise, generate
from repho_ros.synth import events as events_mod
from repho_ros.synth.camera import camera_centre
from repho_ros.synth.contacts import hand_object_distance, object_lowest_z, object_sdf
from repho_ros.synth.events import event_starts, flip_axes, runs_of
from repho_ros.synth.noise import HARD_EVENTS
from repho_ros.synth.objects import make_object


@cache
def gt():
    """lift_box seed 1: a boxmedium (three 180 deg symmetries), 188 frames, touched in 93, held up in 77."""
    return generate("lift_box", 1)


def only(**kwargs) -> NoiseConfig:
    return replace(NoiseConfig.zero(), **kwargs)


def event_frames(seq) -> np.ndarray:
    """(T,) bool: frames inside any recorded event."""
    mask = np.zeros(seq.num_frames, bool)
    for e in seq.meta["events"]:
        mask[e["start"] : e["stop"]] = True
    return mask


def lone(events: list[dict]) -> list[dict]:
    """Events that overlap no other."""
    return [
        e for e in events if not any(o is not e and o["start"] < e["stop"] and e["start"] < o["stop"] for o in events)
    ]


def test_events_are_off_by_default_and_the_hard_profile_adds_them_to_the_same_noise():
    """Same seed: the hard profile's copy is the default copy (same jitter, occlusions, arm miss, dropped
    frames) at every valid frame outside its events, and it drops the same frames there."""
    assert all(getattr(NoiseConfig(), k) == 0 for k in HARD_EVENTS)
    base, hard = apply_noise(gt(), None, 7), apply_noise(gt(), NoiseConfig.hard(), 7)
    assert base.meta["events"] == [] and {e["kind"] for e in hard.meta["events"]} == {
        "flip",
        "held_drift",
        "depth_jump",
        "missing",
    }  # this seed: one of each kind at least
    outside = ~event_frames(hard)
    assert np.array_equal(base.valid[outside], hard.valid[outside])
    outside &= base.valid  # a dropped frame holds the frame before it, which an event may have changed
    assert outside.sum() >= 40
    for a, b in ((base.human.pose_aa, hard.human.pose_aa), (base.human.trans_m, hard.human.trans_m)):
        assert np.array_equal(a[outside], b[outside])
    assert np.array_equal(base.obj.rot[outside], hard.obj.rot[outside])
    assert np.array_equal(base.obj.trans_m[outside], hard.obj.trans_m[outside])


def test_same_seed_same_events_other_seed_other_events_and_the_ground_truth_is_untouched():
    before = {k: np.array(v, copy=True) for k, v in (("pose", gt().human.pose_aa), ("rot", gt().obj.rot))}
    a, b, c = (apply_noise(gt(), NoiseConfig.hard(), s) for s in (5, 5, 6))
    assert a.meta["events"] == b.meta["events"] and np.array_equal(a.obj.rot, b.obj.rot)
    assert np.array_equal(a.human.trans_m, b.human.trans_m) and np.array_equal(a.valid, b.valid)
    assert a.meta["events"] != c.meta["events"]
    assert np.array_equal(gt().human.pose_aa, before["pose"]) and np.array_equal(gt().obj.rot, before["rot"])
    assert gt().valid.all() and "events" not in gt().meta


def test_a_symmetric_object_flips_by_180_deg_in_place_while_a_hand_touches_it():
    """Flips of 0.5 s (15 frames) on the boxmedium: inside each lone flip the orientation is off by exactly
    pi and the box's surface is where it was (every vertex on the GT box's surface); it starts in a frame a
    hand touches; nothing else changes."""
    noisy = apply_noise(gt(), only(flip_rate_hz=2.0, flip_duration_s=(0.5, 0.5)), 1)
    evs = noisy.meta["events"]
    touch = (hand_object_distance(gt()) < 0.01).any(axis=1)
    assert evs and all(e["kind"] == "flip" and e["symmetric"] and touch[e["start"]] for e in evs)
    checked = 0
    for e in lone(evs):
        f = np.arange(e["start"], e["stop"])
        assert len(f) == 15 or e["stop"] == gt().num_frames
        assert rotation_angle_between(noisy.obj.rot[f], gt().obj.rot[f]) == pytest.approx(np.pi, abs=1e-6)
        assert np.abs(object_sdf(gt().obj, noisy.obj.vertices(f), f)).max() < 1e-6
        checked += 1
    assert checked >= 1
    outside = ~event_frames(noisy)
    assert np.array_equal(noisy.obj.rot[outside], gt().obj.rot[outside])
    assert np.array_equal(noisy.obj.trans_m, gt().obj.trans_m) and np.array_equal(
        noisy.human.pose_aa, gt().human.pose_aa
    )


def test_an_object_without_a_symmetry_jumps_by_the_set_turn_and_shift(monkeypatch):
    monkeypatch.setattr(events_mod, "flip_axes", lambda obj, tol: [])
    cfg = only(flip_rate_hz=2.0, flip_duration_s=(0.5, 0.5), flip_jump_rad=0.8, flip_jump_m=0.05)
    noisy = apply_noise(gt(), cfg, 1)
    evs = lone(noisy.meta["events"])
    assert evs and not any(e["symmetric"] for e in evs)
    for e in evs:
        f = slice(e["start"], e["stop"])
        assert rotation_angle_between(noisy.obj.rot[f], gt().obj.rot[f]) == pytest.approx(0.8, abs=1e-6)
        assert np.linalg.norm(noisy.obj.trans_m[f] - gt().obj.trans_m[f], axis=1) == pytest.approx(0.05)


def test_flip_axes_find_the_180_deg_symmetries():
    """A box of three different extents has three (its axes); the toolbox one (vertical, its handle on top);
    the chair none; two boxes side by side in an L none."""
    box = trimesh.creation.box(extents=(0.4, 0.3, 0.2))
    foot = trimesh.creation.box(extents=(0.1, 0.3, 0.1))
    foot.apply_translation((-0.15, 0.2, 0.0))
    ell = trimesh.util.concatenate([trimesh.creation.box(extents=(0.4, 0.1, 0.1)), foot])
    ell.apply_translation(-ell.vertices.mean(axis=0))

    def obj(mesh, name="custom"):
        return ObjectMotion(name, mesh, np.eye(3)[None], np.zeros((1, 3)))

    assert len(flip_axes(obj(box), 0.02)) == 3 and flip_axes(obj(ell), 0.02) == []
    assert [np.abs(a).round(6).tolist() for a in flip_axes(obj(make_object("toolbox"), "toolbox"), 0.02)] == [[0, 0, 1]]
    assert flip_axes(obj(make_object("chair"), "chair"), 0.02) == []


def test_a_held_object_drifts_the_set_distance_along_its_camera_ray_away_from_the_person():
    """Drifts of 15 cm for 1 s (30 frames, 0.2 s = 6 frames of easing at each end): the object alone moves,
    along the camera ray through the GT object at the start, away from the person, 15 cm between the ramps;
    every drift lies inside a GT hold (touched and off the floor)."""
    cfg = only(
        held_drift_rate_hz=0.6, held_drift_m=(0.15, 0.15), held_drift_duration_s=(1.0, 1.0), held_drift_ramp_s=0.2
    )
    noisy = apply_noise(gt(), cfg, 0)
    evs = noisy.meta["events"]
    held = (hand_object_distance(gt()) < 0.01).any(axis=1) & (object_lowest_z(gt()) > 0.01)
    cam = np.asarray(gt().meta["camera_from_world"])
    assert evs and all(e["kind"] == "held_drift" and held[e["start"] : e["stop"]].all() for e in evs)
    checked = 0
    for e in lone(evs):
        a, b = e["start"], e["stop"]
        off = noisy.obj.trans_m[a:b] - gt().obj.trans_m[a:b]
        ray = gt().obj.trans_m[a] - camera_centre(cam)
        assert np.allclose(np.cross(off, ray), 0.0, atol=1e-12)  # along the ray
        assert (off[:, :2] @ (gt().obj.trans_m[a, :2] - gt().human.trans_m[a, :2]) > 0).all()  # away from the person
        if b - a == 30:
            assert np.linalg.norm(off[6:24], axis=1) == pytest.approx(0.15)
            assert 0 < np.linalg.norm(off[0]) < 0.15 and 0 < np.linalg.norm(off[-1]) < 0.15
            checked += 1
    assert checked >= 1
    outside = ~event_frames(noisy)
    assert np.array_equal(noisy.obj.trans_m[outside], gt().obj.trans_m[outside])
    assert np.array_equal(noisy.obj.rot, gt().obj.rot) and np.array_equal(noisy.human.trans_m, gt().human.trans_m)


def test_a_person_depth_jump_moves_the_person_alone_along_the_camera_ray():
    """Jumps of 20 cm for 1 s: the root moves by exactly 0.2 m along its camera ray in every frame of a lone
    jump (towards or away from the camera), the pose and the object stay, the other frames are the GT."""
    cfg = only(depth_jump_rate_hz=1.0, depth_jump_m=(0.2, 0.2), depth_jump_duration_s=(1.0, 1.0))
    noisy = apply_noise(gt(), cfg, 4)
    evs = noisy.meta["events"]
    cam = np.asarray(gt().meta["camera_from_world"])
    assert evs and all(e["kind"] == "depth_jump" and abs(e["distance_m"]) == 0.2 for e in evs)
    for e in lone(evs):
        f = slice(e["start"], e["stop"])
        off = noisy.human.trans_m[f] - gt().human.trans_m[f]
        ray = gt().human.trans_m[f] - camera_centre(cam)
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        assert np.allclose(off, e["distance_m"] * ray, atol=1e-12)
    outside = ~event_frames(noisy)
    assert np.array_equal(noisy.human.trans_m[outside], gt().human.trans_m[outside])
    assert np.array_equal(noisy.human.pose_aa, gt().human.pose_aa) and np.array_equal(
        noisy.obj.trans_m, gt().obj.trans_m
    )


def test_missing_frames_are_invalid_and_hold_the_last_valid_frame():
    noisy = apply_noise(gt(), only(missing_rate_hz=1.0, missing_duration_s=(0.5, 0.5)), 7)
    evs = noisy.meta["events"]
    assert evs and all(e["kind"] == "missing" for e in evs)
    missing = event_frames(noisy)
    assert np.array_equal(~noisy.valid, missing)
    assert all(e["stop"] - e["start"] == 15 or e["stop"] == gt().num_frames for e in evs)  # 0.5 s at 30 fps
    assert np.array_equal(noisy.human.pose_aa[noisy.valid], gt().human.pose_aa[noisy.valid])
    for a, b in runs_of(missing):
        src = a - 1 if a > 0 else b  # the frame before (the first valid one for a run at the start)
        assert np.array_equal(noisy.obj.trans_m[a:b], np.repeat(gt().obj.trans_m[src][None], b - a, 0))


def test_event_counts_follow_the_rate_over_the_eligible_frames():
    """1.5 events per second over 60 eligible frames at 30 fps: 3 per clip on average (Poisson; 2000 draws,
    standard error 0.04), every start in an eligible frame; a rate of 0 draws nothing."""
    eligible = np.zeros(300, bool)
    eligible[100:160] = True
    rng = np.random.default_rng(0)
    starts = [event_starts(rng, eligible, 1.5, 30.0) for _ in range(2000)]
    assert np.mean([len(s) for s in starts]) == pytest.approx(3.0, abs=0.15)
    assert all(eligible[s].all() for s in starts)
    rng = np.random.default_rng(1)
    assert len(event_starts(rng, eligible, 0.0, 30.0)) == 0 and rng.random() == np.random.default_rng(1).random()


def test_the_hard_profile_loads_by_name_and_a_file_overrides_its_fields(tmp_path):
    assert asdict(load_noise_config(None, "hard")) == asdict(NoiseConfig.hard())
    path = tmp_path / "n.yaml"
    path.write_text("missing_rate_hz: 0.0\n")
    cfg = load_noise_config(str(path), "hard")
    assert cfg.missing_rate_hz == 0.0 and cfg.flip_rate_hz == HARD_EVENTS["flip_rate_hz"]
    with pytest.raises(InputError, match="profile"):
        load_noise_config(None, "harder")
    with pytest.raises(InputError, match="held_drift_m"):
        apply_noise(gt(), only(held_drift_m=(0.2, 0.1)), 0)
    with pytest.raises(InputError, match="flip_rate_hz"):
        apply_noise(gt(), only(flip_rate_hz=-1.0), 0)
