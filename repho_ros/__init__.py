"""RePHO-ROS: physically plausible human-object interactions from noisy kinematic reconstructions.

The core (everything outside ``repho_ros.nodes`` and ``msg_adapters``) is ROS-free.
"""

__version__ = "0.1.0"
