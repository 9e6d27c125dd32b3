"""Settings of the adaptive buffer (``adaptive.py``) and its kinematic updates (``slots.py``, ``targets.py``)."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field

UPDATE_MODES = ("off", "init", "init_target")
FAVOURED = ("reliable", "failing")


@dataclass
class BufferConfig:
    """Adaptive sampling and kinematic-update settings (Table 3 switches included)."""

    adaptive_sampling: bool = doc_field(True, "after Traverse RSI, favour frames with long rollouts (False: uniform)")
    traverse_passes: int = doc_field(2, "Traverse RSI passes: each frame is a start this many times first")
    floor: float = doc_field(0.1, "share of the start distribution kept uniform, so no frame starves")
    sharpness: float = doc_field(2.0, "exponent on the normalised rollout length in the adaptive weights")
    favour: str = doc_field(
        "reliable",
        "frames adaptive sampling favours: reliable (the paper: weights rho^sharpness, frames whose rollouts "
        "run long) | failing (weights (1 - rho)^sharpness, frames whose rollouts end early: a hard-frame "
        "curriculum, best with a reliability_horizon_steps so that rho measures the next seconds only)",
    )
    reliability_horizon_steps: int = doc_field(
        0,
        "rollout steps a start frame's rollouts must survive to count as reliable (its rho = 1); "
        "0 = to the clip's end (capped by the time-out), which on a clip shorter than the "
        "time-out makes every frame of an easy tail look most reliable",
    )
    ramp_rollouts: int = doc_field(2000, "rollouts over which the adaptive weight ramps in after traversal")
    length_ema: float = doc_field(0.3, "EMA rate of the per-frame normalised rollout length")
    kinematic_updates: str = doc_field(
        "init_target",
        "off | init (start slots only) | init_target (start slots and segment updates of the tracking targets)",
    )
    start_slots: int = doc_field(3, "start-state slots per frame, slot 0 the original input frame (InterMimic: 3)")
    min_update_score: float = doc_field(0.5, "a state must score (survival share x fidelity) above this to fill a slot")
    max_update_root_offset_m: float = doc_field(
        0.0,
        "a state whose pelvis is farther than this from the input "
        "frame's is not used (a correction of noise, not another motion) [m]; "
        "0 = no check (the default, since a limit of 0.1-0.2 m also rejects corrections lift_box needs)",
    )
    max_update_object_offset_m: float = doc_field(0.0, "the same for the object position [m]; 0 = no check")
    skip_first_steps: int = doc_field(5, "states this close to the episode start are not used (settling transient)")
    skip_last_steps: int = doc_field(10, "states this close to a failure are not stored (the collapse)")
    min_rollout_steps: int = doc_field(15, "episodes shorter than this update nothing")
    score_decay: float = doc_field(0.002, "relative decay of the simulated slots' scores per reported batch")
    target_margin: float = doc_field(
        0.05,
        "fidelity to the original input (in [0, 1]) by which every state of a segment must exceed the current "
        "target's at its frame; the input itself has 1, so no segment replaces it [-]",
    )
    min_segment_frames: int = doc_field(
        10, "shortest segment of one rollout that may replace tracking targets [frames]"
    )
    blend_frames: int = doc_field(
        5, "frames over which each inner end of an accepted segment is blended into the neighbouring targets"
    )
    target_window_frames: int = doc_field(
        0,
        "segments may change the tracking targets only within this many frames of the frame where the latest "
        "periodic evaluation (the deterministic forward rollout from frame 0) failed, and not at all while it "
        "reaches the end; 0 = anywhere. Exploring rollouts fail almost everywhere on a hard clip, the "
        "evaluation's failure frame is where the output breaks. The graph's buffer node runs no evaluation, "
        "so there a window keeps the targets [frames]",
    )
    max_episode_steps: int = doc_field(
        300,
        "episode time-out used to normalise lengths [control steps]; a copy of "
        "EnvConfig.max_episode_steps (set there: load_refine_config and Refiner copy it)",
    )
