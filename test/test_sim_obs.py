"""Observations: heading-frame invariance, layout and hand-checkable entries."""

from __future__ import annotations

import numpy as np
import pytest

from repho_ros.data.rotations import axis_angle_to_matrix, rot_z
from repho_ros.sim.observations import ObsState, encode_d, goal_size, heading_inverse, observation, physical_size

J = 5


def _state(rng, n=3, with_vel=True):
    rot = axis_angle_to_matrix(rng.normal(size=(n, J, 3)))
    args = [
        rng.normal(size=(n, J, 3)),
        rot,
        rng.normal(size=(n, 3)),
        axis_angle_to_matrix(rng.normal(size=(n, 3))),
        encode_d(rng.normal(size=(n, J, 3)), 5.0),
        rng.integers(0, 2, (n, 2)).astype(float),
    ]
    if with_vel:
        args += [
            rng.normal(size=(n, J, 3)),
            rng.normal(size=(n, J, 3)),
            rng.normal(size=(n, 3)),
            rng.normal(size=(n, 3)),
        ]
    return ObsState(*args)


def _moved(s: ObsState, yaw: float, shift_xy) -> ObsState:
    r = rot_z(np.array(yaw))
    t = np.array([shift_xy[0], shift_xy[1], 0.0])

    def vec(v):
        return None if v is None else v @ r.T

    return ObsState(
        s.body_pos @ r.T + t,
        r @ s.body_rot,
        s.obj_pos @ r.T + t,
        r @ s.obj_rot,
        vec(s.d_enc),
        s.c,
        vec(s.body_linvel),
        vec(s.body_angvel),
        vec(s.obj_linvel),
        vec(s.obj_angvel),
    )


def test_observation_is_invariant_to_heading_and_horizontal_position():
    rng = np.random.default_rng(0)
    sim, goals = _state(rng), [_state(rng, with_vel=False), _state(rng, with_vel=False)]
    a = observation(sim, goals)
    b = observation(_moved(sim, 1.3, (4.0, -2.0)), [_moved(g, 1.3, (4.0, -2.0)) for g in goals])
    assert a.shape == (3, physical_size(J) + 2 * goal_size(J))
    np.testing.assert_allclose(a, b, atol=1e-10)

    # lifting the whole scene by 0.5 m changes only the root height (all else is relative to the root)
    def lift(s):
        return ObsState(
            s.body_pos + [0, 0, 0.5],
            s.body_rot,
            s.obj_pos + [0, 0, 0.5],
            s.obj_rot,
            s.d_enc,
            s.c,
            s.body_linvel,
            s.body_angvel,
            s.obj_linvel,
            s.obj_angvel,
        )

    up = observation(lift(sim), [lift(g) for g in goals])
    np.testing.assert_allclose(up[:, 0], a[:, 0] + 0.5)
    np.testing.assert_allclose(up[:, 1:], a[:, 1:], atol=1e-10)


def test_entries_by_hand():
    rng = np.random.default_rng(1)
    sim = _state(rng, n=1)
    sim.body_pos[0, 0] = [1.0, 2.0, 0.93]
    sim.body_rot[0, 0] = rot_z(np.array(0.7)) @ axis_angle_to_matrix(np.array([np.pi / 2, 0, 0]))
    same = ObsState(sim.body_pos, sim.body_rot, sim.obj_pos, sim.obj_rot, sim.d_enc, sim.c)
    obs = observation(sim, [same])[0]
    assert obs[0] == pytest.approx(0.93)  # pelvis height
    np.testing.assert_allclose(obs[1:4], 0.0, atol=1e-12)  # pelvis relative to itself
    p = physical_size(J)
    goal = obs[p:]
    eye6 = np.tile([1.0, 0, 0, 1, 0, 0], J)
    np.testing.assert_allclose(goal[: 6 * J], eye6, atol=1e-12)  # R^T R_ref = identity
    np.testing.assert_allclose(goal[6 * J : 9 * J], 0.0, atol=1e-12)  # position differences
    np.testing.assert_allclose(goal[9 * J : 9 * J + 9], np.r_[1.0, 0, 0, 1, 0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(goal[9 * J + 9 : 12 * J + 11], 0.0, atol=1e-12)  # d and c differences
    # upright pelvis facing 0.7 rad: in the heading frame it faces +x, so its left (SMPL x) is +y and
    # its up (SMPL y) is +z
    rot_cols = obs[1 + 3 * J : 1 + 3 * J + 6].reshape(3, 2)
    np.testing.assert_allclose(rot_cols, [[0, 0], [1, 0], [0, 1]], atol=1e-12)


def test_heading_inverse_turns_the_facing_direction_onto_x():
    r = rot_z(np.array([0.3, -2.0])) @ axis_angle_to_matrix(np.array([np.pi / 2, 0, 0]))
    forward_world = r[:, :, 2]  # SMPL +z axis in the world
    h = heading_inverse(r)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", h, forward_world), [[1, 0, 0], [1, 0, 0]], atol=1e-12)


def test_encode_d():
    d = np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.0]])
    np.testing.assert_allclose(encode_d(d, 5.0), [[0, 0, 0], [0, np.exp(-1.0), 0]])


def test_goal_rotations_as_two_columns_and_float32_out():
    # the environment passes goal rotations as their first two columns and writes into a float32
    # array with extra columns: same numbers, the extra columns untouched
    rng = np.random.default_rng(2)
    sim, goals = _state(rng), [_state(rng, with_vel=False), _state(rng, with_vel=False)]
    full = observation(sim, goals)
    cols = [
        ObsState(g.body_pos, g.body_rot[..., :2].copy(), g.obj_pos, g.obj_rot[..., :2].copy(), g.d_enc, g.c)
        for g in goals
    ]
    np.testing.assert_array_equal(observation(sim, cols), full)
    out = np.full((3, full.shape[1] + 2), 7.0, np.float32)
    assert observation(sim, cols, out) is out
    np.testing.assert_array_equal(out[:, :-2], full.astype(np.float32))
    np.testing.assert_array_equal(out[:, -2:], 7.0)
