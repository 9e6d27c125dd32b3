# Parameters of the whole RePHO graph (repho_graph and launch/repho_graph.launch.py).
# Unset parameters take the node defaults in config/<node>_node.yaml (repho_ros/nodes/configs.py).
# The method is graph-wide: every node reads refine_preset + method from the /** block through the one
# refine loader (repho_ros/train/config.py load_refine_config), and the method's dual mode decides the
# trackers: dual "two" (full, dual_init_only) = tracker_forward + tracker_backward, one core each;
# otherwise tracker_forward alone, on every core. repho_graph and the launch file fold the /** block into
# the buffer and tracker blocks before starting the nodes (so that command-line overrides still win).
/**:
  ros__parameters:
    refine_preset: "cpu"
    method: "preset"           # a Table 3 row (naive ... full) or preset; cpu's own switches: forward-only naive
/kinematics_publisher:
  ros__parameters:
    source: ""                 # empty = the bundled sample bag (bags/lift_box.mcap)
    rate: 0.0                  # as fast as reliable delivery allows
    markers: true
/tracker_forward:
  ros__parameters:
    direction: "forward"
    max_seconds: 540.0         # training budget (live results included): make demo stays within 12 min on 2 cores
    publish_refined: true
    live_period_s: 120.0       # a new refined revision at most every 2 min while the result improves
    exit_when_done: false      # keeps serving ~/republish until the graph is stopped
    seed: 0
/tracker_backward:
  ros__parameters:
    direction: "backward"
    max_seconds: 540.0
    publish_refined: false     # the refined output comes from the forward policy
    seed: 0
/recorder_node:
  ros__parameters:
    output: "refined.mcap"
    topics: ["/repho/refined", "/repho/kinematic/sequence_info", "/diagnostics"]
    stop_on_topic: "/repho/refined/end_of_sequence"
    keep_revisions: "last"
