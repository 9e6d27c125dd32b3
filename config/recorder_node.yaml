# Default parameters of recorder_node (generated from repho_ros.nodes.configs.RecorderConfig;
# a test checks this file against the dataclass).
/recorder_node:
  ros__parameters:
    # the .mcap path; empty = repho_<date>_<time>.mcap in the working directory
    output: ""
    # topic names or namespaces to record
    topics: ["/repho/refined", "/repho/kinematic/sequence_info"]
    # replace an existing output file (otherwise exit with an error)
    overwrite: false
    # how often to look for new matching topics [s]
    discovery_period_s: 0.25
    # finish and exit once this end-of-sequence topic was recorded; empty = run until SIGINT
    stop_on_topic: ""
    # after the stop topic, wait at most this long for the remaining frames [s]
    stop_grace_s: 5.0
    # MCAP chunk size [KiB] (data is compressed and written chunk by chunk)
    chunk_size_kb: 256
    # write the open chunk to disk at least this often [s] (a crash loses at most that much)
    flush_period_s: 0.25
    # a republished namespace (live results): last = the finished bag keeps its last complete revision | all = every revision
    keep_revisions: "last"
