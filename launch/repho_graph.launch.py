"""Launch the RePHO graph with a full ROS 2 install: ``ros2 launch repho_ros repho_graph.launch.py``.

Arguments: ``source`` (sequence file or bag; empty = bundled sample), ``output`` (recorded bag),
``preset`` (refine preset, cpu/test), ``params_file`` (default: the package's config/graph.yaml).
Pip installs without ros2 launch use the equivalent ``repho_graph`` runner.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "repho_ros"
#: Same as repho_graph: the trackers take one core each, so BLAS/OpenMP pools must not spin.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_WAIT_POLICY": "PASSIVE"}


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    args = [
        DeclareLaunchArgument("source", default_value="", description="sequence file or MCAP bag to refine"),
        DeclareLaunchArgument("output", default_value="refined.mcap", description="recorded bag of the result"),
        DeclareLaunchArgument("preset", default_value="cpu", description="refine preset (config/refine.yaml)"),
        DeclareLaunchArgument("params_file", default_value=os.path.join(share, "config", "graph.yaml")),
    ]
    params = LaunchConfiguration("params_file")
    preset = LaunchConfiguration("preset")
    nodes = [
        Node(package=PACKAGE, executable="recorder_node", name="recorder_node", output="screen",
             parameters=[params, {"output": LaunchConfiguration("output"), "overwrite": True}]),
        Node(package=PACKAGE, executable="buffer_node", name="buffer_node", output="screen",
             parameters=[params, {"refine_preset": preset}]),
        Node(package=PACKAGE, executable="tracker_node", name="tracker_forward", output="screen",
             additional_env=THREAD_ENV, parameters=[params, {"direction": "forward", "refine_preset": preset}]),
        Node(package=PACKAGE, executable="tracker_node", name="tracker_backward", output="screen",
             additional_env=THREAD_ENV, parameters=[params, {"direction": "backward", "refine_preset": preset}]),
        Node(package=PACKAGE, executable="kinematics_publisher", name="kinematics_publisher", output="screen",
             parameters=[params, {"source": LaunchConfiguration("source")}]),
    ]
    return LaunchDescription(args + nodes)
