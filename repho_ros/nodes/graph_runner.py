"""``repho_graph``: the whole RePHO graph as separate processes, for pip installs without ros2 launch.

Starts ``kinematics_publisher``, ``buffer_node``, the tracker nodes and ``recorder_node`` with the
parameters of ``config/graph.yaml`` (plus the command-line overrides), waits until the recorder has
the final refined sequence (or a node fails), then stops every node with SIGINT (SIGKILL after a
timeout) and, when the source bag holds a ground truth, prints the before/after metric table.

The method (``refine_preset`` + ``method``: a Table 3 row or ``preset``, from graph.yaml's ``/**``
block or ``--preset`` / ``--method``) is passed to every node, and it decides the trackers
(:func:`repho_ros.nodes.configs.graph_tracker_nodes`): dual ``two`` = ``tracker_forward`` and
``tracker_backward``, one core each; otherwise ``tracker_forward`` alone on every core (a ``shared``
policy trains both directions there).
``launch/repho_graph.launch.py`` starts the same graph for full ROS installs.

Exit code: 0 on success, the failing node's code (2 = bad input) otherwise, 130 / 143 on SIGINT (Ctrl-C) /
SIGTERM (the trackers are stopped first, so that the recorder gets the best refined sequence so far).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from repho_ros.config import CONFIG_DIR
from repho_ros.nodes.configs import graph_tracker_nodes

GRAPH_YAML = CONFIG_DIR / "graph.yaml"


@dataclass
class NodeSpec:
    """One process of the graph: module under repho_ros.nodes, node name, parameter overrides."""

    module: str
    name: str
    params: dict = field(default_factory=dict)


def ros_value(value) -> str:
    """A ``-p name:=value`` value in the ROS YAML syntax."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(f"'{v}'" if isinstance(v, str) else ros_value(v) for v in value) + "]"
    return str(value)


def node_command(spec: NodeSpec, params_file: Path) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        f"repho_ros.nodes.{spec.module}",
        "--ros-args",
        "-r",
        f"__node:={spec.name}",
        "--params-file",
        str(params_file),
    ]
    for key, val in spec.params.items():
        cmd += ["-p", f"{key}:={ros_value(val)}"]
    return cmd


#: Node blocks of graph.yaml that the ``/**`` block is folded into (the nodes that read the method).
GRAPH_WIDE_NODES = ("buffer_node", "tracker_forward", "tracker_backward")


