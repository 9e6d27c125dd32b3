# Default parameters of buffer_node (generated from repho_ros.nodes.configs.BufferNodeConfig;
# a test checks this file against the dataclass).
/buffer_node:
  ros__parameters:
    # frames of the sequence; 0 = take it from the sequence info topic
    num_frames: 0
    # sequence info topic (frame count)
    info_topic: "/repho/kinematic/sequence_info"
    # preset in the refine config whose buffer settings apply
    refine_preset: "cpu"
    # refine YAML (default: the package's config/refine.yaml)
    refine_config: ""
    # method: a Table 3 row (naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; repho_ros/train/config.py ABLATIONS) or preset (the preset's own switches); every node of a graph must use the same
    method: "preset"
    # load the buffer state from this .npz at start (resume)
    state_in: ""
    # save the buffer state to this .npz periodically and on exit; empty = do not save
    state_out: ""
    # period of the periodic save [s]
    save_period_s: 30.0
    # write a PNG of the buffer statistics here on exit; empty = none
    plot: ""
