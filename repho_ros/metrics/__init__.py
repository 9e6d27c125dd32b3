"""The RePHO paper's evaluation metrics (Sec. 4.2), ROS-free.

Human points are ``MetricsConfig.body_points`` samples on the built-in body shapes (stand-ins for
the SMPL-H vertices), posed by forward kinematics; the object is its template mesh (watertight).
"Distance to the object" is the signed distance to the template surface (negative inside).

* **CD-H / CD-O** [cm]: per frame, the reconstruction is mapped onto the GT by the similarity
  (Umeyama) transform fitted on the combined human + object points of frames ``t .. t+w-1``
  (``w = window_frames = 10``, truncated at the end of a run of valid frames); then the Chamfer
  distance (sum of both directional mean nearest-neighbour distances) of the body points and of the
  object samples; averaged over frames. Each directional mean is estimated from
  ``chamfer_queries`` evenly spread points (neighbours searched among all points; 0 = all).
* **ContRate-h**: over GT frames with a hand point within 1 cm of the object, the fraction where the
  reconstruction also has one.
* **ContDist-h / -w** [cm]: for the GT points within 1 cm of the object, the mean distance of the
  same points to the reconstructed object; per frame, hand points (-h) or all (-w), averaged over
  frames that have such points.
* **Pen** [cm]: per frame the deepest human point inside the reconstructed object; averaged over
  frames that penetrate (0.0 when none does).
* **ObjFloat**: over frames whose GT object is off the ground, the fraction whose reconstructed
  object touches neither the ground (lowest point < 1 cm) nor the human (a point within 1 cm).
* **ObjJerk** [m/s^3]: ``|x[t+3] - 3x[t+2] + 3x[t+1] - x[t]| * fps^3`` per template vertex, mean over
  vertices and stencils.
* **SR-B / SR-F**: from the reconstruction's success mask ``valid``: whole sequence successful;
  longest successful run / length, runs under 2 s ignored.

Public API: :func:`evaluate`, :func:`success_rates`, :class:`MetricsConfig`, and for tables over
many sequences :func:`compute_frame_metrics` + :func:`totals_from_frames` (+ ``MetricTotals``).
"""

from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.evaluate import evaluate
from repho_ros.metrics.frames import FrameMetrics, check_pair, compute_frame_metrics
from repho_ros.metrics.success import longest_run, object_jerk, success_rates
from repho_ros.metrics.totals import METRIC_KEYS, MetricTotals, totals_from_frames

__all__ = [
    "METRIC_KEYS",
    "FrameMetrics",
    "MetricTotals",
    "MetricsConfig",
    "check_pair",
    "compute_frame_metrics",
    "evaluate",
    "longest_run",
    "object_jerk",
    "success_rates",
    "totals_from_frames",
]
