"""Parameter dataclasses of the ROS nodes (ROS-free, so tests and tools can read them).

Each node declares one ROS parameter per (flattened) field, with the field doc as the parameter
description; ``config/<node>_node.yaml`` holds the same defaults (checked by a test) and
``config/graph.yaml`` the settings of the whole graph.
"""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field
from repho_ros.train.live_config import LiveConfig


@dataclass
class PublisherConfig:
    """``kinematics_publisher``: publishes a reconstruction frame by frame."""

    source: str = doc_field("", "sequence file (any supported format) or MCAP bag; empty = the bundled sample bag")
    bag_namespace: str = doc_field("/repho/kinematic", "namespace of the sequence to replay from a bag")
    object_dir: str = doc_field("", "object templates for real formats (BEHAVE layout); empty = built-in")
    up: str = doc_field("", "camera-frame inputs: up direction X,Y,Z in the camera frame; empty = estimated")
    floor_m: float = doc_field(0.0, "camera-frame inputs: the camera's height above the floor [m]; 0 = estimated")
    extrinsics: str = doc_field(
        "",
        "camera-frame inputs: camera pose JSON (rotation, translation; "
        "docs/WORLD_FRAME.md) instead of up/floor_m; empty = none",
    )
    namespace: str = doc_field("/repho/kinematic", "namespace the sequence is published under")
    rate: float = doc_field(1.0, "real-time factor (2 = twice as fast); 0 = as fast as reliable delivery allows")
    loop: bool = doc_field(False, "start over after the end-of-sequence signal")
    lead_in_s: float = doc_field(
        0.0, "publish the sequence info and mesh this long before the first frame, the sequence start [s]"
    )
    start_stamp_ns: int = doc_field(0, "stamp of the sequence start [ns]; 0 = the node clock at start")
    markers: bool = doc_field(True, "also publish a visualization_msgs/MarkerArray per frame")
    joint_states: bool = doc_field(True, "also publish a sensor_msgs/JointState per frame")
    wait_for_subscribers: int = doc_field(0, "wait for this many subscribers on human/joints before publishing")
    wait_timeout_s: float = doc_field(30.0, "give up waiting for subscribers after this long [s] (then publish anyway)")
    exit_after_s: float = doc_field(-1.0, "exit this long after the last frame [s]; < 0 = keep serving latched data")


@dataclass
class RecorderConfig:
    """``recorder_node``: records topics to an MCAP file the way rosbag2 does."""

    output: str = doc_field("", "the .mcap path; empty = repho_<date>_<time>.mcap in the working directory")
    topics: list = doc_field(
        ["/repho/refined", "/repho/kinematic/sequence_info"], "topic names or namespaces to record"
    )
    overwrite: bool = doc_field(False, "replace an existing output file (otherwise exit with an error)")
    discovery_period_s: float = doc_field(0.25, "how often to look for new matching topics [s]")
    stop_on_topic: str = doc_field(
        "", "finish and exit once this end-of-sequence topic was recorded; empty = run until SIGINT"
    )
    stop_grace_s: float = doc_field(5.0, "after the stop topic, wait at most this long for the remaining frames [s]")
    chunk_size_kb: int = doc_field(256, "MCAP chunk size [KiB] (data is compressed and written chunk by chunk)")
    flush_period_s: float = doc_field(
        0.25, "write the open chunk to disk at least this often [s] (a crash loses at most that much)"
    )
    keep_revisions: str = doc_field(
        "last",
        "a republished namespace (live results): last = the finished bag keeps "
        "its last complete revision | all = every revision",
    )


@dataclass
class BufferNodeConfig:
    """``buffer_node``: the adaptive buffer shared by the forward and backward trackers."""

    num_frames: int = doc_field(0, "frames of the sequence; 0 = take it from the sequence info topic")
    info_topic: str = doc_field("/repho/kinematic/sequence_info", "sequence info topic (frame count)")
    refine_preset: str = doc_field("cpu", "preset in the refine config whose buffer settings apply")
    refine_config: str = doc_field("", "refine YAML (default: the package's config/refine.yaml)")
    method: str = doc_field(
        "preset",
        "method: a Table 3 row (naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; "
        "repho_ros/train/config.py ABLATIONS) or preset (the preset's own switches); "
        "every node of a graph must use the same",
    )
    state_in: str = doc_field("", "load the buffer state from this .npz at start (resume)")
    state_out: str = doc_field("", "save the buffer state to this .npz periodically and on exit; empty = do not save")
    save_period_s: float = doc_field(30.0, "period of the periodic save [s]")
    plot: str = doc_field("", "write a PNG of the buffer statistics here on exit; empty = none")


