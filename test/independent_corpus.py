"""An independent test corpus for the world-frame estimate: real BEHAVE / VisTracker files written by a
second path that shares nothing with ``repho_ros.synth`` (its own procedural motions, its own forward
kinematics, its own frame change and file writers). Not product code.

Each clip is a subject whose bones are the built-in skeleton's scaled by 0.9-1.1 with a per-bone
jitter (mirrored: left and right bones match, as in SMPL bodies), standing in place for the whole
clip: still with arm motion, deep squats with the heels on the floor (pelvis down to ~0.45 m),
one foot lifted 2-5 cm, or squats and lifts together. A box rests on the floor (picked up in a squat
and put down in the next), or is held. The camera is 2-4 m away, 0.6-1.8 m high, pitched 0-35 deg
down and rolled up to 10 deg. Files are in the Kinect camera frame (OpenCV axes), with the subject's
own rest pelvis in ``trans`` (as SMPL files with betas have). Noisy files add VisTracker-like jitter
(smooth and white rotation noise on every joint, root and object jitter, depth drift along the
camera ray) and drop 2 % of the frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import joblib
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from repho_ros.body.skeleton import PARENTS, PELVIS_REST_M, Skeleton

KINDS = ("stand", "squat", "foot_lift", "squat_foot_lift")
_OBJECTS = ("boxmedium", "boxlarge", "boxsmall", "toolbox")
_PAIRS = ((1, 2), (4, 5), (7, 8), (10, 11), (13, 14), (16, 17), (18, 19), (20, 21))
_LEG = {"hip": (1, 2), "knee": (4, 5), "ankle": (7, 8)}
_Z_UP_FROM_CANONICAL = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
FPS = 30.0


@dataclass
class Body:
    offsets_m: np.ndarray  # (52, 3) parent-relative, canonical frame
    pelvis_rest_m: np.ndarray  # (3,)
    sole_depth_m: float  # sole below the ankle joint
    scale: float


def make_body(rng: np.random.Generator) -> Body:
    """Built-in offsets scaled by U(0.9, 1.1) and a per-bone factor N(1, 0.03) clipped to +-6 %."""
    s = rng.uniform(0.9, 1.1)
    base = Skeleton.mean_shape().offsets_m
    factor = np.clip(rng.normal(1.0, 0.03, 52), 0.94, 1.06)
    for a, b in _PAIRS:
        factor[b] = factor[a]
    return Body(base * s * factor[:, None], PELVIS_REST_M * s, 0.09 * s * rng.uniform(0.92, 1.08), s)


def rot_x(a):
    return Rotation.from_rotvec(np.outer(np.atleast_1d(a), [1.0, 0, 0])).as_matrix()


def fk(body: Body, local: np.ndarray, root_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions (T, 52, 3) and global rotations (T, 52, 3, 3) from local rotations (T, 52, 3, 3)."""
    t = local.shape[0]
    g = np.zeros((t, 52, 3, 3))
    p = np.zeros((t, 52, 3))
    g[:, 0], p[:, 0] = local[:, 0], root_pos
    for j in range(1, 52):
        q = PARENTS[j]
        g[:, j] = g[:, q] @ local[:, j]
        p[:, j] = p[:, q] + g[:, q] @ body.offsets_m[j]
    return p, g


def sole_points(body: Body, pos: np.ndarray, rot: np.ndarray, ankle: int) -> np.ndarray:
    """(T, 4, 3) heel and ball corners of one foot's sole (the subject's own foot)."""
    s = body.scale
    local = np.array([[x, -body.sole_depth_m, z] for x in (-0.04 * s, 0.04 * s) for z in (-0.05 * s, 0.16 * s)])
    return np.einsum("tij,cj->tci", rot[:, ankle], local) + pos[:, ankle, None]


def _smooth_steps(t: np.ndarray, events: list[tuple[float, float, float, float]]) -> np.ndarray:
    """Sum of plateaus: (start, rise, hold, fall) seconds -> values in [0, 1] with cosine ramps."""
    out = np.zeros_like(t)
    for a, rise, hold, fall in events:
        up = np.clip((t - a) / rise, 0, 1)
        down = np.clip((t - a - rise - hold) / fall, 0, 1)
        out = np.maximum(out, 0.5 - 0.5 * np.cos(np.pi * up) - (0.5 - 0.5 * np.cos(np.pi * down)))
    return np.clip(out, 0, 1)


