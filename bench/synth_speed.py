"""Speed and invariant margins of the synthetic data: ``python bench/synth_speed.py [--seeds N] [--kinds a,b]``.

Prints, per kind (default: every kind of ``repho synth --list``), the generation and noise times per
sequence, the sequence lengths, which motion variants were needed, and the worst invariant
measurements over the seeds (limits: hand gap 1 cm, penetration 1 cm, object floor error 5 mm,
foot slide 2 cm, body below the floor 1 cm). Target: generation well under a few seconds per
sequence, every worst value under its limit.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from repho_ros.synth import KINDS, apply_noise, generate
from repho_ros.synth.invariants import LIMITS, measure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--kinds", default=",".join(KINDS), help="comma-separated kinds (default: all)")
    args = ap.parse_args()
    kinds = [k for k in args.kinds.split(",") if k]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        ap.error(f"unknown kinds {unknown}; known: {', '.join(KINDS)}")
    generate("turn_ball", 0)  # warm the caches (hand points, templates)
    print(
        f"{'kind':14s} {'gen mean/max [s]':>17s} {'noise [s]':>9s} {'length [s]':>11s} {'variants':12s} "
        "worst (cm): hand gap, penetration, floor, foot slide, below floor  ok"
    )
    start = time.perf_counter()
    for i, kind in enumerate(kinds):
        gen, noise, length, variants, worst = [], [], [], [], {}
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            seq = generate(kind, seed)
            t1 = time.perf_counter()
            apply_noise(seq, None, seed)
            t2 = time.perf_counter()
            gen.append(t1 - t0)
            noise.append(t2 - t1)
            length.append(seq.num_frames / seq.fps)
            variants.append(seq.meta["variant"])
            for key, val in measure(seq).items():
                worst[key] = max(worst.get(key, -np.inf), val)
        ok = all(worst[k] < v for k, v in LIMITS.items())
        print(
            f"{kind:14s} {np.mean(gen):8.2f}/{np.max(gen):<8.2f} {np.mean(noise):9.3f} "
            f"{min(length):5.1f}-{max(length):<5.1f} {np.bincount(variants).tolist()!s:12s} "
            f"{100 * worst['hand_gap_m']:.2f}, {100 * worst['penetration_m']:.2f}, "
            f"{100 * worst['floor_error_m']:.2f}, {100 * worst['foot_slide_m']:.2f}, "
            f"{100 * worst['body_below_floor_m']:.2f}  {'yes' if ok else 'NO'}",
            flush=True,
        )
        done = time.perf_counter() - start
        left = len(kinds) - i - 1
        if left:
            print(f"  ... {i + 1}/{len(kinds)} kinds, ETA {done / (i + 1) * left:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
