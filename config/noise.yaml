# Calibrated defaults of the VisTracker-like noise model (repho_ros.synth.NoiseConfig), for
#   repho synth --kind KIND --seed N --out DIR --noise-config config/noise.yaml
# These equal NoiseConfig()'s defaults (test/test_calibration.py checks it); copy and edit to vary
# the noise. Regenerate the calibration table with: .venv/bin/python bench/calibrate_noise.py
/synth:
  ros__parameters:
    noise:
      # human: correlated joint / global-orientation rotation jitter and root jitter
      joint_rot_std_rad: 0.025
      finger_rot_std_rad: 0.1
      global_orient_std_rad: 0.03
      rot_cutoff_hz: 2.0
      root_jitter_m: 0.008
      root_cutoff_hz: 3.0
      # monocular depth ambiguity along the camera rays: whole scene, plus the object alone
      # (the object's share damped while a hand holds it in the ground truth)
      depth_drift_m: 0.02
      obj_depth_drift_m: 0.14
      depth_cutoff_hz: 0.5
      obj_depth_touch_factor: 0.5
      # object pose jitter, and a slow orientation drift
      obj_trans_jitter_m: 0.008
      obj_rot_jitter_rad: 0.12
      obj_cutoff_hz: 4.0
      obj_rot_drift_rad: 0.5
      obj_rot_drift_cutoff_hz: 0.5
      # occlusions: the object freezes or drifts away from the person, then recovers
      occlusion_rate_hz: 0.8
      occlusion_duration_s: [0.4, 1.0]
      occlusion_freeze_prob: 0.4
      occlusion_drift_mps: 0.3
      occlusion_spin_radps: 1.6
      occlusion_recover_s: 0.2
      # the object offset from the hands while they touch it in the ground truth (off: arm_miss instead)
      hand_offset_m: 0.0
      hand_offset_cutoff_hz: 2.0
      # arm reach error: the touching hands miss the object's surface, mostly outward
      arm_miss_m: 0.055
      arm_miss_std_m: 0.025
      arm_miss_cutoff_hz: 1.0
      # resting object sinking into / floating above the floor
      floor_offset_m: 0.02
      floor_cutoff_hz: 0.3
      # dropped frames (marked invalid, holding the last valid values)
      dropout_rate: 0.03
      dropout_mean_frames: 3.0
      # reconstruction failure events (repho_ros/synth/events.py, docs/SYNTH.md): off here (rate 0); the
      # hard profile (NoiseConfig.hard(), `repho synth --noise-profile hard`) sets the four rates. A file
      # given with --noise-config replaces the profile's value of every field it sets, rates included
      flip_rate_hz: 0.0
      flip_duration_s: [0.3, 1.0]
      flip_jump_rad: 1.0
      flip_jump_m: 0.05
      flip_symmetry_tol: 0.02
      held_drift_rate_hz: 0.0
      held_drift_m: [0.10, 0.20]
      held_drift_duration_s: [1.0, 2.0]
      held_drift_ramp_s: 0.25
      depth_jump_rate_hz: 0.0
      depth_jump_m: [0.10, 0.20]
      depth_jump_duration_s: [0.5, 1.5]
      missing_rate_hz: 0.0
      missing_duration_s: [0.3, 1.0]
