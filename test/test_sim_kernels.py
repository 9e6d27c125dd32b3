"""Compiled per-world kernels vs their plain-numpy references (random inputs) and hand-computable cases."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from repho_ros.data.rotations import axis_angle_to_matrix, rot_z
from repho_ros.sim import EnvConfig, Reference, SimConfig, TrackingEnv, build_model_for, rewards, termination
from repho_ros.sim.backend import make_backend
from repho_ros.sim.config import RewardConfig, TerminationConfig
from repho_ros.sim.hinges import HingeMap, exp_map
from repho_ros.sim.kinematics import SurfaceQuery, object_points_world
from repho_ros.sim.nearest import PointTree, surface_vectors
from repho_ros.sim.observations import ObsState, encode_d, observation, observation_kernel
from repho_ros.sim.outcome import TERMS, OutcomeParams, OutcomeTables, compiled_outcome
from repho_ros.sim.sensing import Sensed
from repho_ros.sim.tables import ReferenceTables
from repho_ros.sim.targets import hinge_orders, targets_kernel
from test.fixtures import standing_box_sequence


def _rot(rng, *shape):
    return axis_angle_to_matrix(rng.normal(size=shape + (3,)))


# ----------------------------------------------------------------- nearest points
@pytest.mark.parametrize("num_points", [1, 5, 1024])
def test_tree_finds_the_kdtree_nearest_point(num_points):
    rng = np.random.default_rng(num_points)
    pts = rng.normal(size=(num_points, 3)) * [0.3, 0.1, 0.2]
    q = np.concatenate([rng.normal(size=(3000, 3)) * 0.3, rng.normal(size=(300, 3)) * 5.0, pts[:10] + 1e-9])
    _, want = cKDTree(pts).query(q)
    np.testing.assert_array_equal(PointTree(pts).query(q), want)


def test_tree_by_hand():
    corners = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    tree = PointTree(corners, leaf_size=2)
    assert tree.query(np.array([[0.9, 0.8, 0.7], [0.1, 0.2, 0.9], [-3.0, 0.4, 0.45]])).tolist() == [7, 1, 0]


def test_surface_vectors_match_the_kdtree_query():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1024, 3)) * 0.2
    q, pos, rot = rng.normal(size=(6, 32, 3)), rng.normal(size=(6, 3)) * 0.3, _rot(rng, 6)
    out = np.empty_like(q)
    surface_vectors(*PointTree(pts).arrays, pts, q, pos, rot, out)
    np.testing.assert_allclose(out, SurfaceQuery(pts).vectors(q, pos, rot), atol=1e-12)
    # by hand: a unit-cube corner at the origin of an object shifted by +2 x and turned 90 deg about z
    one = np.zeros((1, 3))
    vec = np.empty((1, 1, 3))
    surface_vectors(
        *PointTree(one).arrays,
        one,
        np.array([[[2.0, 1.0, 0.5]]]),
        np.array([[2.0, 0.0, 0.0]]),
        rot_z(np.array([np.pi / 2])),
        vec,
    )
    np.testing.assert_allclose(vec[0, 0], [0.0, -1.0, -0.5], atol=1e-12)


# ----------------------------------------------------------------- observations
def test_observation_kernel_matches_numpy():
    rng = np.random.default_rng(1)
    n, j, t = 7, 5, 11
    sim = [
        rng.normal(size=(n, j, 3)),
        _rot(rng, n, j),
        rng.normal(size=(n, 3)),
        _rot(rng, n),
        rng.normal(size=(n, j, 3)) * 0.3,
        rng.integers(0, 2, (n, 2)).astype(float),
        rng.normal(size=(n, j, 3)),
        rng.normal(size=(n, j, 3)),
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)),
    ]
    sim[0][0, 3, 2] = 1e3  # joint 3 of world 0 1 km up: its relative z (heading-free) is clipped
    sim[6][1, 2, 0] = np.nan  # -> 0
    tab = [
        rng.normal(size=(t, j, 3)),
        _rot(rng, t, j),
        rng.normal(size=(t, 3)),
        _rot(rng, t),
        encode_d(rng.normal(size=(t, j, 3)), 5.0),
        rng.integers(0, 2, (t, 2)).astype(float),
    ]
    rows = rng.integers(0, t, (2, n))
    want = observation(
        ObsState(*sim[:4], encode_d(sim[4], 5.0), *sim[5:]), [ObsState(*(a[r] for a in tab)) for r in rows]
    )
    extra = rng.normal(size=(n, 3)) * 200.0
    out = np.full((n, want.shape[1] + 3), 7.0, np.float32)
    policy = np.empty((n, want.shape[1]), np.float32)
    observation_kernel(
        *sim,
        5.0,
        tab[0],
        np.ascontiguousarray(tab[1][..., :2]),
        tab[2],
        np.ascontiguousarray(tab[3][..., :2]),
        *tab[4:],
        rows,
        extra,
        100.0,
        out,
        policy,
    )
    np.testing.assert_array_equal(policy, out[:, : want.shape[1]])
    want = np.nan_to_num(np.concatenate([want, extra], 1).astype(np.float32), nan=0.0)
    np.testing.assert_allclose(out, np.clip(want, -100.0, 100.0), rtol=0, atol=1e-6)
    assert out[0, 1 + 3 * 3 + 2] == 100.0 and out[0, 0] == np.float32(sim[0][0, 0, 2])


# ----------------------------------------------------------------- rewards and terminations
def _outcome_inputs(rng, n=6, t=9, j=7, nkey=4, nh=5, npt=8):
    sim = dict(
        pos=rng.normal(size=(n, j, 3)) * 0.3,
        rot=_rot(rng, n, j),
        lin=rng.normal(size=(n, j, 3)),
        ang=rng.normal(size=(n, j, 3)),
        opos=rng.normal(size=(n, 3)) * 0.3,
        orot=_rot(rng, n),
        olin=rng.normal(size=(n, 3)),
        oang=rng.normal(size=(n, 3)),
        c=rng.integers(0, 2, (n, 2)).astype(float),
        hd=rng.uniform(0, 0.2, (n, 2)),
        d=rng.normal(size=(n, j, 3)) * 0.2,
        qvel=rng.normal(size=(n, nh + 3)),
        prev_h=rng.normal(size=(n, nh)),
        prev_olin=rng.normal(size=(n, 3)),
        prev_oang=rng.normal(size=(n, 3)),
        force=rng.uniform(0, 300, n),
    )
    ref = dict(
        pos=rng.normal(size=(t, nkey, 3)) * 0.3,
        rot=_rot(rng, t, nkey),
        lin=rng.normal(size=(t, nkey, 3)),
        ang=rng.normal(size=(t, nkey, 3)),
        opos=rng.normal(size=(t, 3)) * 0.3,
        orot=_rot(rng, t),
        olin=rng.normal(size=(t, 3)),
        oang=rng.normal(size=(t, 3)),
        c=rng.integers(0, 2, (t, 2)).astype(float),
        hd=rng.uniform(0, 0.2, (t, 2)),
        d=rng.normal(size=(t, j, 3)) * 0.2,
    )
    pts = rng.normal(size=(npt, 3)) * 0.2
    return sim, ref, pts, rng.integers(0, t, n), rng.integers(0, 12, n)


def _outcome_numpy(sim, ref, pts, rows, lost, rc: RewardConfig, tc: TerminationConfig, nkey=4, fps=30.0):
    s, r, k = sim, {a: v[rows] for a, v in ref.items()}, slice(0, nkey)
    w_ref = rewards.interaction_weights(r["d"], rc.interaction_min_sq_m2)
    terms = [
        rewards.body_reward(
            s["pos"][:, k], r["pos"], s["rot"][:, k], r["rot"], s["lin"][:, k], r["lin"], s["ang"][:, k], r["ang"], rc
        ),
        rewards.object_reward(
            s["opos"], r["opos"], s["orot"], r["orot"], s["olin"], r["olin"], s["oang"], r["oang"], rc
        ),
        rewards.contact_reward(s["c"], r["c"], s["hd"], r["hd"], rc),
        rewards.interaction_reward(s["d"], r["d"], rc, w_ref),
        rewards.energy_reward(
            (s["qvel"][:, 3:] - s["prev_h"]) * fps,
            (s["olin"] - s["prev_olin"]) * fps,
            (s["oang"] - s["prev_oang"]) * fps,
            s["force"],
            rc,
        ),
    ]
    terms.append(np.prod(terms, axis=0))
    lost = termination.update_contact_loss(lost, s["c"], r["c"])
    flags = termination.evaluate(
        tc,
        s["pos"][:, 0, 2],
        s["pos"][:, k],
        r["pos"],
        object_points_world(pts, s["opos"], s["orot"]),
        object_points_world(pts, r["opos"], r["orot"]),
        s["d"],
        r["d"],
        lost,
        rc.interaction_min_sq_m2,
    )
    return np.stack(terms, 1), np.stack([flags[x] for x in termination.STEP_RULES], 1), lost


def _sensed(sim, prefix=""):
    """The dict inputs as a Sensed (``prefix="prev_"``: the previous step's object velocities)."""
    n = sim["pos"].shape[0]
    return Sensed(
        sim["pos"],
        sim["rot"],
        sim["lin"],
        sim["ang"],
        sim["opos"],
        sim["orot"],
        sim[prefix + "olin"],
        sim[prefix + "oang"],
        sim["d"],
        sim["hd"],
        np.zeros((n, 2)),
        sim["c"],
        sim["force"],
        np.zeros(n),
    )


def _outcome_compiled(sim, ref, pts, rows, lost, rc, tc, nkey=4, fps=30.0):
    s, r, p = (
        sim,
        ref,
        OutcomeParams(rc, tc, num_key_bodies=nkey, hinge_qvel_start=3, control_hz=fps, term_points_m=pts),
    )
    w_ref, den = termination.reference_terms(r["d"], rc.interaction_min_sq_m2)
    tables = OutcomeTables(
        *(r[k] for k in ("pos", "rot", "lin", "ang", "opos", "orot", "olin", "oang", "c", "hd", "d")),
        w_ref,
        den,
        object_points_world(pts, r["opos"], r["orot"]),
    )
    lost = lost.copy()
    out = compiled_outcome(p, tables, rows, _sensed(s), _sensed(s, "prev_"), s["qvel"], s["prev_h"], lost)
    np.testing.assert_array_equal(out.reward, out.terms[:, TERMS.index("total")])
    return out.terms, out.rule_flags, lost


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_outcome_kernel_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    rc = RewardConfig(body_vel=float(seed), body_angvel=0.5 * seed, obj_angvel=0.1, contact_energy=1e-6)
    tc = TerminationConfig(
        max_body_error_m=0.4,
        max_object_error_m=0.4,
        max_contact_loss_steps=5,
        min_root_height_m=0.0,
        object_error=seed != 1,
        interaction=seed != 2,
    )
    args = _outcome_inputs(rng)
    want_t, want_f, want_l = _outcome_numpy(*args, rc, tc)
    got_t, got_f, got_l = _outcome_compiled(*args, rc, tc)
    np.testing.assert_allclose(got_t, want_t, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(got_f, want_f)
    np.testing.assert_array_equal(got_l, want_l)
    assert want_f.any() and not want_f.all()  # the rules are exercised both ways


def test_outcome_kernel_by_hand():
    # one world exactly on its reference row, no accelerations or forces: every reward term is 1
    rng = np.random.default_rng(5)
    sim, ref, pts, _, _ = _outcome_inputs(rng, n=1, t=1, j=4, nkey=4)
    for a in ("pos", "rot", "lin", "ang"):
        sim[a] = ref[a].copy()
    for a in ("opos", "orot", "olin", "oang", "c", "hd", "d"):
        sim[a] = ref[a].copy()
    sim["prev_olin"], sim["prev_oang"] = sim["olin"].copy(), sim["oang"].copy()
    sim["qvel"][:, 3:], sim["force"][:] = sim["prev_h"], 0.0
    sim["pos"][0, 0, 2] = 0.9
    ref["pos"][0, 0, 2] = 0.9
    terms, flags, lost = _outcome_compiled(
        sim, ref, pts, np.zeros(1, np.int64), np.array([3]), RewardConfig(), TerminationConfig()
    )
    np.testing.assert_allclose(terms, 1.0, atol=1e-7)  # arccos near 1 loses ~1e-8 rad
    assert not flags.any() and lost[0] == 0
    sim["pos"][0, 0, 2] = 0.2  # pelvis below 0.3 m; moved 0.7 m / 4 bodies = 0.175 m mean error
    terms, flags, _ = _outcome_compiled(
        sim, ref, pts, np.zeros(1, np.int64), np.zeros(1, np.int64), RewardConfig(), TerminationConfig()
    )
    assert flags[0].tolist() == [True, False, False, False, False]
    assert terms[0, 0] == pytest.approx(np.exp(-30.0 * 0.49 / 4), rel=1e-6)


# ----------------------------------------------------------------- PD targets
@pytest.mark.parametrize("residual", [True, False])
def test_targets_kernel_matches_numpy(residual):
    rng = np.random.default_rng(3)
    hm = HingeMap(tuple(range(1, 22)))
    n, t, jn = 5, 4, len(hm.joints)
    r_hinge = rng.uniform(-1.4, 1.4, (t, 3 * jn))
    r_local = hm.hinges_to_matrices(r_hinge)
    r_euler = hm.matrices_to_hinges(r_local)
    a = rng.normal(size=(n, 3 * jn))
    a[0, :3] = 0.0  # the small-angle branch
    rows = rng.integers(0, t, n)
    delta = exp_map(a.reshape(n, jn, 3) * 0.15)
    if residual:
        diff = hm.matrices_to_hinges(r_local[rows] @ delta) - r_euler[rows]
        want = r_hinge[rows] + (diff + np.pi) % (2 * np.pi) - np.pi
    else:
        want = hm.matrices_to_hinges(delta)
    lo, hi = np.full(3 * jn, -1.0), np.full(3 * jn, 1.2)
    out = np.empty_like(a)
    targets_kernel(a, 0.15, rows, r_local, r_hinge, r_euler, *hinge_orders(hm), residual, lo, hi, out)
    np.testing.assert_allclose(out, np.clip(want, lo, hi), rtol=0, atol=1e-12)
    if residual:  # a zero action is the reference pose (hand check)
        np.testing.assert_allclose(out[0, :3], np.clip(r_hinge[rows[0], :3], -1.0, 1.2), atol=1e-12)


def test_hinge_orders():
    axes, parity = hinge_orders(HingeMap((1, 13)))  # a leg (x z y) and an arm (z x y)
    assert axes.tolist() == [[0, 2, 1], [2, 0, 1]] and parity.tolist() == [-1.0, 1.0]


# ----------------------------------------------------------------- the whole environment
def test_env_kernels_match_the_numpy_path():
    seq = standing_box_sequence(20)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    ref = Reference.from_sequence(seq, hoi)
    fast, slow = (TrackingEnv(hoi, ref, EnvConfig(), 5, seed=3, kernels=k) for k in (True, False))
    torch.testing.assert_close(fast.get_observations()["critic"], slow.get_observations()["critic"], rtol=0, atol=1e-6)
    g = torch.Generator().manual_seed(0)
    for _ in range(25):  # through resets at the clip end
        act = 0.3 * torch.randn(5, hoi.nu, generator=g)
        a, b = fast.step(act), slow.step(act)
        torch.testing.assert_close(a[0]["critic"], b[0]["critic"], rtol=0, atol=1e-5)
        torch.testing.assert_close(a[1], b[1], rtol=0, atol=1e-6)
        assert torch.equal(a[2], b[2]) and torch.equal(a[3]["time_outs"], b[3]["time_outs"])
        assert a[3]["log"].keys() == b[3]["log"].keys()
        for k, v in b[3]["log"].items():
            assert a[3]["log"][k] == pytest.approx(v, rel=1e-6, abs=1e-9), k
    np.testing.assert_allclose(fast.worlds.qpos, slow.worlds.qpos, atol=1e-9)


def test_both_backends_put_a_zero_action_on_the_reference_pose_plus_the_grip():
    seq = standing_box_sequence(10)
    hoi = build_model_for(seq, SimConfig(preset="body"))
    ref, cfg = Reference.from_sequence(seq, hoi), EnvConfig()
    tables, rows = ReferenceTables.build(ref, hoi, cfg), np.array([0, 3, 8])
    want = np.clip(ref.qpos[rows][:, hoi.hinge_qpos] + ref.grip[rows], hoi.ctrl_range[:, 0], hoi.ctrl_range[:, 1])
    for backend in (make_backend(hoi, cfg, kernels=True), make_backend(hoi, cfg, kernels=False)):
        got = backend.targets(tables, rows, np.zeros((3, hoi.nu)))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_unstable_flags_match_numpy():
    from repho_ros.sim.worlds import _flag_unstable, unstable_numpy

    rng = np.random.default_rng(4)
    qpos, qvel, qacc = rng.normal(size=(8, 9)), rng.normal(size=(8, 7)) * 50, rng.normal(size=(8, 7))
    qpos[1, 3], qvel[2, 0], qvel[3, 6], qacc[4, 2], qvel[5, 1] = np.nan, np.inf, 250.0, -np.inf, np.nan
    bad = np.zeros(8, bool)
    bad[7] = True  # flags already set stay set
    _flag_unstable(qpos, qvel, qacc, 200.0, bad)
    assert bad.tolist() == [False, True, True, True, True, True, False, True]
    np.testing.assert_array_equal(bad[:7], unstable_numpy(qpos, qvel, qacc, 200.0)[:7])
