"""Ground-truth generator: the physical invariants of every kind, determinism, meta and errors.

Each invariant is measured here from the posed body surface points and the object's signed distance
(cross-checked once against trimesh's mesh query), not taken from the generator's own report.
"""

from functools import cache

import numpy as np
import pytest
import trimesh

from repho_ros.body.skeleton import Skeleton
from repho_ros.errors import InputError
from repho_ros.synth import KINDS as ALL_KINDS
from repho_ros.synth import SynthConfig, generate, gt_hand_contact
from repho_ros.synth.contacts import body_points, default_surface, object_sdf

SEEDS = (1, 2)
#: The first five kinds, checked here in depth; the whole library is checked in test_synth_kinds.py.
KINDS = ("lift_box", "carry_box", "push_box", "sit_stool", "turn_ball")
FEET = ((7, 10), (8, 11))


@cache
def seq_of(kind: str, seed: int):
    return generate(kind, seed)


def _mask(segments, n):
    m = np.zeros(n, bool)
    for a, b in segments:
        m[a:b] = True
    return m


def test_kind_names():
    assert ALL_KINDS[:5] == KINDS  # their index seeds their draws: new kinds only go after them


@pytest.mark.parametrize("kind", KINDS)
def test_length_rate_and_meta(kind):
    for seed in SEEDS:
        seq = seq_of(kind, seed)
        assert seq.fps == 30.0 and 3.0 <= seq.num_frames / seq.fps <= 10.0 + 1e-9
        assert seq.valid.all() and np.allclose(np.diff(seq.frame_times_s), 1 / 30)
        assert seq.meta["kind"] == kind and seq.meta["seed"] == seed
        cam = np.asarray(seq.meta["camera_from_world"])
        assert cam.shape == (4, 4) and np.allclose(cam[:3, :3] @ cam[:3, :3].T, np.eye(3))
        assert (
            seq.meta["max_reach_error_m"] < 1e-3
        )  # the IK reached every wrist and ankle target (the generator's limit)


@pytest.mark.parametrize("kind", KINDS)
def test_hands_touch_while_holding_and_nothing_sinks_in(kind):
    surf = default_surface()
    left = np.isin(surf.joint, (20,) + tuple(range(22, 37)))
    right = np.isin(surf.joint, (21,) + tuple(range(37, 52)))
    for seed in SEEDS:
        seq = seq_of(kind, seed)
        frames = np.arange(0, seq.num_frames, 2)
        sdf = object_sdf(seq.obj, body_points(seq, frames, surf), frames)
        assert -sdf.min() < 0.01, "body sinks into the object by 1 cm or more"
        hold = _mask(seq.meta["hold_segments"], seq.num_frames)[frames]
        if kind == "sit_stool":
            assert not hold.any()
            seated = sdf.min(axis=1) < 0.01  # the body rests on the seat at some point
            assert seated.any()
        else:
            assert hold.sum() > 30
            for hand in (left, right):
                assert sdf[hold][:, hand].min(axis=1).max() < 0.01, "a hand leaves the object while holding"


@pytest.mark.parametrize("kind", KINDS)
def test_object_rests_on_the_floor_when_not_held(kind):
    for seed in SEEDS:
        seq = seq_of(kind, seed)
        lowest = seq.obj.vertices()[..., 2].min(axis=1)
        free = ~_mask(seq.meta["hold_segments"], seq.num_frames)
        support = _mask(seq.meta["support_segments"], seq.num_frames)
        assert (
            np.array_equal(support | _mask(seq.meta["hold_segments"], seq.num_frames), np.ones(seq.num_frames, bool))
            or kind == "push_box"
        )
        for m in (free, support):
            if m.any():
                assert np.abs(lowest[m]).max() < 0.005  # touching the floor, at most 5 mm into it
        if kind == "turn_ball":
            assert lowest.min() > 0.5  # held in front of the chest throughout