def _local_rotations(
    body: Body, t: np.ndarray, depth: np.ndarray, lift: np.ndarray, yaw: float, rng: np.random.Generator
) -> np.ndarray:
    """(T, 52, 3, 3) local rotations; planted feet flat (ankles solved from the chain above them)."""
    n = len(t)
    thigh_max, shin_max = np.radians(rng.uniform(95, 110)), np.radians(rng.uniform(25, 40))
    lean_max, spine_max = np.radians(rng.uniform(20, 35)), np.radians(rng.uniform(10, 20))
    sway = np.radians(2.0) * np.sin(2 * np.pi * t / rng.uniform(3, 6) + rng.uniform(0, 6))
    twist = np.radians(rng.uniform(5, 25)) * np.sin(2 * np.pi * t / rng.uniform(2.5, 5) + rng.uniform(0, 6))
    lean = depth * lean_max + sway
    thigh, shin = -depth * thigh_max, depth * shin_max
    local = np.tile(np.eye(3), (n, 52, 1, 1))
    root = Rotation.from_rotvec([0, 0, yaw]).as_matrix() @ _Z_UP_FROM_CANONICAL
    local[:, 0] = root @ rot_x(lean)
    for side in range(2):
        lift_a = lift[:, side]
        local[:, _LEG["hip"][side]] = rot_x(thigh - lean - lift_a)
        local[:, _LEG["knee"][side]] = rot_x(shin - thigh + 2.2 * lift_a)
    for j in (3, 6, 9):
        local[:, j] = rot_x(depth * spine_max) @ Rotation.from_rotvec(np.outer(twist / 3, [0, 1.0, 0])).as_matrix()
    arm = np.radians(rng.uniform(55, 75)) + np.radians(15) * np.sin(2 * np.pi * t / rng.uniform(1.5, 3))
    reach = np.radians(40) * depth
    local[:, 16] = Rotation.from_rotvec(np.stack([-reach, 0 * t, -arm], 1)).as_matrix()
    local[:, 17] = Rotation.from_rotvec(np.stack([-reach, 0 * t, arm], 1)).as_matrix()
    local[:, 18] = Rotation.from_rotvec(
        np.outer(-np.radians(rng.uniform(20, 60)) * np.ones(n), [0, 1.0, 0])
    ).as_matrix()
    local[:, 19] = Rotation.from_rotvec(np.outer(np.radians(rng.uniform(20, 60)) * np.ones(n), [0, 1.0, 0])).as_matrix()
    # flat feet: the ankle undoes the chain above it (a lifted foot points its toes down a little)
    pos, glob = fk(body, local, np.zeros((n, 3)))
    for side, ankle in enumerate(_LEG["ankle"]):
        knee = _LEG["knee"][side]
        toes_down = rot_x(np.radians(12.0) * (lift[:, side] > 0) * (lift[:, side] / max(lift[:, side].max(), 1e-9)))
        local[:, ankle] = np.swapaxes(glob[:, knee], 1, 2) @ root @ toes_down
    return local


def _lift_angle(body: Body, height_m: float, yaw: float, rng_state: int) -> float:
    """Hip-lift angle [rad] raising a foot's lowest sole point ``height_m`` above the standing one."""
    lo, hi = 0.0, 0.8
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lift = np.array([[0.0, 0.0], [mid, 0.0]])
        local = _local_rotations(body, np.zeros(2), np.zeros(2), lift, yaw, np.random.default_rng(rng_state))
        pos, rot = fk(body, local, np.zeros((2, 3)))
        rise = sole_points(body, pos, rot, 7)[1, :, 2].min() - sole_points(body, pos, rot, 7)[0, :, 2].min()
        lo, hi = (mid, hi) if rise < height_m else (lo, mid)
    return 0.5 * (lo + hi)


