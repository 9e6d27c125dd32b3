"""A VisTracker-like noise model: turn a clean sequence into a plausible monocular reconstruction.

Effects (each off when its magnitude is 0; a config with every magnitude 0 returns the input's
values unchanged):

- temporally correlated jitter of the joint rotations (body, fingers, global orientation) and of
  the root translation (low-pass filtered Gaussian noise);
- a low-frequency depth drift of the whole scene along the camera ray (monocular depth ambiguity),
  plus an extra one for the object alone;
- object pose jitter;
- occlusion segments where the object freezes or drifts away (it floats, contact is lost), then
  recovers;
- hand-object offsets while the hands touch the object in the ground truth (they float off or sink in);
- the object sinking into / floating above the floor while it rests there;
- dropped frames: marked invalid, holding the last valid values.

The camera is ``gt.meta["camera_from_world"]`` when present (the generator stores one), else one is
drawn from ``rng`` and stored in the output's meta.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from repho_ros.config import doc_field
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, hold_invalid_frames
from repho_ros.errors import InputError
from repho_ros.synth.camera import CameraConfig, camera_centre, make_camera
from repho_ros.synth.contacts import hand_object_distance, object_lowest_z

NOISE_TAG = "repho-noise-1"


@dataclass
class NoiseConfig:
    """Magnitudes of the noise effects (0 switches an effect off).

    The defaults are calibrated against VisTracker's row of the paper's Table 1 over the synthetic
    suite (``bench/calibrate_noise.py``; the same values are in ``config/noise.yaml``).
    """

    joint_rot_std_rad: float = doc_field(0.03, "std of the correlated body-joint rotation jitter [rad]")
    finger_rot_std_rad: float = doc_field(0.1, "std of the correlated finger-joint rotation jitter [rad]")
    global_orient_std_rad: float = doc_field(0.03, "std of the correlated global-orientation jitter [rad]")
    rot_cutoff_hz: float = doc_field(2.0, "low-pass cutoff of the rotation jitter [Hz]")
    root_jitter_m: float = doc_field(0.008, "std of the correlated root translation jitter [m]")
    root_cutoff_hz: float = doc_field(3.0, "low-pass cutoff of the root jitter [Hz]")
    depth_drift_m: float = doc_field(0.02, "std of the scene's depth drift along the camera ray [m]")
    obj_depth_drift_m: float = doc_field(0.12, "std of the object's extra depth drift along its camera ray [m]")
    depth_cutoff_hz: float = doc_field(0.5, "low-pass cutoff of the depth drifts [Hz]")
    obj_trans_jitter_m: float = doc_field(0.012, "std of the correlated object translation jitter [m]")
    obj_rot_jitter_rad: float = doc_field(0.12, "std of the correlated object rotation jitter [rad]")
    obj_cutoff_hz: float = doc_field(4.0, "low-pass cutoff of the object jitter [Hz]")
    occlusion_rate_hz: float = doc_field(0.8, "expected occlusion segments per second [1/s]")
    occlusion_duration_s: tuple = doc_field((0.4, 1.0), "range of an occlusion's length [s]")
    occlusion_freeze_prob: float = doc_field(0.4, "chance an occluded object freezes (else it drifts)")
    occlusion_drift_mps: float = doc_field(0.6, "speed of an occluded object's drift [m/s]")
    occlusion_spin_radps: float = doc_field(0.8, "spin rate of an occluded object's drift [rad/s]")
    occlusion_recover_s: float = doc_field(0.2, "time to blend back to tracking after an occlusion [s]")
    hand_offset_m: float = doc_field(0.07, "std of the object's offset from the hands while they touch it [m]")
    hand_offset_cutoff_hz: float = doc_field(2.0, "low-pass cutoff of the hand-object offset [Hz]")
    floor_offset_m: float = doc_field(0.02, "std of the resting object's sinking/floating against the floor [m]")
    floor_cutoff_hz: float = doc_field(0.3, "low-pass cutoff of the floor offset [Hz]")
    dropout_rate: float = doc_field(0.03, "chance per frame that a run of dropped frames starts")
    dropout_mean_frames: float = doc_field(3.0, "mean length of a run of dropped frames [frames]")
    camera: CameraConfig = doc_field(CameraConfig, "camera drawn when the input has none")

    @staticmethod
    def zero() -> "NoiseConfig":
        """Every effect off."""
        return NoiseConfig(**{k: 0.0 for k in ZERO_FIELDS})


#: The magnitude fields (what :meth:`NoiseConfig.zero` sets to 0).
ZERO_FIELDS = ("joint_rot_std_rad", "finger_rot_std_rad", "global_orient_std_rad", "root_jitter_m", "depth_drift_m",
               "obj_depth_drift_m", "obj_trans_jitter_m", "obj_rot_jitter_rad", "occlusion_rate_hz",
               "hand_offset_m", "floor_offset_m", "dropout_rate")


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


def _dropouts(seq: HOISequence, cfg: NoiseConfig, rng: np.random.Generator) -> None:
    """Mark runs of frames invalid (in place)."""
    t = seq.num_frames
    starts = np.nonzero(rng.random(t) < cfg.dropout_rate)[0]
    p = 1.0 / max(cfg.dropout_mean_frames, 1.0)
    for s in starts:
        seq.valid[s:s + int(rng.geometric(p))] = False
    if not seq.valid.any():
        seq.valid[0] = True


def apply_noise(gt: HOISequence, cfg: NoiseConfig | None = None,
                rng: np.random.Generator | int | None = None) -> HOISequence:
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
    out = gt.copy()
    out.valid = np.asarray(gt.valid, bool).copy()
    t, fps = out.num_frames, out.fps
    if "camera_from_world" in gt.meta:
        cam = np.asarray(gt.meta["camera_from_world"], float)
    else:
        facing = (axis_angle_to_matrix(gt.human.pose_aa[0, 0]) @ np.array([0.0, 0.0, 1.0]))
        cam = make_camera(gt.human.trans_m[:, :2].mean(axis=0), facing, rng, cfg.camera)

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
        out.human.trans_m = out.human.trans_m + smooth_noise(rng, (t, 3), cfg.root_jitter_m / np.sqrt(3.0),
                                                             cfg.root_cutoff_hz, fps)
    # Depth drift along the camera rays: one for the scene, one more for the object.
    if cfg.depth_drift_m > 0 or cfg.obj_depth_drift_m > 0:
        scene = smooth_noise(rng, (t,), cfg.depth_drift_m, cfg.depth_cutoff_hz, fps)
        extra = smooth_noise(rng, (t,), cfg.obj_depth_drift_m, cfg.depth_cutoff_hz, fps)
        out.human.trans_m = out.human.trans_m + scene[:, None] * _rays(cam, gt.human.trans_m)
        out.obj.trans_m = out.obj.trans_m + (scene + extra)[:, None] * _rays(cam, gt.obj.trans_m)
    # Object jitter.
    if cfg.obj_trans_jitter_m > 0:
        out.obj.trans_m = out.obj.trans_m + smooth_noise(rng, (t, 3), cfg.obj_trans_jitter_m / np.sqrt(3.0),
                                                         cfg.obj_cutoff_hz, fps)
    if cfg.obj_rot_jitter_rad > 0:
        n = smooth_noise(rng, (t, 3), cfg.obj_rot_jitter_rad / np.sqrt(3.0), cfg.obj_cutoff_hz, fps)
        out.obj.rot = axis_angle_to_matrix(n) @ out.obj.rot
    # Hand-object offsets where the hands touch in the ground truth.
    if cfg.hand_offset_m > 0:
        touch = (hand_object_distance(gt) < 0.01).any(axis=1)
        off = smooth_noise(rng, (t, 3), cfg.hand_offset_m / np.sqrt(3.0), cfg.hand_offset_cutoff_hz, fps)
        out.obj.trans_m = out.obj.trans_m + _smoothed_mask(touch, fps)[:, None] * off
    # Sinking / floating while the object rests on the floor.
    if cfg.floor_offset_m > 0:
        resting = np.abs(object_lowest_z(gt)) < 0.01
        dz = smooth_noise(rng, (t,), cfg.floor_offset_m, cfg.floor_cutoff_hz, fps)
        out.obj.trans_m = out.obj.trans_m + np.outer(_smoothed_mask(resting, fps) * dz, [0.0, 0.0, 1.0])
    occl = _occlusions(out, cfg, rng) if cfg.occlusion_rate_hz > 0 else []
    if cfg.dropout_rate > 0:
        _dropouts(out, cfg, rng)
        hold_invalid_frames(out)
    out.name = f"{gt.name}_noisy"
    out.meta = dict(gt.meta)
    out.meta.update({"noise": NOISE_TAG, "noise_config": asdict(cfg), "camera_from_world": cam.tolist(),
                     "occlusions": occl, "source": gt.name})
    return out.validate(out.name)
