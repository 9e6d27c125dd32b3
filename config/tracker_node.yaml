# Default parameters of tracker_node (generated from repho_ros.nodes.configs.TrackerNodeConfig;
# a test checks this file against the dataclass).
/tracker_node:
  ros__parameters:
    # forward | backward
    direction: "forward"
    # offline = collect the whole sequence, then train | live = also simulate each input frame as it arrives and publish it under live_namespace (forward; revision 0), then train as offline
    mode: "offline"
    # namespace the live frames are published under (mode live)
    live_namespace: "/repho/live"
    # frames the output lags the input: frame t is simulated once frame t + L arrived; < 0 = max(goal_offsets) - 1 (15: every goal the policy observes is a real frame) [frames]
    live.lookahead_frames: -1
    # clean up each frame's object pose and grasp causally (sim/causal_reference.py); false = as given
    live.causal_cleanup: true
    # also mark this many frames before a termination invalid, holding every output back that long [frames]
    live.invalid_tail_frames: 0
    # checkpoint whose forward actor steps the live simulation (prior = the shipped prior); '' = the refine preset's init_policy, or randomly initialised networks where the preset has none
    live.policy: ""
    # a longer gap between consecutive input frames is reported (the tracking restarts after any gap) [s]
    live.max_gap_s: 1.0
    # sequence file or bag to refine; empty = collect it from the input namespace
    source: ""
    # namespace the kinematic sequence arrives on
    input_namespace: "/repho/kinematic"
    # namespace the refined sequence is published under
    output_namespace: "/repho/refined"
    # publish the refined sequence when done (forward direction only)
    publish_refined: true
    # checkpoint: skip training, refine by inference only
    policy: ""
    # checkpoint to start the policy from (fine-tuning); '' = the preset's refine.init_policy, 'none' = from scratch
    init_policy: ""
    # preset in the refine config (cpu, test)
    refine_preset: "cpu"
    # refine YAML (default: the package's config/refine.yaml)
    refine_config: ""
    # method: a Table 3 row (naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; repho_ros/train/config.py ABLATIONS) or preset (the preset's own switches); every node of a graph must use the same
    method: "preset"
    # training budget [s]; < 0 = the preset's
    max_seconds: -1.0
    # sample budget of this direction; < 0 = the preset's
    max_samples: -1
    # seed of the environments, sampling and torch (the backward tracker adds 1)
    seed: 0
    # physics threads of this tracker (0 = all cores); 1 = forward and backward trackers take one core each (repho_graph gives a lone tracker 0)
    physics_threads: 1
    # exchange rollout reports and updates with the buffer node
    use_buffer_node: true
    # wait at most this long for the buffer's update after each report [s]
    buffer_wait_s: 2.0
    # fail when the sequence stops arriving for this long [s]
    frame_timeout_s: 10.0
    # write the trained policy here when done; empty = none
    checkpoint: ""
    # exit after publishing, once every refined topic has a subscriber that acknowledged it (at most 10 s); otherwise serve republish requests
    exit_when_done: false
    # period of the /diagnostics status [s]
    diagnostics_period_s: 1.0
    # live results: republish the refined sequence (a new revision) when the best evaluation improved, at most once per this many seconds (the time counts against max_seconds) [s]; < 0 = only the final result
    live_period_s: 30.0
