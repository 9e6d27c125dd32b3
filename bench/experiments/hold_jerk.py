"""Where does the jerk of a simulated held object come from? ObjJerk of zero-residual PD on a clean hold.

The bundled lift_box ground truth (``generate("lift_box", 0)``) from just before the lift to the end of the
hold, simulated with the pelvis welded to a mocap body that follows the reference (no balance needed, so
the hands, the grip and the contact solver are all that move the object), the hinges PD-tracking the
reference plus its grip offsets (``Reference.grip``, what the environment adds to the PD targets). For each
case (solver settings, physics rate, grip depth) it prints ObjJerk (m/s^3, the paper's definition: third
difference of the object's surface points x fps^3, mean over points and frames) over the held frames,
next to the ground truth's own jerk over the same frames, and the object's mean position error.

    .venv/bin/python bench/experiments/hold_jerk.py [--first 85 --last 160] [--input CLIP.npz]
                                                    [--cases '{"label": {"object_friction": 1.0}, ...}']

``--input`` holds another clip (a project ``.npz``, ground truth or noisy) instead of the bundled ground
truth; ``--cases`` replaces the cases with a JSON object of label -> ``SimConfig`` overrides. Besides the
mean object position error it prints the mean surface-point error and the largest orientation error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

#: Cases: label -> SimConfig overrides.
CASES = {
    "default (pyramidal, 120 Hz, 5 cm grip)": {},
    "elliptic cone, impratio 10": {"contact_cone": "elliptic", "impratio": 10.0},
    "noslip 10": {"noslip_iterations": 10},
    "physics 240 Hz": {"physics_hz": 240.0},
    "grip 3 cm": {"grasp_squeeze_m": 0.03},
    "grip 8 cm": {"grasp_squeeze_m": 0.08},
    "solver 50 iterations": {"solver_iterations": 50},
    "elliptic + impratio 10 + 240 Hz": {"contact_cone": "elliptic", "impratio": 10.0, "physics_hz": 240.0},
}


def jerk_m_s3(points_world: np.ndarray, fps: float) -> float:
    """ObjJerk of object points (T, P, 3) [m] at ``fps``: mean ||third difference|| x fps^3 [m/s^3]."""
    d3 = points_world[3:] - 3 * points_world[2:-1] + 3 * points_world[1:-2] - points_world[:-3]
    return float(np.linalg.norm(d3, axis=-1).mean() * fps**3)


def object_points(points_m: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Object-frame points (P, 3) at poses pos (T, 3), quat (T, 4 wxyz) -> (T, P, 3)."""
    rot = np.zeros((len(quat), 9))
    for i, q in enumerate(quat):
        mujoco.mju_quat2Mat(rot[i], q / np.linalg.norm(q))
    return np.einsum("tij,pj->tpi", rot.reshape(-1, 3, 3), points_m) + pos[:, None]


def hold(sim_overrides: dict, first: int, last: int, gt=None) -> dict:
    """Simulate the welded-pelvis hold of sequence ``gt`` (default: the bundled lift_box ground truth);
    returns ObjJerk of the simulation and of the reference, the mean object position error [cm], the mean
    surface-point error [cm] and the largest orientation error [deg], over frames ``first .. last``."""
    from repho_ros.sim import Reference, SimConfig, build_model_for
    from repho_ros.synth import generate

    gt = generate("lift_box", 0) if gt is None else gt
    cfg = replace(SimConfig(preset="body"), **sim_overrides)
    hoi = build_model_for(gt, cfg)
    ref = Reference.from_sequence(gt, hoi)
    xml = hoi.xml.replace("<worldbody>", '<worldbody>\n    <body name="anchor" mocap="true"/>', 1)
    xml = xml.replace(
        "</actuator>", '</actuator>\n  <equality><weld body1="anchor" body2="pelvis" solref="0.01 1"/></equality>', 1
    )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = ref.qpos[first], ref.qvel[first]
    d.mocap_pos[0], d.mocap_quat[0] = ref.qpos[first, :3], ref.qpos[first, 3:7]
    oq, sub = hoi.obj_qpos.start, hoi.substeps
    poses = [d.qpos[oq : oq + 7].copy()]
    for t in range(first, last):
        d.ctrl[: hoi.nu] = np.clip(ref.qpos[t + 1, hoi.hinge_qpos] + ref.grip[t + 1], *hoi.ctrl_range.T)
        for k in range(sub):
            a = (k + 1) / sub
            root = (1 - a) * ref.qpos[t, :7] + a * ref.qpos[t + 1, :7]
            d.mocap_pos[0], d.mocap_quat[0] = root[:3], root[3:] / np.linalg.norm(root[3:])
            mujoco.mj_step(m, d)
        poses.append(d.qpos[oq : oq + 7].copy())
    sim = np.array(poses)
    refp = ref.qpos[first : last + 1, oq : oq + 7]
    pts = hoi.obj.points_m
    sim_pts, ref_pts = object_points(pts, sim[:, :3], sim[:, 3:]), object_points(pts, refp[:, :3], refp[:, 3:])
    return {
        "sim": jerk_m_s3(sim_pts, gt.fps),
        "ref": jerk_m_s3(ref_pts, gt.fps),
        "err_cm": 100 * float(np.linalg.norm(sim[:, :3] - refp[:, :3], axis=1).mean()),
        "point_err_cm": 100 * float(np.linalg.norm(sim_pts - ref_pts, axis=-1).mean()),
        "max_rot_err_deg": float(
            np.degrees(2 * np.arccos(np.clip(np.abs((sim[:, 3:] * refp[:, 3:]).sum(1)), 0, 1))).max()
        ),
        "substeps": sub,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--first", type=int, default=85, help="first frame (the object already in the hands)")
    ap.add_argument("--last", type=int, default=160, help="last frame")
    ap.add_argument("--input", default=None, help="a project .npz clip instead of the bundled lift_box GT")
    ap.add_argument("--cases", default=None, help="JSON object: label -> SimConfig overrides")
    args = ap.parse_args(argv)
    seq, name = None, "lift_box GT"
    if args.input:
        from repho_ros.data.io_repho import load_sequence

        seq, name = load_sequence(args.input), args.input
    cases = json.loads(args.cases) if args.cases else CASES
    print(f"{name} frames {args.first}-{args.last}, pelvis welded to the reference, zero-residual PD + grip\n")
    print("| case | ObjJerk sim m/s^3 | ObjJerk reference | object error cm | point error cm | max rot error deg |")
    print("|---|---|---|---|---|---|")
    for label, over in cases.items():
        r = hold(over, args.first, args.last, seq)
        print(
            f"| {label} | {r['sim']:.1f} | {r['ref']:.1f} | {r['err_cm']:.1f} | {r['point_err_cm']:.1f} "
            f"| {r['max_rot_err_deg']:.0f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
