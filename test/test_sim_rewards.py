"""Reward terms and termination rules on hand-computed inputs."""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.data.rotations import rot_z
from repho_ros.sim import rewards, termination
from repho_ros.sim.config import RewardConfig, TerminationConfig

CFG = RewardConfig()
E = np.exp


def test_body_reward_by_hand():
    pos = np.zeros((1, 2, 3))
    ref = pos.copy()
    ref[0, 0] = [0.1, 0, 0]  # one of two bodies 10 cm off: mean ||dp||^2 = 0.005
    rot = np.tile(np.eye(3), (1, 2, 1, 1))
    rot_ref = rot.copy()
    rot_ref[0, 1] = rot_z(np.array(0.4))  # one body turned 0.4 rad: mean angle 0.2
    z = np.zeros((1, 2, 3))
    r = rewards.body_reward(pos, ref, rot, rot_ref, z, z, z, z, CFG)
    assert r[0] == pytest.approx(E(-30 * 0.005) * E(-2.5 * 0.2))
    vel = RewardConfig(body_vel=2.0)
    v = z.copy()
    v[0, 1] = [0, 1.0, 0]  # mean ||dv||^2 = 0.5
    assert rewards.body_reward(pos, pos, rot, rot, v, z, z, z, vel)[0] == pytest.approx(E(-1.0))


def test_object_reward_by_hand():
    p, pr = np.zeros((1, 3)), np.array([[0.0, 0.2, 0.0]])  # 0.04 m^2
    r, rr = np.eye(3)[None], rot_z(np.array([0.5]))
    v, vr = np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]])
    got = rewards.object_reward(p, pr, r, rr, v, vr, v, v, CFG)[0]
    assert got == pytest.approx(E(-5 * 0.04 - 0.1 * 0.5 - 0.1 * 1.0))


def test_interaction_reward_by_hand():
    d_ref = np.array([[[0.05, 0, 0], [1.0, 0, 0]]])  # a near joint (5 cm) and a far one (1 m)
    d = d_ref.copy()
    d[0, 0, 0] = 0.15  # near joint 10 cm off, far joint exact
    # weights: sim 1/max(0.0225, .01)=44.4 and 1; ref 1/0.01=100 and 1; error only on joint 0 (0.01 m^2)
    w_sim = (1 / 0.0225) / (1 / 0.0225 + 1)
    w_ref = 100 / 101
    e = 0.5 * (w_sim + w_ref) * 0.01
    assert rewards.interaction_reward(d, d_ref, CFG)[0] == pytest.approx(E(-5 * e))
    assert rewards.interaction_reward(d_ref, d_ref, CFG)[0] == 1.0
    # precomputed reference weights (what the environment passes) give the same reward
    w = rewards.interaction_weights(d_ref, CFG.interaction_min_sq_m2)
    np.testing.assert_allclose(w, [[100 / 101, 1 / 101]])
    assert rewards.interaction_reward(d, d_ref, CFG, w)[0] == rewards.interaction_reward(d, d_ref, CFG)[0]


def test_contact_reward_by_hand():
    c_ref = np.array([[1.0, 0.0]])  # only the left hand should touch
    dist_ref = np.array([[0.01, 0.5]])
    assert rewards.contact_reward(np.array([[1.0, 0.0]]), c_ref, dist_ref, dist_ref, CFG)[0] == 1.0
    missed = rewards.contact_reward(np.array([[0.0, 1.0]]), c_ref, np.array([[0.11, 0.0]]), dist_ref, CFG)[0]
    assert missed == pytest.approx(0.5 * (1 + E(-5.0)) * E(-5 * 0.10))
    # the right hand has no reference contact: whatever it does costs nothing
    assert rewards.contact_reward(np.array([[1.0, 1.0]]), c_ref, dist_ref, np.array([[0.01, 0.0]]), CFG)[0] == 1.0


def test_energy_reward_by_hand():
    acc = np.array([[10.0, -10.0, 0.0, 0.0]])  # mean sq = 50
    a, al = np.array([[3.0, 4.0, 0.0]]), np.zeros((1, 3))  # ||a||^2 = 25
    got = rewards.energy_reward(acc, a, al, np.array([1000.0]), CFG)[0]
    assert got == pytest.approx(E(-2e-5 * 50 - 2e-5 * 25 - 1e-9 * 1e6))


def test_rotation_angle():
    r = rot_z(np.array([0.0, 1.0, np.pi]))
    np.testing.assert_allclose(rewards.rotation_angle(np.eye(3), r), [0.0, 1.0, np.pi], atol=1e-7)