def make_clip(kind: str, rng: np.random.Generator) -> dict:
    """A clean clip in the world (Z up, floor z = 0) with its ground truth."""
    body = make_body(rng)
    dur = rng.uniform(5.0, 8.0)
    t = np.arange(int(dur * FPS)) / FPS
    n = len(t)
    yaw = rng.uniform(-np.pi, np.pi)
    depth, lift = np.zeros(n), np.zeros((n, 2))
    squats, lifts = [], []
    if "squat" in kind:
        a = rng.uniform(0.5, 1.2)
        for _ in range(2):
            ev = (a, rng.uniform(0.8, 1.4), rng.uniform(0.3, 1.0), rng.uniform(0.8, 1.4))
            if a + sum(ev[1:]) < dur - 0.3:
                squats.append(ev)
            a += sum(ev[1:]) + rng.uniform(0.3, 1.0)
        depth = rng.uniform(0.85, 1.0) * _smooth_steps(t, squats)
    if "foot_lift" in kind:  # lifts only while standing (never during a squat)
        a = rng.uniform(0.4, 1.0)
        seed = int(rng.integers(1 << 30))
        while a < dur - 1.2:
            side, h = int(rng.integers(2)), rng.uniform(0.02, 0.05)
            ev = (a, rng.uniform(0.2, 0.4), rng.uniform(0.3, 1.0), rng.uniform(0.2, 0.4))
            span = (t >= a - 0.1) & (t <= a + sum(ev[1:]) + 0.1)
            if depth[span].max() > 0:
                a += 0.1
                continue
            lift[:, side] = np.maximum(lift[:, side], _lift_angle(body, h, yaw, seed) * _smooth_steps(t, [ev]))
            lifts.append({"side": side, "height_m": h, "start_s": ev[0], "end_s": ev[0] + sum(ev[1:])})
            a += sum(ev[1:]) + rng.uniform(0.5, 1.5)
    local = _local_rotations(body, t, depth, lift, yaw, rng)
    pos, rot = fk(body, local, np.zeros((n, 3)))
    heading = Rotation.from_rotvec([0, 0, yaw]).as_matrix()
    feet_xy = np.stack([heading @ [0.1, 0, 0]] * 2)
    feet_xy[1, :2] += (pos[0, 8] - pos[0, 7])[:2]  # the right foot where the first (standing) frame has it
    anchor = np.where(lift[:, 0] > 0, 1, 0)  # the foot that stays down
    root = np.zeros((n, 3))
    for i in range(n):
        a = anchor[i]
        sp = sole_points(body, pos[i : i + 1], rot[i : i + 1], _LEG["ankle"][a])[0]
        shift = np.r_[feet_xy[a][:2] - pos[i, _LEG["ankle"][a], :2], -sp[:, 2].min()]
        root[i] = shift
    pos, rot = fk(body, local, root)
    planted = lift <= 0
    upright = depth < 0.05
    # the object: a box on the floor in front (picked up in the first squat, put down in the second), or held
    name = _OBJECTS[int(rng.integers(len(_OBJECTS)))]
    size = np.array([rng.uniform(0.25, 0.5), rng.uniform(0.2, 0.4), rng.uniform(0.18, 0.35)])
    mesh = trimesh.creation.box(extents=size)
    wrists = 0.5 * (pos[:, 20] + pos[:, 21])
    obj_rot = np.tile(heading @ Rotation.from_rotvec([0, 0, rng.uniform(-0.5, 0.5)]).as_matrix(), (n, 1, 1))
    obj_t = np.zeros((n, 3))
    held = np.zeros(n, bool)
    if squats:
        pick = int(np.argmax(depth * (t < squats[0][0] + sum(squats[0][1:]))))
        place = int(np.argmax(depth * (t > squats[0][0] + sum(squats[0][1:])))) if len(squats) > 1 else n
        held[pick:place] = True
        rest = np.r_[wrists[pick, :2], size[2] / 2]
        off = rest - wrists[pick]
        obj_t[:] = rest
        obj_t[held] = wrists[held] + off
        if place < n:
            obj_t[place:] = wrists[place] + off
    elif rng.random() < 0.5:
        held[:] = True
        obj_t[:] = wrists + heading @ [0, -0.12, 0.05]
    else:
        obj_t[:] = np.r_[(heading @ [rng.uniform(-0.6, 0.6), -rng.uniform(0.5, 0.9), 0])[:2], size[2] / 2]
    return {
        "kind": kind,
        "body": body,
        "t": t,
        "local": local,
        "root": root,
        "pos": pos,
        "rot": rot,
        "planted": planted,
        "upright": upright,
        "lifts": lifts,
        "obj_name": name,
        "mesh": mesh,
        "obj_rot": obj_rot,
        "obj_t": obj_t,
        "held": held,
    }


