"""Can a simulated pair of hands hold the lifted object? The physics behind the lift_box learning target.

Two experiments, each printing how far the object falls (relative to what holds it) over 2 s:

1. ``paddles``: MuJoCo alone. Two flat boxes on slide joints squeeze a free box (10.9 kg, the mass of
   the bundled lift_box suitcase at density 200) with a constant force each, at the environment's
   120 Hz physics rate. With soft contacts, friction does not stick: the box creeps down at a rate
   that falls with the squeeze force, and elliptic cones + impratio or the noslip solver remove it.
2. ``humanoid``: the bundled lift_box ground truth (``generate("lift_box", 0)``) from just before the
   lift to the end of the hold, the pelvis welded to a mocap body on the reference (no balance needed),
   the hinges PD-tracking the reference, optionally with each arm's hinges moved so the wrist goes
   ``squeeze`` metres toward the other wrist (damped least squares on the wrist Jacobian), an
   adhesion "grip" actuator on each palm, thumbs excluded from object contacts, noslip. Prints how
   far the object is from its reference after the lift and mid-hold, the wrists' lag, and the hand
   normal force: whether zero-residual tracking could carry the object at all.

    .venv/bin/python bench/experiments/grasp_hold.py [--preset body]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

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
OPTIONS = {
    "default (pyramidal)": ("pyramidal", 1.0, 0),
    "elliptic, impratio 10": ("elliptic", 10.0, 0),
    "noslip 10": ("pyramidal", 1.0, 10),
}


def paddles(
    force_n: float, mass_kg: float, cone: str, impratio: float, noslip: int, hz: float = 120.0, mu: float = 0.6
) -> float:
    """Drop [m] of the squeezed box after 2 s."""
    m = mujoco.MjModel.from_xml_string(
        PADDLES_XML.format(dt=1.0 / hz, cone=cone, imp=impratio, ns=noslip, mu=mu, mass=mass_kg)
    )
    d = mujoco.MjData(m)
    d.qpos[0], d.qpos[1] = 0.03, -0.03  # paddle faces on the box faces
    d.ctrl[:] = force_n
    for _ in range(int(2 * hz)):
        mujoco.mj_step(m, d)
    return 0.8 - float(d.qpos[4])


def squeeze_offsets(hoi, data, qpos: np.ndarray, squeeze_m: float, damping_m: float = 0.05) -> np.ndarray:
    """Hinge offsets (nu,) moving each wrist ``squeeze_m`` toward the other one (collar, shoulder, elbow);
    ``data``: a scratch MjData of ``hoi.model`` (its state is overwritten)."""
    m = hoi.model
    data.qpos[:] = qpos
    mujoco.mj_kinematics(m, data)
    mujoco.mj_comPos(m, data)
    out = np.zeros(hoi.nu)
    wrists = [int(hoi.body_ids[j]) for j in (20, 21)]
    jacp = np.zeros((3, m.nv))
    for side, chain in enumerate(((13, 16, 18), (14, 17, 19))):
        bodies = [int(hoi.body_ids[j]) for j in chain]
        dofs = np.array(
            [
                int(m.jnt_dofadr[j])
                for j in range(m.njnt)
                if m.jnt_bodyid[j] in bodies and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
            ]
        )
        axis = data.xpos[wrists[1 - side]] - data.xpos[wrists[side]]
        delta = squeeze_m * axis / np.linalg.norm(axis)
        mujoco.mj_jacBody(m, data, jacp, None, wrists[side])
        jac = jacp[:, dofs]
        out[dofs - hoi.hinge_qvel.start] = jac.T @ np.linalg.solve(jac @ jac.T + damping_m**2 * np.eye(3), delta)
    return out


def humanoid(
    preset: str,
    squeeze_m: float,
    grip_n: float,
    thumbs: bool,
    noslip: int,
    mass_kg: float,
    first: int = 45,
    last: int = 170,
) -> dict:
    """Carry test: the lift_box ground truth from frame ``first`` (object on the floor, hands arriving) to
    ``last``, the pelvis welded to a mocap body that follows the reference (no balance needed; a weld,
    not overwritten coordinates, so the contact forces stay consistent), the hinges PD-tracking the
    reference plus the squeeze offsets while the reference hand touches the object.

    Args:
        squeeze_m: wrist displacement toward the other wrist while gripping [m].
        grip_n: gain of an ``adhesion`` actuator on each palm (0 = none), driven by the reference
            contact flag [N].
        thumbs: whether the (rigid, protruding) thumb and finger geoms collide with the object.
        noslip: MuJoCo noslip solver iterations (0 = off).
        mass_kg: object mass [kg] (0 = the SimConfig default for the suitcase).
    Returns:
        object position error [cm] at the end of the lift (frame 80) and mid-hold (frame 110), the
        largest wrist displacement from its reference up to frame 110 (the commanded squeeze included)
        [cm], and the mean hand normal force while the reference grips, up to frame 80 [N].
    """
    from repho_ros.sim import Reference, SimConfig, build_model_for
    from repho_ros.synth import generate

    gt = generate("lift_box", 0)
    hoi = build_model_for(gt, SimConfig(preset=preset, object_mass_kg=mass_kg))
    xml = hoi.xml.replace(
        "</actuator>",
        "".join(
            f'<adhesion name="grip{s}" body="{b}" ctrlrange="0 1" gain="{grip_n}"/>\n'
            for s, b in enumerate(("left_wrist", "right_wrist"))
        )
        + "</actuator>",
    )
    xml = xml.replace("<worldbody>", '<worldbody>\n    <body name="anchor" mocap="true"/>', 1)
    xml = xml.replace(
        "</actuator>", '</actuator>\n  <equality><weld body1="anchor" body2="pelvis" solref="0.01 1"/></equality>', 1
    )
    m = mujoco.MjModel.from_xml_string(xml)
    obj_body = m.body("object").id  # the anchor shifts the body ids of hoi
    m.opt.noslip_iterations = noslip
    if not thumbs:
        for g in list(hoi.hand_geom_ids[0]) + list(hoi.hand_geom_ids[1]):
            if "wrist" not in m.body(m.geom_bodyid[g]).name:
                m.geom_contype[g] = m.geom_conaffinity[g] = 0
    ref = Reference.from_sequence(gt, hoi)
    d, d_ref, d_sq = mujoco.MjData(m), mujoco.MjData(m), mujoco.MjData(hoi.model)
    d.qpos[:], d.qvel[:] = ref.qpos[first], ref.qvel[first]
    d.mocap_pos[0], d.mocap_quat[0] = ref.qpos[first, :3], ref.qpos[first, 3:7]
    oq, nh, sub = hoi.obj_qpos.start, hoi.nu, hoi.substeps
    wrists = [m.body(n).id for n in ("left_wrist", "right_wrist")]
    hands = {int(m.geom_bodyid[g]) for side in hoi.hand_geom_ids for g in side}  # palms and fingers
    out = {"lag": 0.0}
    forces, f6 = [], np.zeros(6)
    for t in range(first, last):
        grip = ref.c[t + 1]
        d.ctrl[:nh] = ref.qpos[t + 1, hoi.hinge_qpos]
        if grip.all() and squeeze_m > 0:
            d.ctrl[:nh] += squeeze_offsets(hoi, d_sq, ref.qpos[t + 1], squeeze_m)
        d.ctrl[nh:] = grip
        for k in range(sub):
            a = (k + 1) / sub
            root = (1 - a) * ref.qpos[t, :7] + a * ref.qpos[t + 1, :7]
            d.mocap_pos[0], d.mocap_quat[0] = root[:3], root[3:] / np.linalg.norm(root[3:])
            mujoco.mj_step(m, d)
        mujoco.mj_kinematics(m, d)
        d_ref.qpos[:] = ref.qpos[t + 1]
        mujoco.mj_kinematics(m, d_ref)
        if t + 1 <= 110:
            out["lag"] = max(out["lag"], 100 * max(np.linalg.norm(d.xpos[w] - d_ref.xpos[w]) for w in wrists))
        total = 0.0
        for i in range(d.ncon):
            b1, b2 = m.geom_bodyid[d.contact[i].geom1], m.geom_bodyid[d.contact[i].geom2]
            other = b2 if b1 == obj_body else b1 if b2 == obj_body else -1
            if other in hands:
                mujoco.mj_contactForce(m, d, i, f6)
                total += f6[0]
        if ref.c[t + 1].all() and t + 1 <= 80:  # the reference grips, up to the end of the lift
            forces.append(total)
        if t + 1 in (80, 110):
            out[t + 1] = 100 * float(np.linalg.norm(d.qpos[oq : oq + 3] - ref.qpos[t + 1, oq : oq + 3]))
    out["force"] = float(np.mean(forces)) if forces else 0.0
    return out


#: Carry-test cases: (label, squeeze m, adhesion grip N, thumbs collide, noslip iterations, object mass kg;
#: 0 = the SimConfig default, 3.6 kg for the bundled suitcase; 10.9 kg = density 200 over its solid volume).
CARRY_CASES = (
    ("PD on the reference, 10.9 kg", 0.0, 0.0, True, 0, 10.9),
    ("squeeze 10 cm, 10.9 kg", 0.10, 0.0, True, 0, 10.9),
    ("squeeze 10 cm + noslip, 10.9 kg", 0.10, 0.0, True, 10, 10.9),
    ("palms only, squeeze 3 cm, grip 400 N, noslip, 10.9 kg", 0.03, 400.0, False, 10, 10.9),
    ("PD on the reference, 3.6 kg", 0.0, 0.0, True, 0, 0.0),
    ("squeeze 5 cm, 3.6 kg", 0.05, 0.0, True, 0, 0.0),
    ("squeeze 10 cm, 3.6 kg", 0.10, 0.0, True, 0, 0.0),
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="body", help="sim preset (body | full)")
    args = ap.parse_args(argv)
    print("## 1. paddles: drop [cm] of a squeezed free box after 2 s at 120 Hz (friction 0.6)\n")
    print("| contact options | mass kg | squeeze N per side | drop cm |\n|---|---|---|---|")
    for name, (cone, imp, ns) in OPTIONS.items():
        for mass, force in ((10.9, 100.0), (10.9, 200.0), (10.9, 400.0), (4.0, 200.0)):
            print(f"| {name} | {mass} | {force:.0f} | {100 * paddles(force, mass, cone, imp, ns):.2f} |", flush=True)
    print(f"\n## 2. humanoid ({args.preset} preset): lift_box GT frames 45-170, pelvis welded to the reference\n")
    print(
        "| case | object error cm, frame 80 | frame 110 | max wrist offset cm (to 110) "
        "| hand normal force N (gripping, to 80) |\n"
        "|---|---|---|---|---|"
    )
    for label, squeeze, grip, thumbs, noslip, mass in CARRY_CASES:
        r = humanoid(args.preset, squeeze, grip, thumbs, noslip, mass)
        print(f"| {label} | {r[80]:.0f} | {r[110]:.0f} | {r['lag']:.1f} | {r['force']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
