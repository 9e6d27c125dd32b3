"""Synthetic human-object interactions: procedural objects, a ground-truth generator and a
VisTracker-like noise model (ROS-free).

Public API: :data:`KINDS` (+ :data:`KIND_DESCRIPTIONS`, :data:`KIND_OBJECTS`), :func:`generate`
(+ :class:`SynthConfig`), :class:`NoiseConfig`, :func:`apply_noise`, :func:`make_object`,
:data:`OBJECT_NAMES`, :data:`KNOWN_OBJECT_NAMES`, :func:`gt_hand_contact`.
"""

from repho_ros.synth.contacts import gt_hand_contact, penetration_depth
from repho_ros.synth.generator import KIND_DESCRIPTIONS, KIND_OBJECTS, KINDS, SynthConfig, generate
from repho_ros.synth.noise import NoiseConfig, apply_noise
from repho_ros.synth.objects import KNOWN_OBJECT_NAMES, OBJECT_NAMES, make_object, template_sdf

__all__ = [
    "KINDS",
    "KIND_DESCRIPTIONS",
    "KIND_OBJECTS",
    "KNOWN_OBJECT_NAMES",
    "NoiseConfig",
    "OBJECT_NAMES",
    "SynthConfig",
    "apply_noise",
    "generate",
    "gt_hand_contact",
    "make_object",
    "penetration_depth",
    "template_sdf",
]
