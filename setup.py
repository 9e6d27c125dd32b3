"""ament_python package setup: nodes install into lib/repho_ros so `ros2 run repho_ros <node>` works."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "repho_ros"

#: Node executables (lib/repho_ros/<name>) and the `repho` CLI.
NODES = {
    "kinematics_publisher": "repho_ros.nodes.kinematics_publisher:main",
    "tracker_node": "repho_ros.nodes.tracker_node:main",
    "buffer_node": "repho_ros.nodes.buffer_node:main",
    "recorder_node": "repho_ros.nodes.recorder_node:main",
    "repho_graph": "repho_ros.nodes.graph_runner:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["repho_ros", "repho_ros.*", "msg_adapters", "msg_adapters.*"]),
    # the shipped tracking prior (repho pretrain): refine.init_policy 'prior' finds it next to the code
    package_data={PACKAGE: ["models/prior.pt", "models/prior.json", "models/prior_resume.pt", "models/corpus.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/bags", glob("bags/*.mcap")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="RePHO-ROS developers",
    maintainer_email="repho@localhost",
    description="RePHO physically plausible HOI refinement as ROS 2 nodes",
    license="MIT",
    entry_points={
        "console_scripts": [f"{name}={target}" for name, target in NODES.items()] + ["repho=repho_ros.cli.main:main"],
    },
)