def random_camera(rng: np.random.Generator, target: np.ndarray) -> np.ndarray:
    """camera_from_world (4, 4), OpenCV axes: 2-4 m from ``target``, 0.6-1.8 m high, pitch 0-35 deg down,
    roll within +-10 deg."""
    phi = rng.uniform(-np.pi, np.pi)
    dist, height = rng.uniform(2.0, 4.0), rng.uniform(0.6, 1.8)
    centre = np.r_[target[:2] + dist * np.array([np.cos(phi), np.sin(phi)]), height]
    fwd = np.r_[-np.cos(phi), -np.sin(phi), 0.0]
    right = np.cross(fwd, [0, 0, 1.0])
    pitch, roll = np.radians(rng.uniform(0, 35)), np.radians(rng.uniform(-10, 10))
    z = np.cos(pitch) * fwd - np.sin(pitch) * np.array([0, 0, 1.0])
    y = np.cross(z, right)
    x2, y2 = np.cos(roll) * right + np.sin(roll) * y, -np.sin(roll) * right + np.cos(roll) * y
    world_from_cam = np.eye(4)
    world_from_cam[:3, :3], world_from_cam[:3, 3] = np.stack([x2, y2, z], 1), centre
    return np.linalg.inv(world_from_cam)


def _smooth_noise(rng: np.random.Generator, shape: tuple, sd: float, corr_s: float) -> np.ndarray:
    """Gaussian-filtered white noise along axis 0 with standard deviation ``sd`` and correlation ``corr_s``."""
    n = shape[0]
    k = max(1, int(corr_s * FPS))
    kernel = np.exp(-0.5 * (np.arange(-3 * k, 3 * k + 1) / k) ** 2)
    kernel /= np.sqrt((kernel**2).sum())
    white = rng.normal(size=(n + len(kernel) - 1,) + shape[1:])
    return sd * np.apply_along_axis(lambda v: np.convolve(v, kernel, mode="valid"), 0, white)


def to_camera(clip: dict, cam_from_world: np.ndarray, rng: np.random.Generator | None) -> dict:
    """SMPL-H parameters and object pose in the camera frame; with ``rng`` VisTracker-like noise is added."""
    rot_cw, t_cw = cam_from_world[:3, :3], cam_from_world[:3, 3]
    local = clip["local"].copy()
    n = len(local)
    local[:, 0] = rot_cw @ local[:, 0]
    pelvis = clip["root"] @ rot_cw.T + t_cw
    obj_rot = rot_cw @ clip["obj_rot"]
    obj_t = clip["obj_t"] @ rot_cw.T + t_cw
    if rng is not None:
        body_noise = _smooth_noise(rng, (n, 22, 3), np.radians(1.5), 0.15) + rng.normal(
            scale=np.radians(0.5), size=(n, 22, 3)
        )
        local[:, :22] = local[:, :22] @ Rotation.from_rotvec(body_noise.reshape(-1, 3)).as_matrix().reshape(n, 22, 3, 3)
        ray = pelvis / np.linalg.norm(pelvis, axis=1, keepdims=True)
        pelvis = (
            pelvis
            + rng.normal(scale=0.008, size=(n, 3))
            + _smooth_noise(rng, (n, 3), 0.01, 0.2)
            + ray * _smooth_noise(rng, (n, 1), 0.03, 1.0)
        )
        obj_noise = _smooth_noise(rng, (n, 3), np.radians(4.0), 0.2) + rng.normal(scale=np.radians(2.0), size=(n, 3))
        obj_rot = obj_rot @ Rotation.from_rotvec(obj_noise).as_matrix()
        oray = obj_t / np.linalg.norm(obj_t, axis=1, keepdims=True)
        obj_t = obj_t + rng.normal(scale=0.01, size=(n, 3)) + oray * _smooth_noise(rng, (n, 1), 0.03, 1.0)
    pose = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_rotvec().reshape(n, 156)
    return {"poses": pose, "trans": pelvis - clip["body"].pelvis_rest_m, "obj_rot": obj_rot, "obj_t": obj_t}


def _frame_names(t: np.ndarray) -> np.ndarray:
    return np.array([f"t{x:08.3f}" for x in t])


