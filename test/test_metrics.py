"""The paper's metrics on hand-made scenes with numbers checkable by hand (see test_metrics_scenes.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from repho_ros.data.rotations import axis_angle_to_matrix
from repho_ros.errors import InputError
from repho_ros.metrics import METRIC_KEYS, compute_frame_metrics, evaluate, totals_from_frames
from test.fixtures import standing_box_sequence
from test.test_metrics_scenes import FAST, head_box, palm_box, rigidly_moved

#: With a 0.1 mm contact threshold only the palm-face points lying on the box top are "in contact".
TOUCH = dataclasses.replace(FAST, contact_thresh_m=1e-4)


def test_keys_and_gt_vs_gt_is_perfect():
    gt = palm_box(6)
    res = evaluate(gt, gt, FAST)
    assert tuple(res) == METRIC_KEYS
    assert res["CD-H"] == pytest.approx(0, abs=1e-9) and res["CD-O"] == pytest.approx(0, abs=1e-9)
    assert res["ContRate-h"] == 1.0 and res["ObjFloat"] == 0.0 and res["Pen"] == 0.0
    assert res["ObjJerk"] == pytest.approx(0, abs=1e-6)
    assert res["SR-B"] == 1.0 and res["SR-F"] == 1.0
    # ContDist of GT against itself is the mean GT distance of its contact points: < 1 cm.
    assert 0.0 <= res["ContDist-h"] < 1.0
    assert evaluate(gt, gt, TOUCH)["ContDist-h"] == pytest.approx(0, abs=1e-9)


def test_box_2cm_below_the_hand_gives_contdist_2():
    gt, pred = palm_box(5), palm_box(5, drop_m=0.02)
    res = evaluate(gt, pred, TOUCH)
    assert res["ContDist-h"] == pytest.approx(2.0, abs=1e-6)
    assert res["ContDist-w"] == pytest.approx(2.0, abs=1e-6)  # only hand points touch in GT
    assert res["ContRate-h"] == 0.0  # the hand no longer touches
    assert res["ObjFloat"] == 1.0  # held in the air, now touching nothing
    # With the paper's 1 cm threshold the GT contact points lie 0..1 cm from the box: one more
    # centimetre at most.
    assert 2.0 < evaluate(gt, pred, FAST)["ContDist-h"] < 3.0


def test_box_pushed_1_5cm_into_palm_gives_pen_1_5():
    gt, pred = palm_box(4), palm_box(4, drop_m=-0.015)
    assert evaluate(gt, pred, FAST)["Pen"] == pytest.approx(1.5, abs=1e-6)


def test_head_sphere_pushed_1_5cm_into_box():
    gt = head_box(4, 0.0)
    pred = head_box(4, 0.015)
    pen = evaluate(gt, pred, dataclasses.replace(FAST, body_points=10000))["Pen"]
    # The deepest sampled head point lies a little off the pole: <= 1.5, within 1 mm.
    assert 1.4 < pen <= 1.5 + 1e-9


def test_pen_averages_only_penetrating_frames():
    depth = np.array([0.015, 0.015, 0.0, -0.01, 0.01, 0.01])  # negative: a 1 cm gap
    pred = palm_box(6, drop_m=-depth)  # drop < 0 pushes the box up into the palm
    res = evaluate(palm_box(6), pred, FAST)
    assert res["Pen"] == pytest.approx((1.5 + 1.5 + 1.0 + 1.0) / 4, abs=1e-6)


def test_rigid_transform_of_the_sequence_gives_zero_cd():
    gt = palm_box(12)
    rot = axis_angle_to_matrix(np.array([0.2, -0.4, 1.1]))
    pred = rigidly_moved(gt, rot, np.array([0.5, -1.0, 0.3]))
    res = evaluate(gt, pred, FAST)
    assert res["CD-H"] == pytest.approx(0, abs=1e-6) and res["CD-O"] == pytest.approx(0, abs=1e-6)
    # ... while the physical metrics see the moved scene as it is (contact kept).
    assert res["ContRate-h"] == 1.0


def test_cd_sees_a_relative_object_shift():
    gt = palm_box(10)
    pred = gt.copy()
    pred.obj.trans_m[:, 0] += 0.05
    res = evaluate(gt, pred, FAST)
    assert res["CD-O"] > 1.0 and res["CD-H"] > 0.1


def test_constant_acceleration_has_zero_jerk_and_cubic_known_jerk():
    gt = standing_box_sequence(15)
    t = gt.frame_times_s
    acc = gt.copy()
    acc.obj.trans_m[:, 2] += 0.5 * 3.0 * t**2
    assert evaluate(gt, acc, FAST)["ObjJerk"] == pytest.approx(0, abs=1e-6)
    cub = gt.copy()
    cub.obj.trans_m[:, 0] += 2.0 * t**3  # every vertex: jerk 12 m/s^3
    assert evaluate(gt, cub, FAST)["ObjJerk"] == pytest.approx(12.0, rel=1e-6)


def test_failed_rollout_masks_3d_metrics_and_sets_success_rates():
    gt = palm_box(100)
    pred = palm_box(100, drop_m=np.where(np.arange(100) < 60, 0.0, 0.05))
    pred.valid[60:] = False  # the rollout failed at 60 %: those frames are held/bad
    res = evaluate(gt, pred, FAST)
    assert res["SR-B"] == 0.0 and res["SR-F"] == pytest.approx(0.6)
    assert res["ContRate-h"] == 1.0 and res["ObjFloat"] == 0.0  # only successful frames count
    pred.valid[:] = True
    res = evaluate(gt, pred, FAST)
    assert res["ContRate-h"] == pytest.approx(0.6) and res["ObjFloat"] == pytest.approx(0.4)
    # Restricting to another method's successful frames (an intersection mask) gives the same.
    res = evaluate(gt, pred, FAST, frame_mask=np.arange(100) < 60)
    assert res["ContRate-h"] == 1.0 and res["SR-F"] == 1.0


def test_undefined_metrics_are_none():
    gt = standing_box_sequence(8)  # box on the floor, no hand contact
    res = evaluate(gt, gt, FAST)
    assert res["ContRate-h"] is None and res["ContDist-h"] is None and res["ObjFloat"] is None
    res = evaluate(gt, gt, FAST, frame_mask=np.zeros(8, bool))
    assert res["CD-H"] is None and res["Pen"] is None and res["ObjJerk"] is None


def test_pooling_is_frame_weighted():
    gt_a, gt_b = palm_box(4), palm_box(8)
    fa = compute_frame_metrics(gt_a, palm_box(4, 0.0), TOUCH)
    fb = compute_frame_metrics(gt_b, palm_box(8, 0.02), TOUCH)
    pooled = (totals_from_frames(fa, cfg=TOUCH) + totals_from_frames(fb, cfg=TOUCH)).result()
    assert pooled["ContDist-h"] == pytest.approx((4 * 0.0 + 8 * 2.0) / 12, abs=1e-6)
    assert pooled["ContRate-h"] == pytest.approx(4 / 12)
    assert pooled["SR-B"] == 1.0


def test_bad_input_raises_input_error():
    gt = palm_box(6)
    with pytest.raises(InputError, match="frames"):
        evaluate(gt, palm_box(5), FAST)
    with pytest.raises(InputError, match="frame_mask"):
        evaluate(gt, gt, FAST, frame_mask=np.ones(3, bool))
    open_mesh = gt.copy()
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    open_mesh.obj.mesh = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)
    with pytest.raises(InputError, match="watertight"):
        evaluate(gt, open_mesh, FAST)


def test_same_input_same_numbers():
    gt = palm_box(8)
    pred = gt.copy()
    pred.human.trans_m += np.random.default_rng(3).normal(size=pred.human.trans_m.shape) * 0.02
    assert evaluate(gt, pred, FAST) == evaluate(gt, pred, FAST)


def test_template_scale_is_honoured():
    # The same box as a half-size template at scale 2: identical numbers.
    gt, pred = palm_box(4), palm_box(4, drop_m=0.02)
    half = trimesh.Trimesh(pred.obj.mesh.vertices * 0.5, pred.obj.mesh.faces, process=False)
    scaled = pred.copy()
    scaled.obj.mesh, scaled.obj.scale = half, 2.0
    a, b = evaluate(gt, pred, TOUCH), evaluate(gt, scaled, TOUCH)
    for key in ("ContDist-h", "ContRate-h", "Pen", "ObjFloat", "ObjJerk"):
        assert a[key] == pytest.approx(b[key], abs=1e-6)
    assert b["ContDist-h"] == pytest.approx(2.0, abs=1e-6)


def test_different_template_still_evaluates():
    gt = palm_box(6)
    pred = gt.copy()
    pred.obj.mesh = trimesh.creation.box(extents=(0.07, 0.045, 0.10))  # 1 cm longer: body-only alignment
    res = evaluate(gt, pred, FAST)
    assert res["CD-H"] == pytest.approx(0, abs=1e-6)  # bodies identical, aligned on the body alone
    assert 0.1 < res["CD-O"] < 2.0