TC = TerminationConfig()


def test_root_height_rule():
    np.testing.assert_array_equal(termination.root_too_low(np.array([0.29, 0.31]), TC), [True, False])


def test_body_error_rule():
    pos = np.zeros((2, 4, 3))
    ref = pos.copy()
    ref[0, :, 0] = 0.49
    ref[1, :2, 0] = 1.02  # mean over 4 bodies: 0.51
    np.testing.assert_array_equal(termination.body_error_too_large(pos, ref, TC), [False, True])


def test_object_error_rule():
    pts = np.zeros((2, 3, 3))
    ref = pts.copy()
    ref[0, :, 2] = 0.4
    ref[1, 0, 2] = 1.8  # mean 0.6
    np.testing.assert_array_equal(termination.object_error_too_large(pts, ref, TC), [False, True])


def test_interaction_rule():
    d_ref = np.tile([[0.02, 0, 0], [1.0, 0, 0]], (3, 1, 1)).astype(float)
    d = d_ref.copy()
    d[1, 0, 0] = 0.25  # near joint 23 cm off: weighted deviation ~0.228 > 2 * 0.1 floor
    d[2, 0, 0] = 0.15  # 13 cm off: ~0.129 < 0.2
    ratio = termination.interaction_ratio(d, d_ref, 0.01, 0.1)
    w0 = 100 / 101
    assert ratio[1] == pytest.approx(w0 * 0.23 / 0.1)
    # the reference side alone: weights 100/101, 1/101; weighted |d_ref| = (100 * 0.02 + 1) / 101 = 3/101 m
    w, den = termination.reference_terms(d_ref, 0.01)
    np.testing.assert_allclose(w[0], [100 / 101, 1 / 101])
    np.testing.assert_allclose(den, 3 / 101)
    np.testing.assert_array_equal(termination.interaction_ratio(d, d_ref, 0.01, 0.1, w, den), ratio)
    flags = termination.evaluate(
        TC,
        np.ones(3),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        d,
        d_ref,
        np.zeros(3),
    )
    np.testing.assert_array_equal(flags["interaction"], [False, True, False])
    flags = termination.evaluate(
        TC,
        np.ones(3),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        np.zeros((3, 1, 3)),
        d,
        d_ref,
        np.zeros(3),
        d_ref_terms=(w, den),
    )
    np.testing.assert_array_equal(flags["interaction"], [False, True, False])


def test_contact_loss_counter_and_rule():
    lost = np.zeros(2, np.int64)
    c_ref = np.array([[1.0, 0.0], [0.0, 0.0]])
    for _ in range(11):
        lost = termination.update_contact_loss(lost, np.zeros((2, 2)), c_ref)
    np.testing.assert_array_equal(lost, [11, 0])  # only world 0 misses a reference contact
    flags = termination.evaluate(
        TC,
        np.ones(2),
        np.zeros((2, 1, 3)),
        np.zeros((2, 1, 3)),
        np.zeros((2, 1, 3)),
        np.zeros((2, 1, 3)),
        np.ones((2, 1, 3)),
        np.ones((2, 1, 3)),
        lost,
    )
    np.testing.assert_array_equal(flags["contact_loss"], [True, False])
    lost = termination.update_contact_loss(lost, np.array([[1.0, 0.0], [0.0, 0.0]]), c_ref)
    np.testing.assert_array_equal(lost, [0, 0])  # contact back: the count restarts
    at_ten = termination.evaluate(
        TC,
        np.ones(1),
        np.zeros((1, 1, 3)),
        np.zeros((1, 1, 3)),
        np.zeros((1, 1, 3)),
        np.zeros((1, 1, 3)),
        np.ones((1, 1, 3)),
        np.ones((1, 1, 3)),
        np.array([10]),
    )
    assert not at_ten["contact_loss"][0]  # > 10 consecutive steps, not >= 10


def test_rules_can_be_switched_off():
    off = TerminationConfig(
        root_height=False, body_error=False, object_error=False, interaction=False, contact_loss=False
    )
    far = np.full((1, 2, 3), 5.0)
    flags = termination.evaluate(off, np.zeros(1), far, -far, far, -far, far, -far, np.array([99]))
    assert set(flags) == set(termination.STEP_RULES) and not any(f[0] for f in flags.values())
    on = termination.evaluate(TC, np.zeros(1), far, -far, far, -far, far, 0.01 * far, np.array([99]))
    assert all(f[0] for f in on.values())
