"""Real input formats (VisTracker pickle, BEHAVE / InterCap parameters, object templates) and the
camera-to-world frame estimate. ROS-free.

Public API: :func:`load_any`, :func:`write_vistracker`, :func:`write_behave`,
:func:`estimate_world_frame` (plus the lower-level readers, :func:`transform_sequence` and
:func:`fit_floor`), and the user's world-frame override (:class:`WorldOverride`,
:func:`add_world_frame_arguments`, :func:`override_from_args`).
"""

from repho_ros.formats.behave import read_behave, write_behave
from repho_ros.formats.checks import FormatWarning
from repho_ros.formats.common import CAMERA_CONVENTION
from repho_ros.formats.dispatch import detect_format, load_any
from repho_ros.formats.templates import (
    BEHAVE_OBJECTS,
    INTERCAP_OBJECTS,
    load_template,
    object_from_sequence_name,
    template_filename,
)
from repho_ros.formats.transform import invert_rigid, rigid, transform_sequence
from repho_ros.formats.vistracker import read_vistracker, write_vistracker
from repho_ros.formats.world_frame import FloorFit, WorldFrameConfig, estimate_world_frame, fit_floor
from repho_ros.formats.world_override import WorldOverride, add_world_frame_arguments, override_from_args

__all__ = [
    "BEHAVE_OBJECTS",
    "CAMERA_CONVENTION",
    "FloorFit",
    "FormatWarning",
    "INTERCAP_OBJECTS",
    "WorldFrameConfig",
    "detect_format",
    "estimate_world_frame",
    "fit_floor",
    "invert_rigid",
    "load_any",
    "load_template",
    "object_from_sequence_name",
    "read_behave",
    "read_vistracker",
    "rigid",
    "template_filename",
    "transform_sequence",
    "write_behave",
    "write_vistracker",
    "WorldOverride",
    "add_world_frame_arguments",
    "override_from_args",
]
