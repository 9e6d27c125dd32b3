# Default parameters of kinematics_publisher (generated from repho_ros.nodes.configs.PublisherConfig;
# a test checks this file against the dataclass).
/kinematics_publisher:
  ros__parameters:
    # sequence file (any supported format) or MCAP bag; empty = the bundled sample bag
    source: ""
    # namespace of the sequence to replay from a bag
    bag_namespace: "/repho/kinematic"
    # object templates for real formats (BEHAVE layout); empty = built-in
    object_dir: ""
    # camera-frame inputs: up direction X,Y,Z in the camera frame; empty = estimated
    up: ""
    # camera-frame inputs: the camera's height above the floor [m]; 0 = estimated
    floor_m: 0.0
    # camera-frame inputs: camera pose JSON (rotation, translation; docs/WORLD_FRAME.md) instead of up/floor_m; empty = none
    extrinsics: ""
    # namespace the sequence is published under
    namespace: "/repho/kinematic"
    # real-time factor (2 = twice as fast); 0 = as fast as reliable delivery allows
    rate: 1.0
    # start over after the end-of-sequence signal
    loop: false
    # publish the sequence info and mesh this long before the first frame, the sequence start [s]
    lead_in_s: 0.0
    # stamp of the sequence start [ns]; 0 = the node clock at start
    start_stamp_ns: 0
    # also publish a visualization_msgs/MarkerArray per frame
    markers: true
    # also publish a sensor_msgs/JointState per frame
    joint_states: true
    # wait for this many subscribers on human/joints before publishing
    wait_for_subscribers: 0
    # give up waiting for subscribers after this long [s] (then publish anyway)
    wait_timeout_s: 30.0
    # exit this long after the last frame [s]; < 0 = keep serving latched data
    exit_after_s: -1.0
