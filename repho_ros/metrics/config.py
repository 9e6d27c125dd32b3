"""Settings of the metric suite (``repho eval``); defaults are the paper's values where it gives one."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import doc_field


@dataclass
class MetricsConfig:
    """Thresholds, windows, sample counts and SDF resolution of :func:`repho_ros.metrics.evaluate`."""

    contact_thresh_m: float = doc_field(
        0.01, "a human point touches the object when its signed distance is below this [m] (paper: 1 cm)"
    )
    ground_contact_m: float = doc_field(
        0.01, "the object touches the floor when its lowest vertex is below this height [m] (paper: unstated)"
    )
    pen_min_m: float = doc_field(
        1e-4, "a frame penetrates when its deepest human point is deeper than this [m] (numerical floor)"
    )
    interaction_lift_m: float = doc_field(
        0.1, "IntKeep: the GT object is held up when its lowest point is higher than this [m] (metrics/interaction.py)"
    )
    interaction_speed_mps: float = doc_field(
        0.1, "IntKeep: the GT object moves (pushed, dragged) when its centre is faster than this [m/s]"
    )
    interaction_keep_m: float = doc_field(
        0.2, "IntKeep: the reconstructed object's centre must be within this of the GT's [m]"
    )
    window_frames: int = doc_field(10, "frames per similarity-alignment window of CD-H/CD-O (paper: 10)")
    sr_min_seconds: float = doc_field(2.0, "SR-F ignores successful runs shorter than this [s] (paper: 2 s)")
    body_points: int = doc_field(
        10000, "points sampled on the body shapes: the human 'vertices' of all metrics (VisTracker: 10k)"
    )
    object_points: int = doc_field(
        10000, "points sampled on the object template for CD-O and the alignment (VisTracker: 10k)"
    )
    chamfer_queries: int = doc_field(
        2000,
        "points per set whose nearest-neighbour distances estimate each Chamfer mean (evenly spread over "
        "the part/face-ordered samples; neighbours are searched among all points); 0 = all points",
    )
    body_seed: int = doc_field(0, "seed of the body surface sampling")
    object_seed: int = doc_field(0, "seed of the object surface sampling")
    jerk_max_vertices: int = doc_field(
        5000, "ObjJerk uses all template vertices up to this count, else a seeded subset of this size"
    )
    sdf_voxel_m: float = doc_field(0.01, "spacing of the coarse SDF grid used to filter queries [m, template units]")
    sdf_margin_m: float = doc_field(0.05, "the SDF grid extends this far beyond the template's bounds [m]")
    sdf_max_nodes: int = doc_field(64, "at most this many SDF grid nodes per axis (the spacing grows to fit)")
    sdf_samples: int = doc_field(20000, "dense surface samples that propose candidate triangles for exact distances")
    sdf_candidates: int = doc_field(8, "nearest surface samples whose triangles are tested per exact query")
    num_threads: int = doc_field(2, "threads for the per-frame nearest-neighbour (Chamfer) work")
    chunk_frames: int = doc_field(50, "frames processed together (bounds memory)")
