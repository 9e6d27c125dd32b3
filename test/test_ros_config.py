"""Node parameter files agree with the dataclasses; the launch file and the runner start the same graph."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest
import yaml

from repho_ros.config import CONFIG_DIR, flatten, from_flat
from repho_ros.errors import InputError
from repho_ros.nodes.configs import NODE_CONFIGS, PublisherConfig, TrackerNodeConfig, node_yaml
from repho_ros.nodes.graph_runner import build_parser, graph_specs, node_command, ros_value

ROOT = Path(__file__).resolve().parent.parent
GRAPH_NODES = {
    "kinematics_publisher": "kinematics_publisher",
    "buffer_node": "buffer_node",
    "tracker_forward": "tracker_node",
    "tracker_backward": "tracker_node",
    "recorder_node": "recorder_node",
}


@pytest.mark.parametrize("node", sorted(NODE_CONFIGS))
def test_node_yaml_equals_dataclass_defaults(node):
    cls, fname = NODE_CONFIGS[node]
    path = CONFIG_DIR / fname
    data = yaml.safe_load(path.read_text())
    assert list(data) == [f"/{node}"]
    assert data[f"/{node}"]["ros__parameters"] == flatten(cls())
    assert path.read_text() == node_yaml(node, cls), "regenerate with repho_ros.nodes.configs.write_node_yamls"


def test_graph_yaml_sets_only_known_parameters():
    data = yaml.safe_load((CONFIG_DIR / "graph.yaml").read_text())
    graph_wide = data.pop("/**")["ros__parameters"]
    assert sorted(graph_wide) == ["method", "refine_preset"]  # the graph's method, read by every node that trains
    assert set(k.lstrip("/") for k in data) <= set(GRAPH_NODES)
    for key, block in data.items():
        exe = GRAPH_NODES[key.lstrip("/")]
        cls = NODE_CONFIGS[exe][0]
        cfg = from_flat(cls, block["ros__parameters"], f"graph.yaml {key}")
        assert dataclasses.is_dataclass(cfg)
        assert not set(graph_wide) & set(block["ros__parameters"]), f"{key} overrides the graph-wide method"
    for exe in ("tracker_node", "buffer_node"):
        from_flat(NODE_CONFIGS[exe][0], graph_wide, f"graph.yaml /** for {exe}")
    assert data["/tracker_backward"]["ros__parameters"]["direction"] == "backward"


@pytest.mark.parametrize(
    "method,trackers",
    [
        ("preset", ["tracker_forward"]),
        ("naive", ["tracker_forward"]),
        ("dual_shared", ["tracker_forward"]),
        ("full", ["tracker_forward", "tracker_backward"]),
    ],
)
def test_method_decides_the_trackers_and_reaches_every_node(method, trackers):
    args = build_parser().parse_args(["--preset", "cpu", "--method", method])
    specs = {s.name: s for s in graph_specs(args)}
    assert [n for n in specs if n.startswith("tracker_")] == trackers
    for name in ["buffer_node"] + trackers:
        assert specs[name].params["method"] == method and specs[name].params["refine_preset"] == "cpu"
    threads = specs["tracker_forward"].params.get("physics_threads", 1)
    assert threads == (1 if len(trackers) == 2 else 0)  # a lone tracker takes every core
    default = {s.name: s for s in graph_specs(build_parser().parse_args([]))}
    assert default["tracker_forward"].params["method"] == "preset" and "tracker_backward" not in default


def test_one_refine_loader_for_every_consumer():
    from repho_ros.nodes.buffer_node import load_buffer_config
    from repho_ros.nodes.configs import tracker_directions
    from repho_ros.train.config import load_refine_config

    for method in ("preset", "naive", "full"):
        refine_cfg, env_cfg = load_refine_config("cpu", None, method)
        assert load_buffer_config("cpu", "", method) == refine_cfg.buffer
        assert refine_cfg.buffer.max_episode_steps == env_cfg.max_episode_steps  # one source: the env's time-out
    full = load_refine_config("cpu", None, "full")[0]
    assert full.buffer.kinematic_updates == "init_target" and full.buffer.adaptive_sampling and full.dual == "two"
    assert load_refine_config("cpu")[0].buffer.kinematic_updates == "off"
    assert tracker_directions("two", "backward") == ("backward",)
    assert tracker_directions("shared", "forward") == ("forward", "backward")
    with pytest.raises(InputError, match="no backward tracker"):
        tracker_directions("off", "backward")
    with pytest.raises(InputError, match="unknown ablation 'nonsense'"):
        load_buffer_config("cpu", "", "nonsense")


def test_episode_time_out_is_set_in_one_place(tmp_path):
    from repho_ros.train.config import load_refine_config

    path = tmp_path / "refine.yaml"
    path.write_text("p:\n  env:\n    max_episode_steps: 40\n")
    refine_cfg, env_cfg = load_refine_config("p", str(path))
    assert env_cfg.max_episode_steps == 40 and refine_cfg.buffer.max_episode_steps == 40
    path.write_text("p:\n  refine:\n    buffer:\n      max_episode_steps: 40\n")
    with pytest.raises(InputError, match="set once, as env.max_episode_steps"):
        load_refine_config("p", str(path))
    with pytest.raises(InputError, match="cannot read refine config"):
        load_refine_config("p", str(tmp_path / "missing.yaml"))


def test_a_misspelt_stuck_rule_of_the_rest_trial_names_the_key(tmp_path):
    from repho_ros.train.config import load_refine_config

    path = tmp_path / "refine.yaml"
    path.write_text("p:\n  refine:\n    rest_stuck_rules: [contact_loss, body]\n")
    with pytest.raises(InputError, match=r"unknown termination rules \['body'\]") as info:
        load_refine_config("p", str(path))
    assert "p.refine.rest_stuck_rules" in str(info.value)
    path.write_text("p:\n  refine:\n    rest_stuck_rules: []\n")
    assert load_refine_config("p", str(path))[0].rest_stuck_rules == []


def test_launch_file_starts_the_runner_graph():
    tree = ast.parse((ROOT / "launch" / "repho_graph.launch.py").read_text())
    nodes = {}
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value.value for k in call.keywords if isinstance(k.value, ast.Constant)}
            nodes[kw["name"]] = kw["executable"]
    assert nodes == GRAPH_NODES
    setup = (ROOT / "setup.py").read_text()
    for exe in set(nodes.values()):
        assert f'"{exe}": "repho_ros.nodes.' in setup
    args = build_parser().parse_args(["--preset", "test", "--max-samples", "64"])
    specs = graph_specs(args)
    assert {s.name: f"{s.module}" for s in specs} == GRAPH_NODES


def test_runner_command_lines():
    assert ros_value(True) == "true" and ros_value(["/a", "/b"]) == "['/a','/b']" and ros_value(0.5) == "0.5"
    args = build_parser().parse_args(["--preset", "test", "--max-samples", "64", "--no-backward", "--output", "o.mcap"])
    specs = {s.name: s for s in graph_specs(args)}
    assert "tracker_backward" not in specs
    cmd = node_command(specs["tracker_forward"], CONFIG_DIR / "graph.yaml")
    assert cmd[1:3] == ["-m", "repho_ros.nodes.tracker_node"] and "__node:=tracker_forward" in cmd
    assert "max_samples:=64" in cmd and "refine_preset:=test" in cmd and "direction:=forward" in cmd
    assert "output:=o.mcap" in node_command(specs["recorder_node"], CONFIG_DIR / "graph.yaml")


@pytest.mark.ros
def test_declared_parameters_are_coerced_and_checked():
    import rclpy
    from rclpy.parameter import Parameter

    from repho_ros.nodes.common import declare_config

    rclpy.init()
    try:
        node = rclpy.create_node(
            "cfg_test", parameter_overrides=[Parameter("rate", value=2), Parameter("loop", value=True)]
        )
        cfg = declare_config(node, PublisherConfig)
        assert cfg.rate == 2.0 and isinstance(cfg.rate, float) and cfg.loop is True
        desc = node.describe_parameter("rate").description
        assert "real-time factor" in desc
        bad = rclpy.create_node("cfg_bad", parameter_overrides=[Parameter("seed", value="seven")])
        with pytest.raises(InputError, match=r"cfg_bad parameters.seed: expected int, got str"):
            declare_config(bad, TrackerNodeConfig)
    finally:
        rclpy.shutdown()


def test_launch_file_and_runner_use_the_same_thread_settings():
    from repho_ros.nodes.graph_runner import THREAD_ENV

    tree = ast.parse((ROOT / "launch" / "repho_graph.launch.py").read_text())
    assigned = [
        n for n in ast.walk(tree) if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "THREAD_ENV"
    ]
    assert ast.literal_eval(assigned[0].value) == THREAD_ENV


def test_resolved_params_fold_the_graph_wide_block_into_the_nodes(tmp_path):
    from repho_ros.nodes.graph_runner import resolve_params

    out = yaml.safe_load(resolve_params(CONFIG_DIR / "graph.yaml", tmp_path / "g.yaml").read_text())
    assert "/**" not in out  # rcl would let a file's node block beat -p overrides merged into it
    for node in ("/buffer_node", "/tracker_forward", "/tracker_backward"):
        assert out[node]["ros__parameters"]["method"] == "preset"
        assert out[node]["ros__parameters"]["refine_preset"] == "cpu"
    assert "method" not in out["/recorder_node"]["ros__parameters"]