def write_behave_dir(root: Path, name: str, clip: dict, cam: dict, keep: np.ndarray, betas: np.ndarray) -> Path:
    """``root/<name>/{smpl_fit_all.npz, object_fit_all.npz, info.json}`` (frames not in ``keep`` left out)."""
    d = root / name
    d.mkdir(parents=True, exist_ok=True)
    names = _frame_names(clip["t"][keep] + 1.0)
    k = int(keep.sum())
    np.savez(
        d / "smpl_fit_all.npz",
        poses=cam["poses"][keep].astype(np.float32),
        betas=np.tile(betas, (k, 1)).astype(np.float32),
        trans=cam["trans"][keep].astype(np.float32),
        gender=np.array("male"),
        frame_times=names,
    )
    np.savez(
        d / "object_fit_all.npz",
        angles=Rotation.from_matrix(cam["obj_rot"][keep]).as_rotvec().astype(np.float32),
        trans=cam["obj_t"][keep].astype(np.float32),
        frame_times=names,
    )
    (d / "info.json").write_text(json.dumps({"cat": clip["obj_name"], "gender": "male"}))
    return d


def write_vistracker_pkl(root: Path, name: str, clip: dict, cam: dict, keep: np.ndarray, betas: np.ndarray) -> Path:
    """``root/recon_indep/<name>_k1.pkl``; frames not in ``keep`` have ``recon_exist`` False and NaN values."""
    n = len(keep)
    nan = np.where(keep[:, None], 1.0, np.nan)
    data = {
        "poses": (cam["poses"] * nan).astype(np.float32),
        "betas": np.tile(betas, (n, 1)).astype(np.float32),
        "trans": (cam["trans"] * nan).astype(np.float32),
        "root_joints": ((cam["trans"] + clip["body"].pelvis_rest_m) * nan).astype(np.float32),
        "obj_angles": np.swapaxes(cam["obj_rot"], 1, 2).astype(np.float32) * nan[:, :, None].astype(np.float32),
        "obj_trans": (cam["obj_t"] * nan).astype(np.float32),
        "obj_scales": np.ones(n, np.float32),
        "recon_exist": keep.copy(),
        "frames": _frame_names(clip["t"] + 1.0),
        "gender": "male",
        "obj_name": clip["obj_name"],
    }
    path = root / "recon_indep" / f"{name}_k1.pkl"
    path.parent.mkdir(parents=True, exist_ok=True)
    joblib.dump(data, path)
    return path


def write_corpus(out: Path, count: int, seed: int = 0, clean: bool = True) -> list[dict]:
    """Write ``count`` clips (kinds in turn, BEHAVE folders and VisTracker pickles alternating) under
    ``out/noisy`` (and ``out/clean`` without noise or drops); returns one record per clip with its paths
    and ground truth (also in ``out/truth.json``)."""
    out = Path(out)
    records = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        kind = KINDS[i % len(KINDS)]
        clip = make_clip(kind, rng)
        cam_from_world = random_camera(rng, clip["root"].mean(axis=0))
        betas = rng.normal(size=10)
        name = f"Date{1 + i % 7:02d}_Sub{i:03d}_{clip['obj_name']}_{kind}"
        n = len(clip["t"])
        keep = np.ones(n, bool)
        keep[rng.choice(np.arange(1, n), size=max(1, round(0.02 * n)), replace=False)] = False
        fmt = "behave" if i % 2 == 0 else "vistracker"
        writer = write_behave_dir if fmt == "behave" else write_vistracker_pkl
        rec = {
            "name": name,
            "kind": kind,
            "format": fmt,
            "camera_from_world": cam_from_world.tolist(),
            "scale": clip["body"].scale,
            "num_frames": n,
            "dropped": int((~keep).sum()),
            "lifts": clip["lifts"],
            "planted": clip["planted"].astype(int).tolist(),
            "upright": clip["upright"].astype(int).tolist(),
            "held": clip["held"].astype(int).tolist(),
        }
        for variant, noise_rng, mask in (("noisy", rng, keep), ("clean", None, np.ones(n, bool)))[: 2 if clean else 1]:
            root = out / variant / f"clip{i:03d}"  # one folder per clip: its own box template
            clip["mesh"].export(_template_path(root, clip["obj_name"]))
            rec[variant] = str(writer(root, name, clip, to_camera(clip, cam_from_world, noise_rng), mask, betas))
        records.append(rec)
    (out / "truth.json").write_text(json.dumps(records))
    return records


def _template_path(root: Path, name: str) -> Path:
    p = root / "objects" / name / f"{name}_f1000.ply"
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _foot_box_corners(skel: Skeleton) -> list[tuple[int, np.ndarray]]:
    """(body, (8, 3) local corners) of the built-in skeleton's four foot boxes (what the simulated feet are)."""
    from repho_ros.body.geometry import build_shapes

    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return [
        (s.body, np.asarray(s.p0) + signs * np.asarray(s.size))
        for s in build_shapes(skel)
        if s.kind == "box" and s.body in (7, 8, 10, 11)
    ]


