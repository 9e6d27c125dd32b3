"""Launch the RePHO graph with a full ROS 2 install: ``ros2 launch repho_ros repho_graph.launch.py``.

Arguments: ``source`` (sequence file or bag; empty = bundled sample), ``output`` (recorded bag),
``preset`` and ``method`` (refine preset and Table 3 row or ``preset``, passed to every node; empty =
graph.yaml's ``/**`` block), ``mode`` (``live``: the forward tracker publishes each frame simulated as
it arrives under ``/repho/live``; give the publisher ``rate:=1`` in the params file), ``params_file``
(default: the package's config/graph.yaml). The method's
dual mode decides the trackers, as in ``repho_graph``: ``two`` = forward + backward trackers, one core
each; otherwise the forward tracker alone on every core. Pip installs without ros2 launch use the
equivalent ``repho_graph`` runner.
"""

import os
from types import SimpleNamespace

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

PACKAGE = "repho_ros"
#: Same as repho_graph: the trackers take one core each, so BLAS/OpenMP pools must not spin.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}


def _nodes(context):
    import tempfile

    from repho_ros.nodes.configs import graph_tracker_nodes
    from repho_ros.nodes.graph_runner import graph_method, resolve_params

    source = LaunchConfiguration("params_file").perform(context)
    args = SimpleNamespace(
        params_file=source,
        preset=LaunchConfiguration("preset").perform(context) or None,
        method=LaunchConfiguration("method").perform(context) or None,
    )
    preset, method, refine_config = graph_method(args)
    # the /** block folded into the node blocks, so that the parameters below override the file
    params = str(resolve_params(source, os.path.join(tempfile.mkdtemp(prefix="repho_launch_"), "graph.yaml")))
    directions = graph_tracker_nodes(preset, method, refine_config)
    graph_wide = {"refine_preset": preset, "method": method}
    alone = {} if "backward" in directions else {"physics_threads": 0}  # a lone tracker uses every core
    nodes = [
        Node(
            package=PACKAGE,
            executable="recorder_node",
            name="recorder_node",
            output="screen",
            parameters=[params, {"output": LaunchConfiguration("output"), "overwrite": True}],
        ),
        Node(
            package=PACKAGE,
            executable="buffer_node",
            name="buffer_node",
            output="screen",
            parameters=[params, graph_wide],
        ),
        Node(
            package=PACKAGE,
            executable="tracker_node",
            name="tracker_forward",
            output="screen",
            additional_env=THREAD_ENV,
            parameters=[params, dict(graph_wide, direction="forward", mode=LaunchConfiguration("mode"), **alone)],
        ),
    ]
    if "backward" in directions:
        nodes.append(
            Node(
                package=PACKAGE,
                executable="tracker_node",
                name="tracker_backward",
                output="screen",
                additional_env=THREAD_ENV,
                parameters=[params, dict(graph_wide, direction="backward")],
            )
        )
    nodes.append(
        Node(
            package=PACKAGE,
            executable="kinematics_publisher",
            name="kinematics_publisher",
            output="screen",
            parameters=[params, {"source": LaunchConfiguration("source")}],
        )
    )
    return nodes


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    args = [
        DeclareLaunchArgument("source", default_value="", description="sequence file or MCAP bag to refine"),
        DeclareLaunchArgument("output", default_value="refined.mcap", description="recorded bag of the result"),
        DeclareLaunchArgument(
            "preset", default_value="", description="refine preset (config/refine.yaml); empty = graph.yaml's"
        ),
        DeclareLaunchArgument("method", default_value="", description="Table 3 row or preset; empty = graph.yaml's"),
        DeclareLaunchArgument(
            "mode", default_value="offline", description="live: the forward tracker also publishes /repho/live"
        ),
        DeclareLaunchArgument("params_file", default_value=os.path.join(share, "config", "graph.yaml")),
    ]
    return LaunchDescription(args + [OpaqueFunction(function=_nodes)])
