"""The calibrated noise defaults: a fixed-seed regression check of the metrics they produce.

The full calibration (every kind, several seeds, the paper's sample counts) is
``bench/calibrate_noise.py``; here two lift_box sequences (seeds 0 and 2, with the noise seeds
``repho synth`` uses), pooled like ``repho eval``, are evaluated with fewer metric points against the
calibration targets, widened to allow for two sequences and the coarser sampling (pooled over the
whole suite every value lands inside the unwidened targets; see the bench's table). Zero noise must
fail the same check.
"""

from dataclasses import asdict, replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from repho_ros.cli.synth import load_noise_config
from repho_ros.metrics import MetricsConfig, MetricTotals, compute_frame_metrics, totals_from_frames
from repho_ros.synth import NoiseConfig, apply_noise, generate

SEEDS = (0, 2)
CONFIG = Path(__file__).resolve().parent.parent / "config" / "noise.yaml"
#: Fewer points than the paper's 10k: CD reads ~10 % higher, contact terms barely change.
FAST = MetricsConfig(body_points=2000, object_points=2000, chamfer_queries=300, sdf_samples=10000)
#: The calibration targets (bench/calibrate_noise.py TARGETS), widened for one sequence.
WIDENED = {
    "CD-H": (3.5, 8.0),
    "CD-O": (6.0, 13.0),
    "ContRate-h": (0.35, 0.7),
    "ContDist-h": (5.0, 11.0),
    "ContDist-w": (5.0, 11.0),
    "Pen": (2.5, 8.0),
    "ObjFloat": (0.15, 0.6),
    "ObjJerk-held": (250.0, np.inf),
}


@cache
def gt(seed: int):
    return generate("lift_box", seed)


def metrics(noise: NoiseConfig | None) -> dict:
    """Pooled metrics of lift_box/SEEDS with ``noise`` (None: the GT against itself); ObjJerk also on the
    GT hold segments ("ObjJerk-held")."""
    own, held_tot = MetricTotals(), MetricTotals()
    for seed in SEEDS:
        seq = gt(seed)
        pred = seq if noise is None else apply_noise(seq, noise, np.random.default_rng([seed, 20260]))
        fm = compute_frame_metrics(seq, pred, FAST)
        held = np.zeros(seq.num_frames, bool)
        for start, stop in seq.meta["hold_segments"]:
            held[start:stop] = True
        own, held_tot = own + totals_from_frames(fm, None, FAST), held_tot + totals_from_frames(fm, held, FAST)
    out = own.result()
    out["ObjJerk-held"] = held_tot.result()["ObjJerk"]
    return out


def outside(values: dict) -> list[str]:
    return [k for k, (lo, hi) in WIDENED.items() if values[k] is None or not lo <= values[k] <= hi]


@pytest.mark.slow
def test_calibrated_defaults_land_in_the_widened_ranges_and_zero_noise_does_not():
    noisy = metrics(NoiseConfig())
    assert outside(noisy) == [], {k: noisy[k] for k in WIDENED}
    clean = metrics(NoiseConfig.zero())
    assert {"CD-H", "CD-O", "ContRate-h", "ContDist-h", "ObjFloat", "ObjJerk-held"} <= set(outside(clean))


def test_the_ground_truth_is_clean():
    own = metrics(None)
    assert own["CD-H"] < 1e-6 and own["CD-O"] < 1e-6 and own["ContRate-h"] == 1.0
    assert own["ContDist-h"] < 1.0  # GT contact points lie within the 1 cm threshold by definition
    assert own["Pen"] < 1.0 and own["ObjFloat"] < 0.02


def test_config_noise_yaml_holds_the_calibrated_defaults():
    loaded = asdict(load_noise_config(str(CONFIG)))
    loaded["occlusion_duration_s"] = tuple(loaded["occlusion_duration_s"])
    assert loaded == asdict(NoiseConfig())


def test_a_drifting_occluded_object_moves_away_from_the_person_and_never_down():
    cfg = replace(NoiseConfig.zero(), occlusion_rate_hz=1.0, occlusion_freeze_prob=0.0, occlusion_drift_mps=0.5)
    seq, checked = gt(SEEDS[0]), 0
    for seed in range(3):
        noisy = apply_noise(seq, cfg, seed)
        segs = noisy.meta["occlusions"]
        assert segs and all(s["mode"] == "drift" for s in segs)
        for s in segs:
            a, b = s["start"], s["stop"]
            if b - a < 2 or any(o is not s and o["start"] <= b and a <= o["stop"] + 6 for o in segs):
                continue  # overlapping segments add up; check lone ones
            step = noisy.obj.trans_m[b - 1] - seq.obj.trans_m[b - 1]
            away = seq.obj.trans_m[a, :2] - seq.human.trans_m[a, :2]
            assert np.linalg.norm(step) > 0.5 * (b - a) / 30 * 0.99  # 0.5 m/s for the segment's length
            assert step[:2] @ away >= 0.0 and step[2] >= -1e-9
            checked += 1
    assert checked >= 3
