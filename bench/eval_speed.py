"""Speed and memory of the metric suite: one noisy reconstruction of a 300-frame sequence.

    .venv/bin/python bench/eval_speed.py [--frames 300] [--threads 2] [--body-points N] [--chamfer-queries N]

Prints the time of a cold call (object SDF built), a warm call (SDF cached, e.g. the next method of
the same sequence) and the peak resident memory. Target: <= 10 s and < 2 GB on 2 cores.
The scene: the built-in body waving its arms around a held object (a ~2k-face capsule), with the
reconstruction jittered in pose, root and object (a few cm, like a kinematic estimate).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import time

import numpy as np
import trimesh

from repho_ros.body.skeleton import CANONICAL_TO_ZUP, Skeleton
from repho_ros.data.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from repho_ros.data.sequence import HOISequence, HumanMotion, ObjectMotion
from repho_ros.metrics import MetricsConfig, evaluate


def scene(num_frames: int, seed: int = 0) -> HOISequence:
    """Ground truth: arms swinging, a capsule held between the hands, moving with them."""
    rng = np.random.default_rng(seed)
    skel = Skeleton.mean_shape()
    t = np.arange(num_frames) / 30.0
    pose = np.zeros((num_frames, 52, 3))
    pose[:, 0] = matrix_to_axis_angle(CANONICAL_TO_ZUP)
    swing = 0.6 * np.sin(2 * np.pi * 0.4 * t)
    pose[:, 16, 1], pose[:, 17, 1] = 1.2 + swing, -1.2 - swing  # shoulders: arms forward
    pose[:, 18, 1], pose[:, 19, 1] = 0.4, -0.4  # elbows
    trans = np.tile([0.0, 0.0, 0.9857] - skel.pelvis_rest_m, (num_frames, 1))
    trans[:, 0] += 0.2 * np.sin(2 * np.pi * 0.1 * t)
    pos, _ = skel.forward_kinematics(pose, trans)
    centre = 0.5 * (pos[:, 20] + pos[:, 21]) + np.array([0.0, -0.05, -0.03])
    mesh = trimesh.creation.capsule(height=0.25, radius=0.1, count=[32, 32])
    mesh.apply_translation(-mesh.vertices.mean(axis=0))
    rot = axis_angle_to_matrix(np.stack([np.zeros_like(t), 0.3 * np.sin(t), 0.1 * t], axis=1))
    return HOISequence(
        name="bench",
        fps=30.0,
        frame_times_s=t,
        valid=np.ones(num_frames, bool),
        human=HumanMotion(pose, rng.normal(size=10) * 0.0, trans, "neutral"),
        obj=ObjectMotion("capsule", mesh, rot, centre, 1.0),
    )


def noisy(gt: HOISequence, seed: int = 1) -> HOISequence:
    rng = np.random.default_rng(seed)
    out = gt.copy()
    out.human.pose_aa[:, 1:22] += rng.normal(size=out.human.pose_aa[:, 1:22].shape) * 0.05
    out.human.trans_m += rng.normal(size=out.human.trans_m.shape) * 0.02
    out.obj.trans_m += rng.normal(size=out.obj.trans_m.shape) * 0.03
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--threads", type=int, default=MetricsConfig.num_threads)
    ap.add_argument("--body-points", type=int, default=MetricsConfig.body_points)
    ap.add_argument(
        "--chamfer-queries",
        type=int,
        default=MetricsConfig.chamfer_queries,
        help="0 = every point queries (full Chamfer sums)",
    )
    args = ap.parse_args()
    cfg = dataclasses.replace(
        MetricsConfig(), num_threads=args.threads, body_points=args.body_points, chamfer_queries=args.chamfer_queries
    )
    gt = scene(args.frames)
    pred = noisy(gt)
    t0 = time.perf_counter()
    res = evaluate(gt, pred, cfg)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    evaluate(gt, pred, cfg)
    warm = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        f"frames={args.frames} body_points={cfg.body_points} object_points={cfg.object_points} "
        f"chamfer_queries={cfg.chamfer_queries} threads={cfg.num_threads} cpus={os.cpu_count()} "
        f"load1={os.getloadavg()[0]:.2f}"
    )
    print(f"cold (SDF built): {cold:.2f} s   warm (SDF cached): {warm:.2f} s   peak RSS: {rss_mb:.0f} MB")
    print("target: <= 10 s, < 2048 MB -> " + ("OK" if cold <= 10.0 and rss_mb < 2048 else "MISSED"))
    print("metrics: " + ", ".join(f"{k}={'-' if v is None else f'{v:.3g}'}" for k, v in res.items()))


if __name__ == "__main__":
    main()
