"""Speed and invariant margins of the synthetic data: ``python bench/synth_speed.py [--seeds N]``.

Prints, per kind, the generation and noise times per sequence, the sequence lengths, which motion
variants were needed, and the worst invariant measurements (limits: hand gap 1 cm, penetration 1 cm,
object floor error 5 mm, foot slide 2 cm). Target: generation well under a second per sequence.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from repho_ros.synth import KINDS, apply_noise, generate
from repho_ros.synth.invariants import measure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    generate("turn_ball", 0)  # warm the caches (hand points, templates)
    print(f"{'kind':10s} {'gen mean/max [s]':>17s} {'noise [s]':>9s} {'length [s]':>11s} variants  worst (cm): "
          "hand gap, penetration, floor, foot slide")
    for kind in KINDS:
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
        print(f"{kind:10s} {np.mean(gen):8.2f}/{np.max(gen):<8.2f} {np.mean(noise):9.3f} "
              f"{min(length):5.1f}-{max(length):<5.1f} {np.bincount(variants).tolist()!s:9s} "
              f"{100 * worst['hand_gap_m']:.2f}, {100 * worst['penetration_m']:.2f}, "
              f"{100 * worst['floor_error_m']:.2f}, {100 * worst['foot_slide_m']:.2f}")


if __name__ == "__main__":
    main()
