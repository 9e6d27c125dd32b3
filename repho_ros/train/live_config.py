"""The settings of live refinement (:mod:`repho_ros.train.live`), apart so that the node configs
(``repho_ros/nodes/configs.py``) read them without importing the simulation."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field


@dataclass
class LiveConfig:
    """Live refinement (``tracker_node mode:=live``)."""

    lookahead_frames: int = doc_field(
        -1,
        "frames the output lags the input: frame t is simulated once frame t + L arrived; < 0 = "
        "max(goal_offsets) - 1 (15: every goal the policy observes is a real frame) [frames]",
    )
    causal_cleanup: bool = doc_field(
        True, "clean up each frame's object pose and grasp causally (sim/causal_reference.py); false = as given"
    )
    invalid_tail_frames: int = doc_field(
        0, "also mark this many frames before a termination invalid, holding every output back that long [frames]"
    )
    policy: str = doc_field(
        "",
        "checkpoint whose forward actor steps the live simulation (prior = the shipped prior); '' = the refine "
        "preset's init_policy, or randomly initialised networks where the preset has none",
    )
    max_gap_s: float = doc_field(
        1.0, "a longer gap between consecutive input frames is reported (the tracking restarts after any gap) [s]"
    )
