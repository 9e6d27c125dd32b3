"""Can a simulated pair of hands hold the lifted object? The physics behind issue 5's learning target.

Two experiments, each printing how far the object falls (relative to what holds it) over 2 s:

1. ``paddles``: MuJoCo alone. Two flat boxes on slide joints squeeze a free box (10.9 kg, the mass of
   the bundled lift_box suitcase at density 200) with a constant force each, at the environment's
   120 Hz physics rate. With soft contacts, friction does not stick: the box creeps down at a rate
   that falls with the squeeze force, and elliptic cones + impratio or the noslip solver remove it.
2. ``humanoid``: the bundled lift_box ground truth (``generate("lift_box", 0)``) at a held frame, the
   humanoid root pinned, PD targets = the reference pose with each arm's hinges moved so the wrist
   goes ``squeeze`` metres toward the other wrist (damped least squares on the wrist Jacobian),
   under the same contact options. Prints the object's drop, the wrist's drop and the total
   hand-object normal force.

    .venv/bin/python bench/grasp_hold.py [--frame 97] [--preset body]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

PADDLES_XML = """
<mujoco>
  <option timestep="{dt}" integrator="implicitfast" cone="{cone}" impratio="{imp}" noslip_iterations="{ns}"/>
  <worldbody>
    <geom type="plane" size="2 2 0.1"/>
    <body pos="-0.25 0 0.8"><joint name="lx" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.02 0.05 0.05" density="1000" friction="{mu} 0.005 0.0001"/></body>
    <body pos="0.25 0 0.8"><joint name="rx" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.02 0.05 0.05" density="1000" friction="{mu} 0.005 0.0001"/></body>
    <body pos="0 0 0.8"><freejoint/>
      <geom type="box" size="0.2 0.12 0.2" mass="{mass}" friction="{mu} 0.005 0.0001"/></body>
  </worldbody>
  <actuator><motor joint="lx"/><motor joint="rx" gear="-1"/></actuator>
</mujoco>"""

#: Contact options compared: name -> (cone, impratio, noslip iterations).
OPTIONS = {"default (pyramidal)": ("pyramidal", 1.0, 0), "elliptic, impratio 10": ("elliptic", 10.0, 0),
           "noslip 10": ("pyramidal", 1.0, 10)}


def paddles(force_n: float, mass_kg: float, cone: str, impratio: float, noslip: int, hz: float = 120.0,
            mu: float = 0.6) -> float:
    """Drop [m] of the squeezed box after 2 s."""
    m = mujoco.MjModel.from_xml_string(PADDLES_XML.format(dt=1.0 / hz, cone=cone, imp=impratio, ns=noslip, mu=mu,
                                                          mass=mass_kg))
    d = mujoco.MjData(m)
    d.qpos[0], d.qpos[1] = 0.03, -0.03  # paddle faces on the box faces
    d.ctrl[:] = force_n
    for _ in range(int(2 * hz)):
        mujoco.mj_step(m, d)
    return 0.8 - float(d.qpos[4])


def squeeze_offsets(hoi, qpos: np.ndarray, squeeze_m: float, damping_m: float = 0.05) -> np.ndarray:
    """Hinge offsets (nu,) moving each wrist ``squeeze_m`` toward the other one (collar, shoulder, elbow)."""
    m, data = hoi.model, mujoco.MjData(hoi.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(m, data)
    mujoco.mj_comPos(m, data)
    out = np.zeros(hoi.nu)
    wrists = [int(hoi.body_ids[j]) for j in (20, 21)]
    jacp = np.zeros((3, m.nv))
    for side, chain in enumerate(((13, 16, 18), (14, 17, 19))):
        bodies = [int(hoi.body_ids[j]) for j in chain]
        dofs = np.array([int(m.jnt_dofadr[j]) for j in range(m.njnt)
                         if m.jnt_bodyid[j] in bodies and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE])
        axis = data.xpos[wrists[1 - side]] - data.xpos[wrists[side]]
        delta = squeeze_m * axis / np.linalg.norm(axis)
        mujoco.mj_jacBody(m, data, jacp, None, wrists[side])
        jac = jacp[:, dofs]
        out[dofs - hoi.hinge_qvel.start] = jac.T @ np.linalg.solve(jac @ jac.T + damping_m**2 * np.eye(3), delta)
    return out


def humanoid(frame: int, preset: str, squeeze_m: float, cone: str, impratio: float, noslip: int):
    """(object drop, left-wrist drop [m], mean hand-object normal force [N]) over 2 s, root pinned."""
    from repho_ros.sim import Reference, SimConfig, build_model_for
    from repho_ros.synth import generate

    gt = generate("lift_box", 0)
    hoi = build_model_for(gt, SimConfig(preset=preset))
    m = hoi.model
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    m.opt.impratio, m.opt.noslip_iterations = impratio, noslip
    ref = Reference.from_sequence(gt, hoi)
    d = mujoco.MjData(m)
    d.qpos[:] = ref.qpos[frame]
    d.ctrl[:] = ref.qpos[frame, hoi.hinge_qpos] + squeeze_offsets(hoi, ref.qpos[frame], squeeze_m)
    mujoco.mj_kinematics(m, d)
    oz0, wz0 = float(d.xpos[hoi.obj_body_id][2]), float(d.xpos[hoi.body_ids[20]][2])
    forces, f6 = [], np.zeros(6)
    for _ in range(int(2 * hoi.cfg.physics_hz)):
        mujoco.mj_step(m, d)
        d.qpos[:7], d.qvel[:6] = ref.qpos[frame, :7], 0.0  # pin the root
        total = 0.0
        for i in range(d.ncon):
            b1, b2 = m.geom_bodyid[d.contact[i].geom1], m.geom_bodyid[d.contact[i].geom2]
            if hoi.obj_body_id in (b1, b2) and 0 not in (b1, b2):
                mujoco.mj_contactForce(m, d, i, f6)
                total += f6[0]
        forces.append(total)
    return oz0 - float(d.xpos[hoi.obj_body_id][2]), wz0 - float(d.xpos[hoi.body_ids[20]][2]), float(np.mean(forces))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frame", type=int, default=97, help="held frame of the lift_box ground truth")
    ap.add_argument("--preset", default="body", help="sim preset (body | full)")
    args = ap.parse_args(argv)
    print("## 1. paddles: drop [cm] of a squeezed free box after 2 s at 120 Hz (friction 0.6)\n")
    print("| contact options | mass kg | squeeze N per side | drop cm |\n|---|---|---|---|")
    for name, (cone, imp, ns) in OPTIONS.items():
        for mass, force in ((10.9, 100.0), (10.9, 200.0), (10.9, 400.0), (4.0, 200.0)):
            print(f"| {name} | {mass} | {force:.0f} | {100 * paddles(force, mass, cone, imp, ns):.2f} |", flush=True)
    print(f"\n## 2. humanoid ({args.preset} preset), lift_box GT frame {args.frame}, root pinned, 2 s\n")
    print("| contact options | squeeze cm | object drop cm | wrist drop cm | mean normal force N |\n|---|---|---|---|---|")
    for name, (cone, imp, ns) in OPTIONS.items():
        for squeeze in (0.0, 0.05, 0.1):
            obj, wrist, force = humanoid(args.frame, args.preset, squeeze, cone, imp, ns)
            print(f"| {name} | {100 * squeeze:.0f} | {100 * obj:.1f} | {100 * wrist:.1f} | {force:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
