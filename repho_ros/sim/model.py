"""The MuJoCo humanoid + object model, generated as MJCF from the skeleton and body shapes.

Humanoid: one body per SMPL-H joint whose frame is the SMPL joint frame (canonical Y-up rest
orientation, origin at the joint), so a hinge configuration is an SMPL-H pose (see ``hinges.py``).
The pelvis has a free joint; every other joint (``full``: 51, ``body``: the 21 non-finger joints;
the finger bodies are then welded to the wrist) has three hinges with a position actuator each,
listed in qpos order. Shapes come from ``repho_ros.body.geometry.build_shapes``; their density gives
``SimConfig.body_mass_kg``. Contacts: human-object and anything-floor on; human-human off (or
hands-vs-torso/legs with ``self_collision``). Object geoms take priority over human geoms (so the
object friction applies), the floor over everything (ground friction).

Contact sensors (net force, global frame) report left hand / right hand / whole body vs object and
object vs floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from repho_ros.body.geometry import build_shapes, total_volume
from repho_ros.body.skeleton import JOINT_NAMES, LEFT_HAND, NUM_BODY_JOINTS, NUM_JOINTS, RIGHT_HAND, Skeleton
from repho_ros.errors import InputError
from repho_ros.sim.config import PRESETS, SimConfig
from repho_ros.sim.hinges import HingeMap
from repho_ros.sim.object_geom import ObjectGeometry, object_geometry

_HUMAN, _OBJECT, _FLOOR, _SELF = 1, 2, 4, 8
#: Joint group of each SMPL-H joint for the PD gains.
_GROUP = {
    1: "leg",
    2: "leg",
    4: "leg",
    5: "leg",
    7: "leg",
    8: "leg",
    10: "toe",
    11: "toe",
    3: "torso",
    6: "torso",
    9: "torso",
    12: "neck",
    15: "neck",
    13: "arm",
    14: "arm",
    16: "arm",
    17: "arm",
    18: "arm",
    19: "arm",
    20: "wrist",
    21: "wrist",
}
_ARM = {13, 14, 16, 17, 18, 19}
_HAND = set(LEFT_HAND) | set(RIGHT_HAND)
#: The last joint of each finger (left then right).
FINGERTIPS = (24, 27, 30, 33, 36, 39, 42, 45, 48, 51)


def _depth_first(skel: Skeleton) -> list[int]:
    """Joints in the order MuJoCo numbers the bodies of the generated tree (depth first)."""
    out, stack = [], [0]
    while stack:
        j = stack.pop()
        out.append(j)
        stack.extend(reversed([int(c) for c in np.nonzero(skel.parents == j)[0]]))
    return out


def joint_group(j: int) -> str:
    """PD gain group of SMPL-H joint ``j`` (1..51)."""
    return _GROUP.get(j, "finger")


@dataclass
class HOIModel:
    """A compiled model and the index maps the rest of ``repho_ros.sim`` uses.

    Attributes:
        model: the MjModel. xml: its MJCF text. cfg: the SimConfig it was built with.
        skeleton: the humanoid skeleton. hinge_map: hinge <-> axis-angle conversion.
        hinge_joints: (H,) SMPL-H joints with hinges, in qpos order (3 hinges each).
        obs_joints: SMPL-H joints observed (state, d_t) and used for hand distances: all 52 for
            ``full``; the 22 key bodies and the 10 fingertips for ``body``.
        human_qpos / human_qvel: slices of the humanoid (free joint then hinges).
        obj_qpos / obj_qvel: slices of the object's free joint (pos 3, quat 4 / lin 3, ang 3).
        hinge_qpos / hinge_qvel: slices of the hinges.
        body_ids: (52,) MuJoCo body id of each SMPL-H joint. obj_body_id: the object's body.
        hand_geom_ids: (left (n,), right (m,)) geom ids of the hands.
        ctrl_range: (nu, 2) actuator (= hinge) ranges [rad]; actuator i drives hinge i.
        sensor: name -> slice into sensordata (``lhand_obj``, ``rhand_obj``, ``human_obj``:
            [found, fx, fy, fz]; ``obj_floor``: [found]).
        obj: the object's collision parts and surface points. obj_name, obj_scale: as given.
        human_mass_kg, obj_mass_kg: total masses.
    """

    model: mujoco.MjModel
    xml: str
    cfg: SimConfig
    skeleton: Skeleton
    hinge_map: HingeMap
    hinge_joints: tuple
    obs_joints: tuple
    human_qpos: slice
    human_qvel: slice
    hinge_qpos: slice
    hinge_qvel: slice
    obj_qpos: slice
    obj_qvel: slice
    body_ids: np.ndarray
    obj_body_id: int
    hand_geom_ids: tuple
    ctrl_range: np.ndarray
    sensor: dict
    obj: ObjectGeometry
    obj_name: str
    obj_scale: float
    human_mass_kg: float
    obj_mass_kg: float

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def nu(self) -> int:
        return int(self.model.nu)

    @property
    def control_dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.cfg.control_hz

    @property
    def substeps(self) -> int:
        return self.cfg.substeps


def _f(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.ravel(v))


def _geom_xml(s, density: float, contype: int, conaffinity: int) -> str:
    common = f'density="{density:.9g}" contype="{contype}" conaffinity="{conaffinity}"'
    if s.kind == "capsule":
        return f'<geom type="capsule" fromto="{_f(s.p0)} {_f(s.p1)}" size="{s.size[0]:.9g}" {common}/>'
    if s.kind == "sphere":
        return f'<geom type="sphere" pos="{_f(s.p0)}" size="{s.size[0]:.9g}" {common}/>'
    return f'<geom type="box" pos="{_f(s.p0)}" size="{_f(s.size)}" {common}/>'


def _human_xml(skel: Skeleton, cfg: SimConfig, hinge_joints: set) -> tuple[str, list]:
    shapes = build_shapes(skel)
    density = cfg.body_mass_kg / total_volume(skel)
    torso_legs = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 15}
    by_body: dict[int, list] = {}
    for s in shapes:
        contype, conaff = _HUMAN, _OBJECT | _FLOOR
        if cfg.self_collision and s.body in _HAND:
            contype |= _SELF
        if cfg.self_collision and s.body in torso_legs:
            conaff |= _SELF
        by_body.setdefault(s.body, []).append(_geom_xml(s, density, contype, conaff))
    hmap = HingeMap(tuple(sorted(hinge_joints)))
    axes = dict(hmap.axes())
    fr = np.deg2rad(cfg.finger_range_deg)
    actuators = []
    children = {j: [int(c) for c in np.nonzero(skel.parents == j)[0]] for j in range(NUM_JOINTS)}

    def body(j: int, indent: str) -> str:
        name = JOINT_NAMES[j]
        pos = skel.pelvis_rest_m * 0 if j == 0 else skel.offsets_m[j]
        lines = [f'{indent}<body name="{name}" pos="{_f(pos)}">']
        if j == 0:
            lines.append(f'{indent}  <freejoint name="root"/>')
        elif j in hinge_joints:
            rng = np.pi if j < NUM_BODY_JOINTS else fr
            kp, kd = cfg.pd_gains[joint_group(j)]
            for a, axis in zip("abc", axes[j]):
                jn = f"{name}_{a}"
                lines.append(
                    f'{indent}  <joint name="{jn}" type="hinge" axis="{_f(axis)}" range="{-rng:.9g} {rng:.9g}" '
                    f'armature="{cfg.armature:.9g}"/>'
                )
                actuators.append(
                    f'<position name="{jn}" joint="{jn}" kp="{kp:.9g}" kv="{kd:.9g}" ctrlrange="{-rng:.9g} {rng:.9g}"/>'
                )
        lines += [f"{indent}  {g}" for g in by_body.get(j, [])]
        for c in children[j]:
            lines.append(body(c, indent + "  "))
        lines.append(f"{indent}</body>")
        return "\n".join(lines)

    return body(0, "    "), actuators


def _object_xml(geom: ObjectGeometry, cfg: SimConfig, mass_kg: float) -> tuple[str, str]:
    """Assets and body of the object; ``mass_kg`` > 0 is shared by the parts by volume, else the density."""
    assets, geoms = [], []
    if mass_kg > 0:
        volumes = np.array([abs(trimesh.Trimesh(v, f, process=False).volume) for v, f in geom.parts])
        share = mass_kg * volumes / max(volumes.sum(), 1e-12)
    for i, (v, f) in enumerate(geom.parts):
        mass = f'mass="{share[i]:.9g}"' if mass_kg > 0 else f'density="{cfg.object_density_kg_m3:.9g}"'
        assets.append(
            f'<mesh name="obj_part{i}" vertex="{_f(v)}" face="{" ".join(str(int(x)) for x in np.ravel(f))}" '
            f'inertia="convex"/>'
        )
        geoms.append(
            f'<geom name="obj_part{i}" type="mesh" mesh="obj_part{i}" {mass} '
            f'friction="{cfg.object_friction:.9g} {cfg.object_torsional_friction_m:.9g} 0.0001" '
            f'condim="{cfg.object_condim}" priority="1" '
            f'contype="{_OBJECT}" conaffinity="{_HUMAN | _FLOOR}"/>'
        )
    body = (
        '    <body name="object" pos="0 0 0">\n      <freejoint name="object_root"/>\n'
        + "\n".join("      " + g for g in geoms)
        + "\n    </body>"
    )
    return "\n    ".join(assets), body


def build_model(
    skel: Skeleton, obj_mesh: trimesh.Trimesh, obj_scale: float, cfg: SimConfig | None = None, obj_name: str = "object"
) -> HOIModel:
    """Compile the humanoid + object model.

    Args:
        skel: the humanoid skeleton (body frames = SMPL joint frames).
        obj_mesh: the object's template mesh (mean-centred, metres before scale).
        obj_scale: uniform scale of the template.
        cfg: SimConfig (preset, timing, masses, frictions, gains).
        obj_name: used in error messages and kept on the result.
    Raises:
        InputError: bad preset/timing/mesh.
    """
    cfg = cfg or SimConfig()
    if cfg.preset not in PRESETS:
        raise InputError("SimConfig", f"unknown preset {cfg.preset!r}; known: {PRESETS}", "preset")
    ratio = cfg.physics_hz / cfg.control_hz
    if cfg.control_hz <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise InputError(
            "SimConfig",
            f"physics_hz {cfg.physics_hz} must be a positive integer multiple of control_hz {cfg.control_hz}",
            "physics_hz",
        )
    if cfg.contact_cone not in ("pyramidal", "elliptic"):
        raise InputError(
            "SimConfig", f"contact_cone must be pyramidal or elliptic, not {cfg.contact_cone!r}", "contact_cone"
        )
    if cfg.object_mass_kg < 0 or cfg.impratio <= 0 or cfg.noslip_iterations < 0:
        raise InputError(
            "SimConfig", "object_mass_kg and noslip_iterations must be >= 0 and impratio > 0", "object_mass_kg"
        )
    if cfg.object_condim not in (1, 3, 4, 6) or cfg.object_torsional_friction_m < 0:
        raise InputError(
            "SimConfig",
            f"object_condim must be 1, 3, 4 or 6 (got {cfg.object_condim}) and object_torsional_friction_m >= 0",
            "object_condim",
        )
    missing = sorted((set(_GROUP.values()) | {"finger"}) - set(cfg.pd_gains))
    if missing:
        raise InputError("SimConfig", f"pd_gains lacks groups {missing}", "pd_gains")
    last = NUM_JOINTS if cfg.preset == "full" else NUM_BODY_JOINTS
    hinge_joints = tuple(j for j in _depth_first(skel) if 1 <= j < last)  # MuJoCo's qpos order
    human, actuators = _human_xml(skel, cfg, set(hinge_joints))
    geom = object_geometry(obj_mesh, obj_scale, cfg, source=f"object {obj_name!r}")
    assets, obj_body = _object_xml(geom, cfg, cfg.object_mass_for(obj_name, obj_scale))
    sensors = [
        '<contact name="lhand_obj" subtree1="left_wrist" body2="object" data="found force" reduce="netforce"/>',
        '<contact name="rhand_obj" subtree1="right_wrist" body2="object" data="found force" reduce="netforce"/>',
        '<contact name="human_obj" subtree1="pelvis" body2="object" data="found force" reduce="netforce"/>',
        '<contact name="obj_floor" body1="object" geom2="floor" data="found"/>',
    ]
    xml = f"""<mujoco model="repho_hoi">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{1.0 / cfg.physics_hz:.12g}" integrator="{cfg.integrator}" iterations="{cfg.solver_iterations}"
          ls_iterations="{max(4, cfg.solver_iterations // 2)}" cone="{cfg.contact_cone}" impratio="{cfg.impratio:.9g}"
          noslip_iterations="{int(cfg.noslip_iterations)}"/>
  <asset>
    {assets}
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="{cfg.ground_friction:.9g} 0.005 0.0001" priority="2"
          contype="{_FLOOR}" conaffinity="{_HUMAN | _OBJECT}"/>
{human}
{obj_body}
  </worldbody>
  <actuator>
    {chr(10).join("    " + a for a in actuators).strip()}
  </actuator>
  <sensor>
    {chr(10).join("    " + s for s in sensors).strip()}
  </sensor>
