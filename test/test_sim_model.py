"""The generated MuJoCo model: sizes, masses, gains, ranges, contacts, timing, object geometry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh

from repho_ros.body.skeleton import JOINT_NAMES, Skeleton
from repho_ros.errors import InputError
from repho_ros.sim import SimConfig, build_model, build_model_for
from repho_ros.sim.object_geom import object_geometry
from test.fixtures import standing_box_sequence


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(4)


@pytest.fixture(scope="module")
def full(seq):
    return build_model_for(seq, SimConfig(preset="full"))


@pytest.fixture(scope="module")
def body(seq):
    return build_model_for(seq, SimConfig(preset="body"))


def test_sizes_of_both_presets(full, body):
    assert (full.nu, full.nq, full.nv) == (153, 7 + 153 + 7, 6 + 153 + 6)
    assert (body.nu, body.nq, body.nv) == (63, 7 + 63 + 7, 6 + 63 + 6)
    assert len(full.hinge_joints) == 51 and sorted(body.hinge_joints) == list(range(1, 22))
    assert full.model.nbody == body.model.nbody == 1 + 52 + 1  # world, humanoid, object
    assert len(body.obs_joints) == 32 and len(full.obs_joints) == 52


def test_masses(full, body, seq):
    assert full.human_mass_kg == pytest.approx(70.0, abs=1e-3)
    assert body.human_mass_kg == pytest.approx(70.0, abs=1e-3)
    assert full.obj_mass_kg == pytest.approx(1.5, rel=1e-6)  # the fixture's 30 cm box is named boxmedium
    crate = build_model(Skeleton.mean_shape(), seq.obj.mesh, 1.0, SimConfig(preset="body"), obj_name="crate")
    assert crate.obj_mass_kg == pytest.approx(0.3**3 * 200.0, rel=1e-4)  # unlisted name: density 200
    bigger = build_model(Skeleton.mean_shape(), seq.obj.mesh, 1.1, SimConfig(preset="body"), obj_name="boxmedium")
    assert bigger.obj_mass_kg == pytest.approx(1.5 * 1.1**2, rel=1e-6)  # a shell: mass ~ scale^2


def test_object_mass_override_and_contact_options(seq):
    hoi = build_model_for(
        seq, SimConfig(preset="body", object_mass_kg=2.5, contact_cone="elliptic", impratio=10.0, noslip_iterations=4)
    )
    assert hoi.obj_mass_kg == pytest.approx(2.5, rel=1e-6)  # instead of boxmedium's 1.5 kg
    m = hoi.model
    assert (m.opt.cone, m.opt.impratio, m.opt.noslip_iterations) == (1, 10.0, 4)  # 1 = mjCONE_ELLIPTIC
    default = build_model_for(seq, SimConfig(preset="body")).model
    assert (default.opt.cone, default.opt.impratio, default.opt.noslip_iterations) == (0, 1.0, 0)
    with pytest.raises(InputError, match="contact_cone"):
        build_model_for(seq, SimConfig(contact_cone="round"))
    with pytest.raises(InputError, match="object_mass_kg"):
        build_model_for(seq, SimConfig(object_mass_kg=-1.0))


def test_object_contact_dimension_and_torsional_friction(seq, body):
    obj_geoms = [g for g in range(body.model.ngeom) if body.model.geom_bodyid[g] == body.obj_body_id]
    assert obj_geoms and (body.model.geom_condim[obj_geoms] == 3).all()  # sliding friction only
    assert body.model.geom_friction[obj_geoms[0]][1] == pytest.approx(0.005)
    m = build_model_for(seq, SimConfig(preset="body", object_condim=4, object_torsional_friction_m=0.02)).model
    assert (m.geom_condim[obj_geoms] == 4).all()
    assert m.geom_friction[obj_geoms[0]] == pytest.approx([0.6, 0.02, 0.0001])
    floor = 0  # the floor keeps its own: condim 3 for everything touching it
    assert m.geom_condim[floor] == 3
    with pytest.raises(InputError, match="object_condim"):
        build_model_for(seq, SimConfig(object_condim=5))


def test_actuators_follow_qpos_order_with_group_gains(full):
    m = full.model
    for i in range(m.nu):
        assert m.jnt_qposadr[m.actuator_trnid[i, 0]] == 7 + i
    expect = {
        "left_hip": (800, 80),
        "right_knee": (800, 80),
        "left_foot": (500, 50),
        "spine2": (1000, 100),
        "head": (500, 50),
        "left_collar": (500, 50),
        "right_elbow": (500, 50),
        "left_wrist": (300, 30),
        "right_thumb3": (100, 10),
    }
    for name, (kp, kd) in expect.items():
        a = m.actuator(f"{name}_b")
        assert a.gainprm[0] == kp and a.biasprm[1] == -kp and a.biasprm[2] == -kd, name


def test_joint_ranges_and_armature(full):
    m = full.model
    hip, finger = m.joint("left_hip_a"), m.joint("left_index2_c")
    np.testing.assert_allclose(hip.range, [-np.pi, np.pi])
    np.testing.assert_allclose(finger.range, np.deg2rad([-90.0, 90.0]))
    assert hip.armature[0] == pytest.approx(0.02) and finger.armature[0] == pytest.approx(0.02)
    np.testing.assert_allclose(full.ctrl_range[0], [-np.pi, np.pi])


def _collides(m, g1, g2):
    return bool((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1]))


def test_contact_filtering(full, seq):
    m = full.model
    floor = m.geom("floor").id
    obj = [g for g in range(m.ngeom) if m.geom_bodyid[g] == full.obj_body_id]
    human = [g for g in range(m.ngeom) if g != floor and g not in obj]
    assert len(human) == len(set(human)) and len(obj) == 1
    assert not any(_collides(m, a, b) for a, b in itertools.combinations(human, 2))
    assert all(_collides(m, h, floor) and _collides(m, h, obj[0]) for h in human)
    assert _collides(m, obj[0], floor)
    # the object's friction applies against the body, the floor's against everything
    assert m.geom_priority[obj[0]] == 1 and m.geom_friction[obj[0], 0] == pytest.approx(0.6)
    assert m.geom_priority[floor] == 2 and m.geom_friction[floor, 0] == pytest.approx(0.9)
    selfc = build_model_for(seq, SimConfig(preset="body", self_collision=True)).model
    hand = [g for g in range(selfc.ngeom) if selfc.geom_bodyid[g] == selfc.body("left_wrist").id][0]
    thigh = [g for g in range(selfc.ngeom) if selfc.geom_bodyid[g] == selfc.body("left_hip").id][0]
    other_hand = [g for g in range(selfc.ngeom) if selfc.geom_bodyid[g] == selfc.body("right_wrist").id][0]
    assert _collides(selfc, hand, thigh) and not _collides(selfc, hand, other_hand)


def test_timing(full):
    assert full.model.opt.timestep == pytest.approx(1 / 120)
    assert full.substeps == 4 and full.control_dt == pytest.approx(1 / 30)


def test_body_frames_are_smpl_joint_frames(full):
    m, skel = full.model, Skeleton.mean_shape()
    for j in (1, 4, 16, 20, 40):
        np.testing.assert_allclose(m.body(JOINT_NAMES[j]).pos, skel.offsets_m[j], atol=1e-9)
        np.testing.assert_allclose(m.body(JOINT_NAMES[j]).quat, [1, 0, 0, 0])


def test_bad_configs_and_meshes(seq):
    skel = Skeleton.mean_shape()
    box = seq.obj.mesh
    with pytest.raises(InputError, match="preset"):
        build_model(skel, box, 1.0, SimConfig(preset="hands"))
    with pytest.raises(InputError, match="multiple"):
        build_model(skel, box, 1.0, SimConfig(physics_hz=100.0))
    with pytest.raises(InputError, match="scale"):
        build_model(skel, box, -1.0, SimConfig())
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False)
    with pytest.raises(InputError, match="mesh"):
        build_model(skel, flat, 1.0, SimConfig(), obj_name="flat")
    nan = trimesh.Trimesh(np.where(np.arange(8)[:, None] == 0, np.nan, box.vertices), box.faces, process=False)
    with pytest.raises(InputError, match="finite"):
        build_model(skel, nan, 1.0, SimConfig())


def test_convex_mesh_is_one_part_and_concave_is_decomposed_and_cached(tmp_path):
    cfg = SimConfig(cache_dir=str(tmp_path))
    box = object_geometry(trimesh.creation.box(extents=(0.2, 0.3, 0.4)), 2.0, cfg)
    assert not box.decomposed and len(box.parts) == 1
    assert np.abs(box.parts[0][0]).max(0) == pytest.approx([0.2, 0.3, 0.4])  # scaled x2, half extents
    assert box.points_m.shape == (1024, 3) and np.abs(box.points_m).max() <= 0.4 + 1e-9
    assert not list(tmp_path.iterdir())  # nothing cached for convex meshes
    ring = trimesh.creation.annulus(r_min=0.1, r_max=0.2, height=0.1)
    first = object_geometry(ring, 1.0, cfg)
    assert first.decomposed and 2 <= len(first.parts) <= cfg.max_convex_hulls
    assert len(list(tmp_path.glob("*.npz"))) == 1
    again = object_geometry(ring, 1.0, cfg)
    for (v1, f1), (v2, f2) in zip(first.parts, again.parts):
        np.testing.assert_array_equal(v1, v2)
        np.testing.assert_array_equal(f1, f2)
    # the parts stay within the ring and leave its hole empty
    allv = np.concatenate([p[0] for p in first.parts])
    assert np.hypot(allv[:, 0], allv[:, 1]).max() <= 0.2 + 1e-3
    assert np.hypot(allv[:, 0], allv[:, 1]).min() >= 0.05


def test_surface_points_are_deterministic(seq):
    cfg = SimConfig()
    a = object_geometry(seq.obj.mesh, 1.0, cfg)
    b = object_geometry(seq.obj.mesh, 1.0, cfg)
    np.testing.assert_array_equal(a.points_m, b.points_m)
    # every point lies on the 30 cm box's surface: one coordinate at +-0.15
    assert np.allclose(np.abs(a.points_m).max(1), 0.15)


def test_the_synthesis_centre_of_mass_is_the_simulated_one():
    """``body.geometry.centre_of_mass`` (used to balance generated crouches) matches MuJoCo's ``subtree_com``
    of the humanoid's root to within 1 mm, on a pose with bent knees and a bent trunk."""
    import mujoco

    from repho_ros.body.geometry import centre_of_mass
    from repho_ros.sim import Reference
    from repho_ros.synth.generator import generate

    seq = generate("squat_pickup", 0).slice(60, 62)  # the bottom of the squat
    hoi = build_model_for(seq, SimConfig(preset="body"))
    data = mujoco.MjData(hoi.model)
    data.qpos[:] = Reference.from_sequence(seq, hoi).qpos[0]
    mujoco.mj_forward(hoi.model, data)
    skel = Skeleton.mean_shape()
    pos, rot = skel.forward_kinematics(seq.human.pose_aa, seq.human.trans_m)
    assert np.linalg.norm(centre_of_mass(skel, pos, rot)[0] - data.subtree_com[1]) < 1e-3
    assert data.xpos[1][2] < 0.6  # the pelvis is low: the pose is not the rest pose
