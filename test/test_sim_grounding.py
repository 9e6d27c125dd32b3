"""Feet on the floor at the clip's ends, where the forward and backward policies start."""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.sim import Reference, SimConfig, build_model_for
from repho_ros.sim.grounding import end_shift_weights, lowest_foot_z
from test.fixtures import standing_box_sequence

T = 40  # frames at 30 fps; the 0.5 s blend is 15 frames


@pytest.fixture(scope="module")
def hoi():
    return build_model_for(standing_box_sequence(T), SimConfig(preset="body"))


def _raised(dz_m: float):
    seq = standing_box_sequence(T)
    seq.human.trans_m[:, 2] += dz_m
    return seq


def test_end_shift_weights_by_hand():
    assert end_shift_weights(6, 1, 2, towards_start=True).tolist() == [1.0, 1.0, 0.5, 0.0, 0.0, 0.0]
    assert end_shift_weights(6, 4, 2, towards_start=False).tolist() == [0.0, 0.0, 0.0, 0.5, 1.0, 1.0]


def test_the_fixture_stands_on_the_floor(hoi):
    ref = Reference.from_sequence(standing_box_sequence(T), hoi)
    assert abs(lowest_foot_z(hoi, ref.qpos[0])) < 0.01


@pytest.mark.parametrize("dz_m", [0.04, -0.035])
def test_feet_off_or_in_the_floor_are_put_on_it_at_both_ends(hoi, dz_m):
    base = Reference.from_sequence(standing_box_sequence(T), hoi)
    ref = Reference.from_sequence(_raised(dz_m), hoi)
    for end in (0, T - 1):
        assert abs(lowest_foot_z(hoi, ref.qpos[end])) < 1e-9
    # the whole shift at the ends, none 15+ frames into the clip, half-way at 7.5 frames
    lifted = ref.qpos[:, 2] - base.qpos[:, 2]
    low0 = lowest_foot_z(hoi, base.qpos[0]) + dz_m
    np.testing.assert_allclose(lifted[[0, 20, T - 1]], [dz_m - low0, dz_m, dz_m - low0], atol=1e-9)
    assert lifted[7] == pytest.approx(dz_m - low0 * (1 - 7 / 15), abs=1e-9)
    np.testing.assert_allclose(ref.obj_pos, base.obj_pos, atol=1e-12)  # the resting box stays


@pytest.mark.parametrize("dz_m", [0.005, 0.12])
def test_ends_near_enough_or_too_far_are_left_alone(hoi, dz_m):
    base = Reference.from_sequence(standing_box_sequence(T), hoi)
    ref = Reference.from_sequence(_raised(dz_m), hoi)
    np.testing.assert_allclose(ref.qpos[:, 2] - base.qpos[:, 2], dz_m, atol=1e-12)


def test_grounding_can_be_switched_off():
    seq = _raised(0.04)
    hoi = build_model_for(seq, SimConfig(preset="body", ground_ends_window_m=0.0))
    ref = Reference.from_sequence(seq, hoi)
    assert lowest_foot_z(hoi, ref.qpos[0]) == pytest.approx(lowest_foot_z(hoi, ref.qpos[20]), abs=1e-9)