@pytest.mark.parametrize("kind", KINDS)
def test_feet_on_the_floor_and_planted_feet_do_not_slide(kind):
    surf = default_surface()
    for seed in SEEDS:
        seq = seq_of(kind, seed)
        pts = body_points(seq, None, surf)
        assert pts[..., 2].min() > -0.005  # no body part through the floor
        soles = []
        for foot in FEET:
            p = pts[:, np.isin(surf.joint, foot)]
            z = p[..., 2].min(axis=1)
            soles.append(z)
            planted = z < 0.002
            edges = np.nonzero(np.diff(np.concatenate([[0], planted.astype(int), [0]])))[0]
            for a, b in zip(edges[::2], edges[1::2]):
                centre = p[a:b, :, :2].mean(axis=1)
                assert np.linalg.norm(centre - centre[0], axis=1).max() < 0.02
        soles = np.stack(soles, 1)
        assert np.abs(soles[0]).max() < 0.002  # standing at the start: soles at z = 0
        assert np.all(soles.min(axis=1) < 0.002)  # always at least one foot on the floor


@pytest.mark.parametrize("kind", KINDS)
def test_upright_at_the_start_and_smooth(kind):
    skel = Skeleton.mean_shape()
    seq = seq_of(kind, SEEDS[0])
    pos, rot = skel.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    up = rot[0, 0] @ np.array([0.0, 1.0, 0.0])  # the canonical up axis of the pelvis
    tilt = np.degrees(np.arccos(np.clip(up[2], -1, 1)))
    assert tilt < (1.5 if kind == "turn_ball" else 1e-4)  # standing still: heading x CANONICAL_TO_ZUP
    speed = np.linalg.norm(np.diff(pos[:, :22], axis=0), axis=-1) * seq.fps
    assert speed.max() < 5.0  # m/s: no jumps (a 17 cm jump in one frame would be 5 m/s)
    obj_speed = np.linalg.norm(np.diff(seq.obj.trans_m, axis=0), axis=-1) * seq.fps
    assert obj_speed.max() < 3.0


def test_penetration_cross_checked_against_the_mesh():
    seq = seq_of("sit_stool", SEEDS[0])
    frames = np.arange(0, seq.num_frames, 15)
    pts = body_points(seq, frames)
    ours = object_sdf(seq.obj, pts, frames)
    for k, f in enumerate(frames):
        local = (pts[k] - seq.obj.trans_m[f]) @ seq.obj.rot[f] / seq.obj.scale
        near = np.abs(ours[k]) < 0.05
        if near.any():
            mesh = -seq.obj.scale * trimesh.proximity.signed_distance(seq.obj.mesh, local[near])
            assert np.abs(mesh - ours[k][near]).max() < 2e-3


def test_hand_contact_labels():
    seq = seq_of("lift_box", SEEDS[0])
    contact = gt_hand_contact(seq)
    assert contact.shape == (seq.num_frames, 2) and contact.dtype == bool
    hold = _mask(seq.meta["hold_segments"], seq.num_frames)
    assert contact[hold].all()
    assert not contact[0].any() and not contact[-1].any()  # standing with the box on the floor


def test_same_seed_same_sequence_and_seeds_differ():
    a, b = generate("carry_box", 5), generate("carry_box", 5)
    assert np.array_equal(a.human.pose_aa, b.human.pose_aa) and np.array_equal(a.obj.trans_m, b.obj.trans_m)
    assert a.meta == b.meta
    c = generate("carry_box", 6)
    assert c.num_frames != a.num_frames or not np.allclose(c.human.trans_m, a.human.trans_m)


def test_config_picks_the_object_and_rejects_bad_choices():
    seq = generate("turn_ball", 0, SynthConfig(object="yogaball"))
    assert seq.obj.name == "yogaball" and seq.obj.mesh.extents[0] == pytest.approx(0.64)
    with pytest.raises(InputError, match="turn_ball uses objects"):
        generate("turn_ball", 0, SynthConfig(object="stool"))
    with pytest.raises(InputError, match="unknown kind 'juggle'"):
        generate("juggle", 0)


def test_side_grasp_height_ignores_the_suitcase_handle():
    """The side grasp sits below the top of the side face, not below the bounding box (handle) top."""
    from repho_ros.synth.handling import side_top_z
    from repho_ros.synth.scene import ObjectShape

    box = ObjectShape("boxsmall", 1.0)
    hx, hy, hz = box.half_m
    assert abs(side_top_z(box, hx, 0.15 * hy) - hz) <= 0.005  # a plain box: its top face
    case = ObjectShape("suitcase", 1.0)
    hx, hy, hz = case.half_m
    top = side_top_z(case, hx, 0.15 * hy)
    assert hz - top > 0.1  # the handle (0.14 m tall) raises the bounding box, not the side face
    assert abs(case.sdf(np.array([hx - 0.01, 0.15 * hy, top - 0.01]))) < 0.02  # just inside the side face's top