@dataclass
class TrackerNodeConfig:
    """``tracker_node``: trains one direction's tracking policy and publishes the refined sequence."""

    direction: str = doc_field("forward", "forward | backward")
    mode: str = doc_field(
        "offline",
        "offline = collect the whole sequence, then train | live = also simulate each input frame as it "
        "arrives and publish it under live_namespace (forward; revision 0), then train as offline",
    )
    live_namespace: str = doc_field("/repho/live", "namespace the live frames are published under (mode live)")
    live: LiveConfig = doc_field(LiveConfig, "live mode")
    source: str = doc_field("", "sequence file or bag to refine; empty = collect it from the input namespace")
    input_namespace: str = doc_field("/repho/kinematic", "namespace the kinematic sequence arrives on")
    output_namespace: str = doc_field("/repho/refined", "namespace the refined sequence is published under")
    publish_refined: bool = doc_field(True, "publish the refined sequence when done (forward direction only)")
    policy: str = doc_field("", "checkpoint: skip training, refine by inference only")
    init_policy: str = doc_field(
        "",
        "checkpoint to start the policy from (fine-tuning); '' = the preset's "
        "refine.init_policy, 'none' = from scratch",
    )
    refine_preset: str = doc_field("cpu", "preset in the refine config (cpu, test)")
    refine_config: str = doc_field("", "refine YAML (default: the package's config/refine.yaml)")
    method: str = doc_field(
        "preset",
        "method: a Table 3 row (naive, adaptive, adaptive_updates, dual_init_only, dual_shared, full; "
        "repho_ros/train/config.py ABLATIONS) or preset (the preset's own switches); "
        "every node of a graph must use the same",
    )
    max_seconds: float = doc_field(-1.0, "training budget [s]; < 0 = the preset's")
    max_samples: int = doc_field(-1, "sample budget of this direction; < 0 = the preset's")
    seed: int = doc_field(0, "seed of the environments, sampling and torch (the backward tracker adds 1)")
    physics_threads: int = doc_field(
        1,
        "physics threads of this tracker (0 = all cores); 1 = forward and backward "
        "trackers take one core each (repho_graph gives a lone tracker 0)",
    )
    use_buffer_node: bool = doc_field(True, "exchange rollout reports and updates with the buffer node")
    buffer_wait_s: float = doc_field(2.0, "wait at most this long for the buffer's update after each report [s]")
    frame_timeout_s: float = doc_field(10.0, "fail when the sequence stops arriving for this long [s]")
    checkpoint: str = doc_field("", "write the trained policy here when done; empty = none")
    exit_when_done: bool = doc_field(
        False,
        "exit after publishing, once every refined topic has a subscriber that "
        "acknowledged it (at most 10 s); otherwise serve republish requests",
    )
    diagnostics_period_s: float = doc_field(1.0, "period of the /diagnostics status [s]")
    live_period_s: float = doc_field(
        30.0,
        "live results: republish the refined sequence (a new revision) when the "
        "best evaluation improved, at most once per this many seconds (the time counts "
        "against max_seconds) [s]; < 0 = only the final result",
    )


#: Node name -> (parameter dataclass, YAML file under config/).
NODE_CONFIGS = {
    "kinematics_publisher": (PublisherConfig, "kinematics_publisher_node.yaml"),
    "tracker_node": (TrackerNodeConfig, "tracker_node.yaml"),
    "buffer_node": (BufferNodeConfig, "buffer_node.yaml"),
    "recorder_node": (RecorderConfig, "recorder_node.yaml"),
}


def node_yaml(node_name: str, cls: type) -> str:
    """The ``/<node>: ros__parameters`` YAML of ``cls``'s defaults, each field's doc as a comment."""
    import json

    from repho_ros.config import field_docs, flatten

    docs = field_docs(cls)
    lines = [
        f"# Default parameters of {node_name} (generated from repho_ros.nodes.configs.{cls.__name__};",
        "# a test checks this file against the dataclass).",
        f"/{node_name}:",
        "  ros__parameters:",
    ]
    for name, value in flatten(cls()).items():
        lines.append(f"    # {docs.get(name, '')}")
        lines.append(f"    {name}: {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def write_node_yamls(config_dir) -> list:
    """(Re)write every ``config/*_node.yaml`` from the dataclasses; returns the paths."""
    from pathlib import Path

    out = []
    for node, (cls, fname) in NODE_CONFIGS.items():
        path = Path(config_dir) / fname
        path.write_text(node_yaml(node, cls))
        out.append(path)
    return out


def tracker_directions(dual: str, direction: str) -> tuple[str, ...]:
    """The directions one tracker node trains under a dual mode (``RefineConfig.dual``).

    ``two``: its own direction (one node per direction); ``off``: the forward tracker alone;
    ``shared``: one policy for both directions, so the forward tracker trains both. Raises
    :class:`~repho_ros.errors.InputError` for a backward tracker that the method has no use for.
    """
    from repho_ros.errors import InputError

    if dual == "two":
        return (direction,)
    if direction != "forward":
        raise InputError(
            "direction",
            f"the method trains {'the forward policy only' if dual == 'off' else 'one shared policy'} "
            f"(dual {dual!r}): no {direction} tracker; run the forward tracker alone",
        )
    return ("forward",) if dual == "off" else ("forward", "backward")


def graph_tracker_nodes(preset: str, method: str, refine_config: str = "") -> tuple[str, ...]:
    """Directions of the tracker nodes a graph runs for ``preset`` + ``method``: one per policy, so
    ``("forward", "backward")`` for dual ``two`` and ``("forward",)`` otherwise (that tracker then
    uses every core)."""
    from repho_ros.train.config import load_refine_config

    refine_cfg, _ = load_refine_config(preset, refine_config or None, method)
    return ("forward", "backward") if refine_cfg.dual == "two" else ("forward",)
