"""Refine a whole data set: one Ray task per sequence, a resumable manifest, pooled tables. ROS-free.

Public API: :func:`run_batch` with :class:`BatchOptions` and :class:`RefineSettings` (what
``repho batch`` runs), :func:`discover` (the sequences of the inputs), :class:`Manifest`.
See docs/BATCH.md.
"""

from repho_ros.batch.discover import SequenceInput, discover, ground_truth_index, load_unit, match_ground_truth
from repho_ros.batch.manifest import Manifest, OutputLock
from repho_ros.batch.runner import BatchOptions, run_batch
from repho_ros.batch.task import RefineSettings, refine_task

__all__ = [
    "BatchOptions",
    "Manifest",
    "OutputLock",
    "RefineSettings",
    "SequenceInput",
    "discover",
    "ground_truth_index",
    "load_unit",
    "match_ground_truth",
    "refine_task",
    "run_batch",
]
