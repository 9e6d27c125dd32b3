"""Building blocks of the metric suite: SDF, alignment, Chamfer, success rates, jerk."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.errors import InputError
from repho_ros.metrics import MetricsConfig, longest_run, object_jerk, success_rates
from repho_ros.metrics.alignment import PointStats, similarity_from_stats, umeyama, window_bounds
from repho_ros.metrics.chamfer import chamfer_cm, posed_chamfer_cm
from repho_ros.metrics.geometry import body_points
from repho_ros.metrics.sdf import ObjectSDF
from test.fixtures import standing_box_sequence

CFG = MetricsConfig()


def box_sdf_exact(p: np.ndarray, half: float) -> np.ndarray:
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


@pytest.fixture(scope="module")
def box_field() -> ObjectSDF:
    return ObjectSDF(trimesh.creation.box(extents=(0.3, 0.3, 0.3)), CFG, "box")


def test_box_sdf_matches_closed_form(box_field, rng):
    p = rng.uniform(-0.4, 0.4, (20000, 3))
    truth = box_sdf_exact(p, 0.15)
    assert np.abs(box_field.exact(p) - truth).max() < 1e-4
    d = box_field.signed_distance(p, limit=0.01)
    near = truth < 0.01
    assert np.abs(d[near] - truth[near]).max() < 1e-4
    assert np.all(d[~near] >= 0.01)  # beyond the limit only a lower bound is promised


def test_sphere_point_pushed_into_box_is_minus_depth(box_field):
    # The pole of a sphere pushed 1.5 cm through the box's +z face, and a point 2 cm above it.
    d = box_field.signed_distance(np.array([[0.0, 0.0, 0.15 - 0.015], [0.02, -0.03, 0.17]]))
    assert d == pytest.approx([-0.015, 0.02], abs=1e-9)


def test_sdf_inverted_mesh_same_sign_and_open_mesh_rejected():
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    flipped = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    p = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3]])
    assert ObjectSDF(flipped, CFG).signed_distance(p) == pytest.approx([-0.1, 0.2], abs=1e-9)
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    with pytest.raises(InputError, match="watertight"):
        ObjectSDF(open_box, CFG, "my_box.obj")


def test_icosphere_sdf_matches_trimesh(rng):
    sphere = trimesh.creation.icosphere(3, radius=0.2)
    p = rng.normal(size=(300, 3)) * 0.2
    ours = ObjectSDF(sphere, CFG).signed_distance(p)
    ref = -trimesh.proximity.signed_distance(sphere, p)  # trimesh: positive inside
    assert np.abs(ours - ref).max() < 1e-6


def test_umeyama_recovers_similarity(rng):
    x = rng.normal(size=(50, 3))
    r = axis_angle_to_matrix(np.array([0.3, -0.5, 0.9]))
    s, rot, t = umeyama(x, 1.7 * x @ r.T + np.array([1.0, 2.0, -3.0]))
    assert s == pytest.approx(1.7)
    assert np.allclose(rot, r) and np.allclose(t, [1.0, 2.0, -3.0])


def test_window_bounds_stop_at_runs():
    start, stop = window_bounds(np.array([1, 1, 1, 0, 1, 1], bool), 2)
    assert start.tolist() == [0, 1, 2, 3, 4, 5]
    assert stop.tolist() == [2, 3, 3, 3, 6, 6]


def test_window_fit_uses_window_frames_only(rng):
    # Frame 0 and 1 moved by +1 m in x, frame 2 by +5 m: a 2-frame window at 0 sees only +1.
    x = rng.normal(size=(3, 20, 3))
    y = x + np.array([[[1.0, 0, 0]], [[1.0, 0, 0]], [[5.0, 0, 0]]])
    start, stop = window_bounds(np.ones(3, bool), 2)
    s, r, t = similarity_from_stats(PointStats.of(x, y).window_sums(start, stop))
    assert np.allclose(t[0], [1.0, 0, 0]) and s[0] == pytest.approx(1.0)
    assert np.allclose(t[2], [5.0, 0, 0])


def test_chamfer_by_hand():
    a = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    b = np.array([[0.0, 0, 0.02]])
    # a->b: (0.02 + sqrt(1 + 0.0004)) / 2, b->a: 0.02
    expected = 100 * ((0.02 + np.sqrt(1.0004)) / 2 + 0.02)
    assert chamfer_cm(a, b) == pytest.approx(expected)
    tree = cKDTree(a)
    same = (1.0, np.eye(3), np.zeros(3))
    shifted = (2.0, np.eye(3), np.array([0.0, 0, 0.02]))  # b = 2a + 2 cm in z
    direct = chamfer_cm(a, 2.0 * a + [0, 0, 0.02])
    assert posed_chamfer_cm(a, tree, same, a, tree, shifted) == pytest.approx(direct)


def test_grouped_posing_matches_foundation_surface():
    seq = standing_box_sequence(3)
    bp = body_points(MetricsConfig(body_points=500))
    ours = bp.pose(seq, slice(0, 3))
    from repho_ros.body.geometry import sample_body_surface

    surf = sample_body_surface(bp.skel, 500, 0)
    pos, rot = bp.skel.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    ref, _ = surf.world(pos, rot)
    order = np.argsort(surf.joint, kind="stable")
    assert np.allclose(ours, ref[:, order])
    assert bp.is_hand.sum() == surf.is_hand.sum()


def test_success_rates_by_hand():
    fail_at_60 = np.arange(100) < 60
    assert success_rates(fail_at_60, 30.0) == {"SR-B": 0.0, "SR-F": 0.6}
    assert success_rates(np.ones(100, bool), 30.0) == {"SR-B": 1.0, "SR-F": 1.0}
    short = np.zeros(100, bool)
    short[10:55] = True  # 45 frames = 1.5 s: ignored
    assert success_rates(short, 30.0)["SR-F"] == 0.0
    short[60:120] = True  # plus a 40-frame run (1.33 s): still ignored
    assert success_rates(short, 30.0)["SR-F"] == 0.0
    two_s = np.zeros(100, bool)
    two_s[20:80] = True  # exactly 2 s counts
    assert success_rates(two_s, 30.0)["SR-F"] == pytest.approx(0.6)
    assert success_rates(np.ones(30, bool), 30.0) == {"SR-B": 1.0, "SR-F": 1.0}  # whole 1 s sequence
    assert longest_run(np.array([0, 1, 1, 0, 1, 1, 1], bool)) == (4, 3)
    with pytest.raises(InputError):
        success_rates(np.ones((2, 2), bool), 30.0)


def test_jerk_constant_acceleration_zero_and_cubic_known():
    fps = 30.0
    t = np.arange(12) / fps
    rot = np.tile(np.eye(3), (12, 1, 1))
    verts = np.array([[0.1, 0, 0], [0, 0.2, 0], [0, 0, -0.1]])
    accel = np.stack([0.5 * 9.81 * t**2, 2.0 * t, np.zeros_like(t)], axis=1)
    assert np.abs(object_jerk(rot, accel, 1.0, verts, fps)).max() < 1e-6
    cubic = np.stack([np.zeros_like(t), 4.0 * t**3, np.zeros_like(t)], axis=1)  # jerk = 6 * 4 = 24 m/s^3
    assert object_jerk(rot, cubic, 1.0, verts, fps) == pytest.approx(np.full(9, 24.0))
