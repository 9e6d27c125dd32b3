"""A VisTracker-like noise model: turn a clean sequence into a plausible monocular reconstruction.

Effects (each off when its magnitude is 0; a config with every magnitude 0 returns the input's
values unchanged):

- temporally correlated jitter of the joint rotations (body, fingers, global orientation) and of
  the root translation (low-pass filtered Gaussian noise);
- a low-frequency depth drift of the whole scene along the camera ray (monocular depth ambiguity),
  plus an extra one for the object alone, damped while a hand holds the object in the ground truth
  (contact terms of a method like VisTracker tie a held object's depth to the hands);
- object pose jitter, plus a slow orientation drift about the object's centre (monocular object
  orientation is ambiguous, worst for near-symmetric shapes and under hand occlusion);
- occlusion segments where the object freezes or drifts and spins away (it floats, contact is
  lost), then recovers;
- hand-object offsets: the object moves off the hands while they touch it in the ground truth (off
  by default: with both hands on the sides of a box, a rigid object offset pushes one hand in as it
  pulls the other off, so contact is hardly ever lost);
- arm reach error while a hand touches the object in the ground truth: elbow and shoulder re-aim the
  arm so the hand misses the object's surface, mostly outward along the surface normal (monocular
  methods misjudge the wrists' depth and the arms' spread; VisTracker's hands touch in only about
  half of the GT contact frames); a correlated part shared by both hands sometimes sends the hands
  into the object instead;
- the object sinking into / floating above the floor while it rests there;
- dropped frames: marked invalid, holding the last valid values;
- reconstruction failure events (``events.py``, off by default; :meth:`NoiseConfig.hard` turns them on):
  the object's pose flips (180 deg for a symmetric object) while a hand occludes it, a held object
  drifts 10-20 cm away from the hands, the person's depth jumps, runs of frames go missing.

The camera is ``gt.meta["camera_from_world"]`` when present (the generator stores one), else one is
drawn from ``rng`` and stored in the output's meta.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho_ros.body.skeleton import LEFT_HAND, PARENTS, RIGHT_HAND, Skeleton
from repho_ros.config import doc_field
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, hold_invalid_frames
from repho_ros.errors import InputError
from repho_ros.synth.camera import CameraConfig, camera_centre, make_camera
from repho_ros.synth.contacts import CONTACT_THRESHOLD_M, hand_object_distance, object_lowest_z, object_sdf
from repho_ros.synth.events import EVENT_RATES, apply_events, check_events

NOISE_TAG = "repho-noise-1"


@dataclass
class NoiseConfig:
    """Magnitudes of the noise effects (0 switches an effect off).

    The defaults are calibrated against VisTracker's row of the paper's Table 1 over the synthetic
    suite (``bench/calibrate_noise.py``; the same values are in ``config/noise.yaml``).
    """

    joint_rot_std_rad: float = doc_field(0.025, "std of the correlated body-joint rotation jitter [rad]")
    finger_rot_std_rad: float = doc_field(0.1, "std of the correlated finger-joint rotation jitter [rad]")
    global_orient_std_rad: float = doc_field(0.03, "std of the correlated global-orientation jitter [rad]")
    rot_cutoff_hz: float = doc_field(2.0, "low-pass cutoff of the rotation jitter [Hz]")
    root_jitter_m: float = doc_field(0.008, "std of the correlated root translation jitter [m]")
    root_cutoff_hz: float = doc_field(3.0, "low-pass cutoff of the root jitter [Hz]")
    depth_drift_m: float = doc_field(0.02, "std of the scene's depth drift along the camera ray [m]")
    obj_depth_drift_m: float = doc_field(0.14, "std of the object's extra depth drift along its camera ray [m]")
    depth_cutoff_hz: float = doc_field(0.5, "low-pass cutoff of the depth drifts [Hz]")
    obj_depth_touch_factor: float = doc_field(
        0.5,
        "fraction of the object's extra depth drift left while a hand touches it in the ground truth "
        "(contact terms tie a held object's depth to the hands) [-]",
    )
    obj_trans_jitter_m: float = doc_field(0.008, "std of the correlated object translation jitter [m]")
    obj_rot_jitter_rad: float = doc_field(0.12, "std of the correlated object rotation jitter [rad]")
    obj_cutoff_hz: float = doc_field(4.0, "low-pass cutoff of the object jitter [Hz]")
    obj_rot_drift_rad: float = doc_field(0.5, "std of the slow object orientation drift about its centre [rad]")
    obj_rot_drift_cutoff_hz: float = doc_field(0.5, "low-pass cutoff of the object orientation drift [Hz]")
    occlusion_rate_hz: float = doc_field(0.8, "expected occlusion segments per second [1/s]")
    occlusion_duration_s: tuple = doc_field((0.4, 1.0), "range of an occlusion's length [s]")
    occlusion_freeze_prob: float = doc_field(0.4, "chance an occluded object freezes (else it drifts)")
    occlusion_drift_mps: float = doc_field(0.3, "speed of an occluded object's drift [m/s]")
    occlusion_spin_radps: float = doc_field(1.6, "spin rate of an occluded object's drift [rad/s]")
    occlusion_recover_s: float = doc_field(0.2, "time to blend back to tracking after an occlusion [s]")
    hand_offset_m: float = doc_field(0.0, "std of the object's offset from the hands while they touch it [m]")
    hand_offset_cutoff_hz: float = doc_field(2.0, "low-pass cutoff of the hand-object offset [Hz]")
    arm_miss_m: float = doc_field(
        0.055,
        "mean distance a touching hand is moved off the object's surface, "
        "outward along its normal, by re-aiming the arm (elbow + shoulder) [m]",
    )
    arm_miss_std_m: float = doc_field(
        0.025,
        "std of the correlated part of the arm miss, shared by both hands "
        "(negative totals push the hand into the object) [m]",
    )
    arm_miss_cutoff_hz: float = doc_field(1.0, "low-pass cutoff of the arm miss [Hz]")
    floor_offset_m: float = doc_field(0.02, "std of the resting object's sinking/floating against the floor [m]")
    floor_cutoff_hz: float = doc_field(0.3, "low-pass cutoff of the floor offset [Hz]")
    dropout_rate: float = doc_field(0.03, "chance per frame that a run of dropped frames starts")
    dropout_mean_frames: float = doc_field(3.0, "mean length of a run of dropped frames [frames]")
    # Reconstruction failure events (events.py): off by default, on in NoiseConfig.hard().
    flip_rate_hz: float = doc_field(0.0, "object pose flips per second of GT hand contact (0 = off) [1/s]")
    flip_duration_s: tuple = doc_field((0.3, 1.0), "range of a pose flip's length [s]")
    flip_jump_rad: float = doc_field(1.0, "turn of an object without a 180 deg symmetry in a pose flip [rad]")
    flip_jump_m: float = doc_field(0.05, "shift of an object without a 180 deg symmetry in a pose flip [m]")
    flip_symmetry_tol: float = doc_field(
        0.02, "a 180 deg turn is a symmetry when every vertex lands this close to the surface [x largest extent]"
    )
    held_drift_rate_hz: float = doc_field(0.0, "held-object drifts per second of GT holding (0 = off) [1/s]")
    held_drift_m: tuple = doc_field((0.10, 0.20), "range of a held object's drift away from the person [m]")
    held_drift_duration_s: tuple = doc_field((1.0, 2.0), "range of a held-object drift's length [s]")
    held_drift_ramp_s: float = doc_field(0.25, "time a held-object drift takes to build up and to go back [s]")
    depth_jump_rate_hz: float = doc_field(0.0, "person depth jumps per second (0 = off) [1/s]")
    depth_jump_m: tuple = doc_field((0.10, 0.20), "range of a person depth jump along the camera ray [m]")
    depth_jump_duration_s: tuple = doc_field((0.5, 1.5), "range of a person depth jump's length [s]")
    missing_rate_hz: float = doc_field(0.0, "runs of missing frames per second (0 = off) [1/s]")
    missing_duration_s: tuple = doc_field((0.3, 1.0), "range of a run of missing frames' length [s]")
    camera: CameraConfig = doc_field(CameraConfig, "camera drawn when the input has none")

    @staticmethod
    def zero() -> NoiseConfig:
        """Every effect off."""
        return NoiseConfig(**{k: 0.0 for k in ZERO_FIELDS})

    @staticmethod
    def hard() -> NoiseConfig:
        """The calibrated defaults with the reconstruction failure events on (:data:`HARD_EVENTS`)."""
        return NoiseConfig(**HARD_EVENTS)


#: The magnitude fields (what :meth:`NoiseConfig.zero` sets to 0).
ZERO_FIELDS = (
    "joint_rot_std_rad",
    "finger_rot_std_rad",
    "global_orient_std_rad",
    "root_jitter_m",
    "depth_drift_m",
    "obj_depth_drift_m",
    "obj_trans_jitter_m",
    "obj_rot_jitter_rad",
    "obj_rot_drift_rad",
    "occlusion_rate_hz",
    "hand_offset_m",
    "arm_miss_m",
    "arm_miss_std_m",
    "floor_offset_m",
    "dropout_rate",
    *EVENT_RATES,
)

#: The rates :meth:`NoiseConfig.hard` sets (docs/SYNTH.md, "Reconstruction failure events").
HARD_EVENTS = {"flip_rate_hz": 0.25, "held_drift_rate_hz": 0.3, "depth_jump_rate_hz": 0.1, "missing_rate_hz": 0.1}
#: Named noise profiles (``repho synth --noise-profile``, ``bench/calibrate_noise.py --profile``).
PROFILES = {"default": NoiseConfig, "hard": NoiseConfig.hard}


def smooth_noise(rng: np.random.Generator, shape: tuple, std: float, cutoff_hz: float, fps: float) -> np.ndarray:
    """Gaussian noise (shape, time on axis 0) low-pass filtered at ``cutoff_hz``, with stationary std ``std``."""
    white = rng.standard_normal(shape)
    sigma = fps / (2.0 * np.pi * max(cutoff_hz, 1e-9))  # Gaussian kernel width [frames]
    if sigma < 0.5:
        return std * white
    impulse = np.zeros(int(8 * sigma) + 1)
    impulse[len(impulse) // 2] = 1.0
    gain = np.sqrt(np.sum(gaussian_filter1d(impulse, sigma, mode="constant") ** 2))
    return std * gaussian_filter1d(white, sigma, axis=0, mode="reflect") / gain


def _rays(camera_from_world: np.ndarray, points_m: np.ndarray) -> np.ndarray:
    """Unit directions (T, 3) from the camera centre to points (T, 3)."""
    d = points_m - camera_centre(camera_from_world)
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)


def _smoothed_mask(mask: np.ndarray, fps: float, width_s: float = 0.1) -> np.ndarray:
    return np.clip(gaussian_filter1d(mask.astype(float), max(width_s * fps, 1e-3), mode="nearest"), 0.0, 1.0)


def _occlusions(seq: HOISequence, cfg: NoiseConfig, rng: np.random.Generator) -> list[dict]:
    """Freeze or drift the object over random segments (in place); returns what was done."""
    t, fps = seq.num_frames, seq.fps
    count = rng.poisson(cfg.occlusion_rate_hz * t / fps)
    done = []
    for _ in range(int(count)):
        length = max(1, int(round(rng.uniform(*cfg.occlusion_duration_s) * fps)))
        start = int(rng.integers(0, max(1, t - 1)))
        stop = min(t, start + length)
        freeze = bool(rng.random() < cfg.occlusion_freeze_prob)
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        # "Drifts away": into the half-space away from the person (horizontally, root -> object) and
        # never down into the floor, so the drifting object floats and loses contact.
        if direction[:2] @ (seq.obj.trans_m[start, :2] - seq.human.trans_m[start, :2]) < 0:
            direction[:2] = -direction[:2]
        direction[2] = abs(direction[2])
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        recover = min(t, stop + int(round(cfg.occlusion_recover_s * fps)))
        rot0, trans0 = seq.obj.rot[start].copy(), seq.obj.trans_m[start].copy()
        frames = np.arange(start, recover)
        el = (np.minimum(frames, stop - 1) - start + 1) / fps  # time into the occlusion, held while recovering
        fade = np.ones(len(frames))
        tail = frames >= stop
        if tail.any():
            s = (frames[tail] - stop + 1) / max(recover - stop, 1)
            fade[tail] = 1.0 - s**2 * (3 - 2 * s)
        if freeze:
            off_t = trans0 - seq.obj.trans_m[frames]
            rel = rot0 @ np.swapaxes(seq.obj.rot[frames], -1, -2)  # world rotation taking tracked to frozen
        else:
            off_t = np.outer(el, cfg.occlusion_drift_mps * direction)
            rel = axis_angle_to_matrix(np.outer(el * cfg.occlusion_spin_radps, axis))
        rel = axis_angle_to_matrix(matrix_to_axis_angle(rel) * fade[:, None])
        seq.obj.trans_m[frames] = seq.obj.trans_m[frames] + fade[:, None] * off_t
        seq.obj.rot[frames] = rel @ seq.obj.rot[frames]
        done.append({"start": start, "stop": stop, "mode": "freeze" if freeze else "drift"})
    return done


#: (hand joints, shoulder joint) of the left and right arm.
ARMS = ((LEFT_HAND, 16), (RIGHT_HAND, 17))


def outward_normal(obj, points_m: np.ndarray, frames: np.ndarray | None = None, eps_m: float = 0.005) -> np.ndarray:
    """Unit gradients (F, 3) of the object's signed distance at one world point per frame (F, 3)
    (the object at ``frames`` (F,), all frames if None)."""
    steps = np.concatenate([np.eye(3), -np.eye(3)]) * eps_m
    sd = object_sdf(obj, points_m[:, None, :] + steps[None], frames)  # (F, 6)
    grad = sd[:, :3] - sd[:, 3:]
    return grad / np.maximum(np.linalg.norm(grad, axis=-1, keepdims=True), 1e-12)


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Smallest rotations (T, 3, 3) turning the directions of u (T, 3) onto those of v (T, 3)."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(u, v)
    sin = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(sin, np.sum(u * v, axis=-1, keepdims=True))
    return axis_angle_to_matrix(axis / np.maximum(sin, 1e-12) * angle)


def _arm_miss(out: HOISequence, gt: HOISequence, touch: np.ndarray, cfg: NoiseConfig, rng: np.random.Generator) -> None:
    """Re-aim each arm so its hand misses the object while it touches in ``gt`` (in place).

    ``touch``: (T, 2) bool [left, right], the hands' GT contact.

    The hand centre (mean of the wrist and finger joints) is moved by ``(arm_miss_m + n(t)) * normal``,
    with n a smooth noise shared by both hands and ``normal`` the object's outward surface normal at
    the GT hand centre, faded in and out with that hand's GT contact. Two-bone inverse kinematics: the
    elbow bends about its current hinge axis to give the new shoulder-to-hand distance (within reach),
    then the shoulder turns the arm onto the target; wrist and fingers keep their local rotations.
    """
    t, fps = out.num_frames, out.fps
    if not touch.any():
        return
    skel = Skeleton.mean_shape()
    pos_gt, _ = skel.forward_kinematics(gt.human.pose_aa, gt.human.trans_m)
    pos, glob = skel.forward_kinematics(out.human.pose_aa, out.human.trans_m)
    miss = cfg.arm_miss_m + smooth_noise(rng, (t,), cfg.arm_miss_std_m, cfg.arm_miss_cutoff_hz, fps)
    for side, (hand, shoulder) in enumerate(ARMS):
        weight = _smoothed_mask(touch[:, side], fps)
        f = np.flatnonzero(weight > 1e-6)  # frames the faded mask reaches (the others stay bit-identical)
        if not len(f):
            continue
        elbow, hand = shoulder + 2, list(hand)
        normal = outward_normal(gt.obj, pos_gt[f][:, hand].mean(axis=1), f)
        target = pos[f][:, hand].mean(axis=1) + (weight[f] * miss[f])[:, None] * normal
        s, e, h = pos[f, shoulder], pos[f, elbow], pos[f][:, hand].mean(axis=1)
        upper, fore = e - s, h - e
        a, b = np.linalg.norm(upper, axis=-1), np.linalg.norm(fore, axis=-1)
        reach = np.clip(np.linalg.norm(target - s, axis=-1), np.abs(a - b) + 1e-3, (a + b) * 0.999)
        cos_now = np.clip((a**2 + b**2 - np.sum((h - s) ** 2, axis=-1)) / (2 * a * b), -1.0, 1.0)
        cos_new = np.clip((a**2 + b**2 - reach**2) / (2 * a * b), -1.0, 1.0)
        hinge = np.cross(upper, fore)
        norm = np.linalg.norm(hinge, axis=-1, keepdims=True)
        bend = np.where(norm[:, 0] > 1e-6, np.arccos(cos_now) - np.arccos(cos_new), 0.0)  # straight arm: no bend
        turn_e = axis_angle_to_matrix(hinge / np.maximum(norm, 1e-12) * bend[:, None])
        h_bent = e + np.einsum("tij,tj->ti", turn_e, fore)
        turn_s = _rotation_between(h_bent - s, target - s)
        g_sh = turn_s @ glob[f, shoulder]
        parent = glob[f, PARENTS[shoulder]]
        out.human.pose_aa[f, shoulder] = matrix_to_axis_angle(np.swapaxes(parent, -1, -2) @ g_sh)
        g_el = turn_s @ turn_e @ glob[f, elbow]
        out.human.pose_aa[f, elbow] = matrix_to_axis_angle(np.swapaxes(g_sh, -1, -2) @ g_el)


def _dropouts(seq: HOISequence, cfg: NoiseConfig, rng: np.random.Generator) -> None:
    """Mark runs of frames invalid (in place)."""
    t = seq.num_frames
    starts = np.nonzero(rng.random(t) < cfg.dropout_rate)[0]
    p = 1.0 / max(cfg.dropout_mean_frames, 1.0)
    for s in starts:
        seq.valid[s : s + int(rng.geometric(p))] = False
    if not seq.valid.any():
        seq.valid[0] = True


def apply_noise(
    gt: HOISequence, cfg: NoiseConfig | None = None, rng: np.random.Generator | int | None = None
) -> HOISequence:
    """A noisy copy of ``gt`` (``gt`` is not modified).

    Args:
        gt: a clean sequence (world frame).
        cfg: magnitudes; defaults to :class:`NoiseConfig`.
        rng: a generator or an int seed (same seed, same noise).
    """
    cfg = cfg or NoiseConfig()
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    gt.validate(getattr(gt, "name", "<sequence>"))
    for key in ZERO_FIELDS:
        if not np.isfinite(getattr(cfg, key)) or getattr(cfg, key) < 0:
            raise InputError("NoiseConfig", f"magnitude must be a finite number >= 0, got {getattr(cfg, key)}", key)
    check_events(cfg)
    if not 0.0 <= cfg.obj_depth_touch_factor <= 1.0:
        raise InputError(
            "NoiseConfig", f"must be in [0, 1], got {cfg.obj_depth_touch_factor}", "obj_depth_touch_factor"
        )
    out = gt.copy()
    out.valid = np.asarray(gt.valid, bool).copy()
    t, fps = out.num_frames, out.fps
    if "camera_from_world" in gt.meta:
        cam = np.asarray(gt.meta["camera_from_world"], float)
    else:
        facing = axis_angle_to_matrix(gt.human.pose_aa[0, 0]) @ np.array([0.0, 0.0, 1.0])
        cam = make_camera(gt.human.trans_m[:, :2].mean(axis=0), facing, rng, cfg.camera)

    gt_touch = []

    def touch() -> np.ndarray:
        """(T, 2) bool [left, right]: the hand touches the object in the ground truth (computed once)."""
        if not gt_touch:
            gt_touch.append(hand_object_distance(gt) < CONTACT_THRESHOLD_M)
        return gt_touch[0]

    # Human: joint rotations (parent-relative) and root.
    stds = np.zeros(52)
    stds[0], stds[1:22], stds[22:] = cfg.global_orient_std_rad, cfg.joint_rot_std_rad, cfg.finger_rot_std_rad
    if stds.any():
        n = smooth_noise(rng, (t, 52, 3), 1.0, cfg.rot_cutoff_hz, fps) * (stds / np.sqrt(3.0))[None, :, None]
        rot = axis_angle_to_matrix(out.human.pose_aa)
        rot[:, 0] = axis_angle_to_matrix(n[:, 0]) @ rot[:, 0]
        rot[:, 1:] = rot[:, 1:] @ axis_angle_to_matrix(n[:, 1:])
        out.human.pose_aa = matrix_to_axis_angle(rot)
    if cfg.root_jitter_m > 0:
        out.human.trans_m = out.human.trans_m + smooth_noise(
            rng, (t, 3), cfg.root_jitter_m / np.sqrt(3.0), cfg.root_cutoff_hz, fps
        )
    # Depth drift along the camera rays: one for the scene, one more for the object.
    if cfg.depth_drift_m > 0 or cfg.obj_depth_drift_m > 0:
        scene = smooth_noise(rng, (t,), cfg.depth_drift_m, cfg.depth_cutoff_hz, fps)
        extra = smooth_noise(rng, (t,), cfg.obj_depth_drift_m, cfg.depth_cutoff_hz, fps)
        if cfg.obj_depth_touch_factor != 1.0 and cfg.obj_depth_drift_m > 0:
            held = _smoothed_mask(touch().any(axis=1), fps)
            extra = extra * (1.0 - (1.0 - cfg.obj_depth_touch_factor) * held)
        out.human.trans_m = out.human.trans_m + scene[:, None] * _rays(cam, gt.human.trans_m)
        out.obj.trans_m = out.obj.trans_m + (scene + extra)[:, None] * _rays(cam, gt.obj.trans_m)
    # Object jitter.
    if cfg.obj_trans_jitter_m > 0:
        out.obj.trans_m = out.obj.trans_m + smooth_noise(
            rng, (t, 3), cfg.obj_trans_jitter_m / np.sqrt(3.0), cfg.obj_cutoff_hz, fps
        )
    if cfg.obj_rot_jitter_rad > 0:
        n = smooth_noise(rng, (t, 3), cfg.obj_rot_jitter_rad / np.sqrt(3.0), cfg.obj_cutoff_hz, fps)
        out.obj.rot = axis_angle_to_matrix(n) @ out.obj.rot
    if cfg.obj_rot_drift_rad > 0:
        n = smooth_noise(rng, (t, 3), cfg.obj_rot_drift_rad / np.sqrt(3.0), cfg.obj_rot_drift_cutoff_hz, fps)
        out.obj.rot = axis_angle_to_matrix(n) @ out.obj.rot
    # Hand-object offsets where the hands touch in the ground truth.
    if cfg.hand_offset_m > 0:
        off = smooth_noise(rng, (t, 3), cfg.hand_offset_m / np.sqrt(3.0), cfg.hand_offset_cutoff_hz, fps)
        out.obj.trans_m = out.obj.trans_m + _smoothed_mask(touch().any(axis=1), fps)[:, None] * off
    # Sinking / floating while the object rests on the floor.
    if cfg.floor_offset_m > 0:
        resting = np.abs(object_lowest_z(gt)) < 0.01
        dz = smooth_noise(rng, (t,), cfg.floor_offset_m, cfg.floor_cutoff_hz, fps)
        out.obj.trans_m = out.obj.trans_m + np.outer(_smoothed_mask(resting, fps) * dz, [0.0, 0.0, 1.0])
    occl = _occlusions(out, cfg, rng) if cfg.occlusion_rate_hz > 0 else []
    if cfg.arm_miss_m > 0 or cfg.arm_miss_std_m > 0:
        _arm_miss(out, gt, touch(), cfg, rng)
    if cfg.dropout_rate > 0:
        _dropouts(out, cfg, rng)
    events = apply_events(out, gt, cam, touch, cfg, rng)
    if cfg.dropout_rate > 0 or any(e["kind"] == "missing" for e in events):
        hold_invalid_frames(out)
    out.name = f"{gt.name}_noisy"
    out.meta = dict(gt.meta)
    out.meta.update(
        {
            "noise": NOISE_TAG,
            "noise_config": asdict(cfg),
            "camera_from_world": cam.tolist(),
            "occlusions": occl,
            "events": events,
            "source": gt.name,
        }
    )
    return out.validate(out.name)
