"""World-frame estimate on the independent corpus: ``python bench/world_frame_corpus.py [--clips N]``.

Writes N clips with ``test/independent_corpus.py`` (a path that does not use ``repho_ros.synth``),
loads each with ``repho_ros.formats.load_any`` as ``repho refine`` does, and prints p50 / p95 / max of:

* up error [deg] against the known camera pose;
* floor error [cm] against the floor convention (the built-in skeleton's planted soles in upright
  frames of the clean file placed with the known camera pose), below the person's mean pelvis;
* the lowest foot point at the first valid frame of the loaded clip [cm];
* the lowest foot point of the simulated reference at its first and last valid frames [cm], where the
  forward and backward policies start (``sim.grounding`` puts near feet on the floor; <= 3 cm wanted);
* the convention floor's offset from the true floor [cm] (the subject's legs against the built-in ones:
  nothing an estimate from the pose parameters can remove).

Targets (noisy files): p95 up <= 2 deg, p95 |floor| <= 2 cm. Also per kind and per format.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test.independent_corpus import evaluate_clip, refinement_end_feet_z, write_corpus  # noqa: E402


def _row(label: str, vals: np.ndarray, unit_scale: float = 1.0) -> str:
    v = np.abs(np.asarray(vals)) * unit_scale
    return f"{label:34s} {np.percentile(v, 50):7.2f} {np.percentile(v, 95):7.2f} {v.max():7.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="corpus folder (default: a temporary one)")
    args = ap.parse_args()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="world_corpus_"))
    t0 = time.perf_counter()
    recs = write_corpus(out, args.clips, seed=args.seed)
    print(f"wrote {len(recs)} clips to {out} in {time.perf_counter() - t0:.1f} s", flush=True)
    results = {"noisy": [], "clean": []}
    t0 = time.perf_counter()
    for i, rec in enumerate(recs):
        for variant in results:
            results[variant].append(evaluate_clip(rec, variant))
        results["noisy"][-1]["sim_end_feet_z_m"] = refinement_end_feet_z(rec, "noisy")
        if (i + 1) % 10 == 0:
            el = time.perf_counter() - t0
            print(
                f"  evaluated {i + 1}/{len(recs)} ({el:.0f} s, ETA {el / (i + 1) * (len(recs) - i - 1):.0f} s)",
                flush=True,
            )
    for variant, res in results.items():
        up = np.array([r["up_err_deg"] for r in res])
        floor = np.array([r["floor_err_m"] for r in res])
        first = np.array([r["first_foot_z_m"] for r in res])
        offset = np.array([r["convention_offset_m"] for r in res])
        warned = sum(r["warned"] > 0 for r in res)
        print(f"\n{variant} files ({len(res)} clips; warned on {warned})       p50     p95     max")
        print(_row("up error [deg]", up))
        print(_row("|floor error| [cm]", floor, 100))
        print(_row("|first-frame lowest foot| [cm]", first, 100))
        print(_row("|convention - true floor| [cm]", offset, 100))
        print(
            f"clips with the first-frame foot beyond 3 cm: {int((np.abs(first) > 0.03).sum())}"
            f" (min {100 * first.min():.1f} cm, max {100 * first.max():.1f} cm)"
        )
        if variant == "noisy":
            ends = np.array([r["sim_end_feet_z_m"] for r in res])
            print(_row("|refinement start/end foot| [cm]", ends.ravel(), 100))
            print(
                f"clips whose simulated reference starts or ends with a foot beyond 3 cm: "
                f"{int((np.abs(ends) > 0.03).any(axis=1).sum())} (the target is 0)"
            )
            for key in ("kind", "format"):
                for val in sorted({r[key] for r in res}):
                    sel = [r for r in res if r[key] == val]
                    u = np.array([r["up_err_deg"] for r in sel])
                    f = np.abs([r["floor_err_m"] for r in sel]) * 100
                    print(
                        f"  {val:16s} n={len(sel):3d} up p95 {np.percentile(u, 95):5.2f} deg, max {u.max():5.2f};"
                        f" floor p95 {np.percentile(f, 95):5.2f} cm, max {f.max():5.2f}"
                    )
            ok = np.percentile(up, 95) <= 2.0 and np.percentile(np.abs(floor), 95) <= 0.02
            print(f"target p95 up <= 2 deg and p95 floor <= 2 cm: {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