def resolve_params(params_file: str | os.PathLike, out_path: str | os.PathLike) -> Path:
    """Write ``params_file`` with its ``/**`` block folded into the node blocks of :data:`GRAPH_WIDE_NODES`.

    rcl merges ``-p`` overrides (and launch_ros' dict parameters) into a ``/**`` entry; when the file
    has one of its own, a node block of the file then beats them. The graph is therefore started
    with this resolved copy, which has no ``/**`` block (a node block's own value wins over it)."""
    import yaml

    from repho_ros.errors import InputError

    try:
        data = yaml.safe_load(Path(params_file).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(params_file, f"cannot read the graph parameters: {exc}") from None
    wide = (data.pop("/**", None) or {}).get("ros__parameters") or {}
    for name in GRAPH_WIDE_NODES:
        block = data.setdefault(f"/{name}", {}).setdefault("ros__parameters", {})
        for key, value in wide.items():
            block.setdefault(key, value)
    out_path = Path(out_path)
    out_path.write_text(yaml.safe_dump(data, sort_keys=False))
    return out_path


def graph_method(args) -> tuple[str, str, str]:
    """``(refine_preset, method, refine_config)`` of the graph: the command line, else the params file's
    ``/**`` block (then ``/tracker_forward``), else the tracker node defaults."""
    import yaml

    from repho_ros.errors import InputError
    from repho_ros.nodes.configs import TrackerNodeConfig

    path = Path(getattr(args, "params_file", None) or GRAPH_YAML)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(path, f"cannot read the graph parameters: {exc}") from None
    found = {}
    for key in ("/tracker_forward", "/**"):  # later wins: a graph-wide setting is the graph's
        found.update((data.get(key) or {}).get("ros__parameters") or {})
    default = TrackerNodeConfig()
    preset = getattr(args, "preset", None) or found.get("refine_preset", default.refine_preset)
    method = getattr(args, "method", None) or found.get("method", default.method)
    return str(preset), str(method), str(found.get("refine_config", default.refine_config))


def graph_specs(args) -> list[NodeSpec]:
    """The graph's processes in start order (the recorder first so it sees everything)."""
    preset, method, refine_config = graph_method(args)
    directions = graph_tracker_nodes(preset, method, refine_config)
    if args.no_backward:
        directions = ("forward",)
    budget = {}
    if args.max_seconds is not None:
        budget["max_seconds"] = float(args.max_seconds)
    if args.max_samples is not None:
        budget["max_samples"] = int(args.max_samples)
    method_params = {"refine_preset": preset, "method": method}
    common = dict(budget, **method_params)
    if args.live_period_s is not None:
        common["live_period_s"] = float(args.live_period_s)
    if args.seed is not None:
        common["seed"] = int(args.seed)
    pub = {"source": args.source} if args.source else {}
    if args.rate is not None:
        pub["rate"] = float(args.rate)
    specs = [
        NodeSpec("recorder_node", "recorder_node", {"output": str(args.output), "overwrite": True}),
        NodeSpec("buffer_node", "buffer_node", dict(method_params)),
        NodeSpec("tracker_node", "tracker_forward", dict(common, direction="forward")),
    ]
    if "backward" in directions:
        specs.append(NodeSpec("tracker_node", "tracker_backward", dict(common, direction="backward")))
    else:
        specs[2].params["physics_threads"] = 0  # a lone tracker uses every core
    specs.append(NodeSpec("kinematics_publisher", "kinematics_publisher", pub))
    if args.policy:
        specs[2].params["policy"] = args.policy
    if getattr(args, "live", False):  # the input in real time, each frame simulated at once on /repho/live
        specs[2].params["mode"] = "live"
        specs[0].params["topics"] = list(LIVE_RECORDED_TOPICS)
        specs[-1].params.setdefault("rate", 1.0)
    return specs


#: What the recorder records in a live graph: the live frames besides the usual topics.
LIVE_RECORDED_TOPICS = ("/repho/refined", "/repho/live", "/repho/kinematic/sequence_info", "/diagnostics")


#: Thread settings of the node processes (unless set by the user): the trackers share the cores,
#: one each, so BLAS/OpenMP pools must not spin next to the physics threads.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}


def node_env() -> dict:
    env = dict(os.environ)
    for key, val in THREAD_ENV.items():
        env.setdefault(key, val)
    return env


def stop_all(procs: dict[str, subprocess.Popen], timeout_s: float = 20.0) -> None:
    """SIGINT every running process (newest first), wait, SIGKILL what hangs."""
    for proc in reversed(list(procs.values())):
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    end = time.monotonic() + timeout_s
    for name, proc in procs.items():
        try:
            proc.wait(max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            print(f"[repho_graph] {name} did not stop; killing it", file=sys.stderr, flush=True)
            proc.kill()
            proc.wait(5)


def stop_trackers_first(procs: dict[str, subprocess.Popen], tracker_timeout_s: float = 120.0) -> None:
    """On Ctrl-C: SIGINT the trackers alone, so that each finishes its iteration and the forward one
    publishes the best refined sequence so far; the recorder then stops on it by itself (``stop_on_topic``),
    given up to 15 s."""
    trackers = {n: p for n, p in procs.items() if n.startswith("tracker_") and p.poll() is None}
    if not trackers:
        return
    print("[repho_graph] stopping the trackers: each writes its best result so far", file=sys.stderr, flush=True)
    stop_all(trackers, tracker_timeout_s)
    recorder = procs.get("recorder_node")
    if recorder is not None:
        try:
            recorder.wait(15.0)
        except subprocess.TimeoutExpired:
            pass


def run_graph(args) -> int:
    """Start the graph, wait for the recorded result, stop everything; returns the exit code."""
    import tempfile

    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    params_dir = tempfile.TemporaryDirectory(prefix="repho_graph_")
    params_file = resolve_params(args.params_file or GRAPH_YAML, Path(params_dir.name) / "graph.yaml")
    procs: dict[str, subprocess.Popen] = {}
    interrupted = 0  # the stop signal's number

    def on_signal(signum, _frame):
        nonlocal interrupted
        interrupted = interrupted or signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    code = 0
    try:
        env = node_env()
        specs = graph_specs(args)
        preset, method, _ = graph_method(args)
        trackers = [s.name for s in specs if s.module == "tracker_node"]
        print(f"[repho_graph] method {method} of preset {preset}: {' + '.join(trackers)}", flush=True)
        for spec in specs:
            procs[spec.name] = subprocess.Popen(
                node_command(spec, params_file), env=env, start_new_session=True
            )  # Ctrl-C reaches us, we forward it
        print(f"[repho_graph] started {', '.join(procs)}; recording the refined sequence to {out}", flush=True)
        deadline = t0 + args.timeout_s if args.timeout_s else None
        while not interrupted:
            rec = procs["recorder_node"].poll()
            if rec is not None:
                code = rec
                break
            failed = [(n, p.returncode) for n, p in procs.items() if p.poll() not in (None, 0)]
            if failed:
                name, code = failed[0]
                print(f"[repho_graph] {name} exited with code {code}; stopping the graph", file=sys.stderr, flush=True)
                break
            if deadline is not None and time.monotonic() > deadline:
                print(
                    f"[repho_graph] timed out after {args.timeout_s:g} s; stopping the graph",
                    file=sys.stderr,
                    flush=True,
                )
                code = 124
                break
            time.sleep(0.2)
    finally:
        if interrupted:
            stop_trackers_first(procs)
        stop_all(procs)
        params_dir.cleanup()
        for s, h in old.items():
            signal.signal(s, h)
    if interrupted:
        if out.exists():
            print(f"[repho_graph] interrupted; the recorder wrote the best result so far to {out}", flush=True)
        return 128 + interrupted
    wall = time.monotonic() - t0
    if code == 0:
        print(f"[repho_graph] done in {wall:.1f} s: {out}", flush=True)
        if not args.no_metrics:
            print_metrics(args.source, out)
    return code


def print_metrics(source: str | None, recorded: Path) -> None:
    """Before/after metric table when the source bag carries the ground truth."""
    from msg_adapters.bagfile import bag_info, read_sequences
    from repho_ros.nodes.kinematics_publisher import default_source

    src = Path(source) if source else default_source()
    if src.suffix != ".mcap" or "/repho/ground_truth" not in bag_info(src)["sequences"]:
        print("[repho_graph] no ground truth in the source; metric table skipped", flush=True)
        return
    try:
        from repho_ros.metrics import evaluate
    except ImportError:
        print("[repho_graph] metrics module not available; metric table skipped", flush=True)
        return
    seqs = read_sequences(src, ["/repho/kinematic", "/repho/ground_truth"])
    refined = read_sequences(recorded, ["/repho/refined"])["/repho/refined"]
    gt, noisy = seqs["/repho/ground_truth"], seqs["/repho/kinematic"]
    rows = {"kinematic": evaluate(gt, noisy), "refined": evaluate(gt, refined)}
    keys = [k for k in rows["kinematic"] if isinstance(rows["kinematic"][k], (int, float))]
    print(f"{'':10s}" + "".join(f"{k:>11s}" for k in keys))
    for name, vals in rows.items():
        print(f"{name:10s}" + "".join(f"{float(vals[k]):11.3f}" for k in keys), flush=True)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="repho_graph", description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--source", default=None, help="sequence file or bag to refine (default: the bundled sample bag)")
    p.add_argument("--output", default="refined.mcap", help="the recorded bag")
    p.add_argument("--params-file", default=None, help=f"parameters of all nodes (default {GRAPH_YAML})")
    p.add_argument("--preset", default=None, help="refine preset of every node (cpu, test; default: graph.yaml)")
    p.add_argument(
        "--method",
        default=None,
        help="method of every node: a Table 3 row (naive, adaptive, "
        "adaptive_updates, dual_init_only, dual_shared, full) or preset (default: graph.yaml)",
    )
    p.add_argument(
        "--live-period-s",
        type=float,
        default=None,
        help="live results: at most one refined revision per this many seconds (< 0 = final only)",
    )
    p.add_argument("--max-seconds", type=float, default=None, help="training budget per tracker [s]")
    p.add_argument("--max-samples", type=int, default=None, help="sample budget per tracker")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--rate", type=float, default=None, help="publisher real-time factor (0 = as fast as possible)")
    p.add_argument("--policy", default=None, help="checkpoint: forward tracker refines by inference only")
    p.add_argument(
        "--live",
        action="store_true",
        help="live mode: the publisher replays in real time (rate 1 unless --rate), the forward tracker publishes "
        "each frame simulated at once under /repho/live (revision 0, 0.5 s behind), then trains as usual",
    )
    p.add_argument("--no-backward", action="store_true", help="forward tracker only, whatever the method's dual mode")
    p.add_argument("--no-metrics", action="store_true", help="skip the before/after metric table")
    p.add_argument("--timeout-s", type=float, default=0.0, help="stop the graph after this long (0 = no limit)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from repho_ros.errors import RephoError

    try:
        return run_graph(args)
    except RephoError as exc:
        print(f"repho_graph: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
