# Parameters of the whole RePHO graph (repho_graph and launch/repho_graph.launch.py).
# Unset parameters take the node defaults in config/<node>_node.yaml (repho_ros/nodes/configs.py).
/kinematics_publisher:
  ros__parameters:
    source: ""                 # empty = the bundled sample bag (bags/lift_box.mcap)
    rate: 0.0                  # as fast as reliable delivery allows
    markers: true
/buffer_node:
  ros__parameters:
    refine_preset: "cpu"
/tracker_forward:
  ros__parameters:
    direction: "forward"
    refine_preset: "cpu"
    max_seconds: 660.0         # training budget: the whole run stays within 15 min on 2 cores
    publish_refined: true
    exit_when_done: false      # keeps serving ~/republish until the graph is stopped
    seed: 0
/tracker_backward:
  ros__parameters:
    direction: "backward"
    refine_preset: "cpu"
    max_seconds: 660.0
    publish_refined: false     # the refined output comes from the forward policy
    seed: 0
/recorder_node:
  ros__parameters:
    output: "refined.mcap"
    topics: ["/repho/refined", "/repho/kinematic/sequence_info"]
    stop_on_topic: "/repho/refined/end_of_sequence"