</mujoco>
"""
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise InputError(f"object {obj_name!r}", f"MuJoCo cannot compile the model: {exc}") from None
    nh = 3 * len(hinge_joints)
    body_ids = np.array([model.body(n).id for n in JOINT_NAMES], np.int64)
    hand_geoms = []
    for hand in (LEFT_HAND, RIGHT_HAND):
        ids = set(body_ids[list(hand)].tolist())
        hand_geoms.append(np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in ids], np.int64))
    sensor = {}
    for name in ("lhand_obj", "rhand_obj", "human_obj", "obj_floor"):
        s = model.sensor(name)
        sensor[name] = slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
    for i in range(model.nu):  # actuator i drives hinge i (qpos 7 + i)
        assert model.jnt_qposadr[model.actuator_trnid[i, 0]] == 7 + i
    for i, j in enumerate(hinge_joints):
        assert model.jnt_qposadr[model.joint(f"{JOINT_NAMES[j]}_a").id] == 7 + 3 * i
    obj_id = model.body("object").id
    human_mass = float(model.body_subtreemass[body_ids[0]])
    return HOIModel(
        model=model,
        xml=xml,
        cfg=cfg,
        skeleton=skel,
        hinge_map=HingeMap(hinge_joints),
        hinge_joints=hinge_joints,
        obs_joints=tuple(range(NUM_JOINTS)) if cfg.preset == "full" else tuple(range(NUM_BODY_JOINTS)) + FINGERTIPS,
        human_qpos=slice(0, 7 + nh),
        human_qvel=slice(0, 6 + nh),
        hinge_qpos=slice(7, 7 + nh),
        hinge_qvel=slice(6, 6 + nh),
        obj_qpos=slice(7 + nh, 14 + nh),
        obj_qvel=slice(6 + nh, 12 + nh),
        body_ids=body_ids,
        obj_body_id=int(obj_id),
        hand_geom_ids=tuple(hand_geoms),
        ctrl_range=np.array(model.actuator_ctrlrange, dtype=np.float64),
        sensor=sensor,
        obj=geom,
        obj_name=obj_name,
        obj_scale=float(obj_scale),
        human_mass_kg=human_mass,
        obj_mass_kg=float(model.body_subtreemass[obj_id]),
    )


def build_model_for(seq, cfg: SimConfig | None = None, skel: Skeleton | None = None) -> HOIModel:
    """:func:`build_model` for a sequence's object (mesh, scale, name) and the mean-shape skeleton."""
    return build_model(skel or Skeleton.mean_shape(), seq.obj.mesh, seq.obj.scale, cfg, seq.obj.name)