def lowest_foot_z(seq, frame: int, skel: Skeleton | None = None) -> float:
    """Lowest foot-box corner height [m] of the built-in skeleton at ``frame`` of a world sequence."""
    skel = skel or Skeleton.mean_shape()
    pos, rot = skel.forward_kinematics(seq.human.pose_aa[frame : frame + 1], seq.human.trans_m[frame : frame + 1])
    return float(min((rot[0, b] @ c.T + pos[0, b, :, None])[2].min() for b, c in _foot_box_corners(skel)))


def convention_floor_m(clean_world_seq, planted: np.ndarray, upright: np.ndarray) -> float:
    """Height in the true world [m] of the built-in skeleton's lowest planted sole point, median over the
    upright frames: where the project's floor convention puts the floor for this subject (whose legs
    differ from the built-in ones)."""
    skel = Skeleton.mean_shape()
    pos, rot = skel.forward_kinematics(clean_world_seq.human.pose_aa, clean_world_seq.human.trans_m)
    low = np.full(len(pos), np.inf)
    for side, bodies in enumerate(((7, 10), (8, 11))):
        for b, c in _foot_box_corners(skel):
            if b in bodies:
                z = (rot[:, b] @ c.T + pos[:, b, :, None])[:, 2].min(axis=1)
                low = np.minimum(low, np.where(planted[:, side], z, np.inf))
    return float(np.median(low[upright & np.isfinite(low)]))


def evaluate_clip(rec: dict, variant: str = "noisy") -> dict:
    """Up error [deg], floor error [m] (against :func:`convention_floor_m`), the convention floor's offset
    from the true floor [m], and the lowest foot point at the first valid frame [m] of one corpus clip
    loaded the way ``repho refine`` loads it."""
    import warnings

    from repho_ros.formats import load_any

    cam = np.array(rec["camera_from_world"])
    world_from_cam = np.linalg.inv(cam)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        seq = load_any(rec[variant])
    info = seq.meta["world_frame"]
    up_est, floor_est = np.array(info["up_in_source"]), float(info["floor_height_m"])
    up_true = cam[:3, :3] @ [0.0, 0.0, 1.0]
    up_err = float(np.degrees(np.arccos(np.clip(up_est @ up_true / np.linalg.norm(up_est), -1, 1))))
    clean = load_any(rec["clean"], world_from_source=world_from_cam)
    ref = convention_floor_m(clean, np.array(rec["planted"], bool), np.array(rec["upright"], bool))
    # the estimated floor below the person's mean pelvis, in the true world
    src = load_any(rec[variant], world_from_source=np.eye(4))
    valid = np.asarray(src.valid, bool)
    p = (src.human.trans_m[valid] + Skeleton.mean_shape().pelvis_rest_m).mean(axis=0)
    q = p - (up_est @ p - floor_est) * up_est
    floor_err = float((world_from_cam[:3, :3] @ q + world_from_cam[:3, 3])[2] - ref)
    first = int(np.flatnonzero(np.asarray(seq.valid, bool))[0])
    return {
        "name": rec["name"],
        "kind": rec["kind"],
        "format": rec["format"],
        "up_err_deg": up_err,
        "floor_err_m": floor_err,
        "convention_offset_m": ref,
        "first_foot_z_m": lowest_foot_z(seq, first),
        "confidence": info.get("confidence", float("nan")),
        "warned": sum("world_frame" in str(w.message) for w in caught),
    }


def refinement_end_feet_z(rec: dict, variant: str = "noisy") -> tuple[float, float]:
    """Lowest foot point [m] of the simulated reference the Refiner builds from one corpus clip, at its
    first valid frame (where the forward policy starts) and its last (the backward one)."""
    import warnings

    from repho_ros.formats import load_any
    from repho_ros.sim import Reference, SimConfig, build_model_for
    from repho_ros.sim.grounding import lowest_foot_z as sim_lowest_foot_z

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = load_any(rec[variant])
    hoi = build_model_for(seq, SimConfig(preset="body"))
    ref = Reference.from_sequence(seq, hoi)
    ids = np.flatnonzero(np.asarray(seq.valid, bool))
    return sim_lowest_foot_z(hoi, ref.qpos[ids[0]]), sim_lowest_foot_z(hoi, ref.qpos[ids[-1]])
