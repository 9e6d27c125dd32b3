"""Why does the deterministic evaluation fail? Train briefly (or load a run's checkpoint), then print the
forward evaluation rollout frame by frame: the interaction-graph ratio, the key-body and object errors,
pelvis and object heights against the reference, hand distances and contacts (simulated / reference),
the wrists in the object's frame (simulated / reference), the hands' contact forces, the contact-loss
counter, and the termination rules that end it.

    .venv/bin/python bench/experiments/eval_trace.py [--minutes 3] [--kind lift_box] [--gt-input] [--every 3]
                                         [--updates init_target|init|off] [--dual two|shared|off]
                                         [--input FILE.npz] [--checkpoint RUN/checkpoint.pt] [--config YAML]
                                         [--from-frame F]

``--checkpoint`` skips training and traces that checkpoint's forward policy on ``--input`` (a clip the
checkpoint was trained on, with the ``--config`` it was trained with).
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # bench/: refine_common
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
from refine_common import bundled_clip  # noqa: E402

from repho_ros.sim import TrackingEnv, termination  # noqa: E402
from repho_ros.train.config import load_refine_config  # noqa: E402
from repho_ros.train.learner import deterministic_policy  # noqa: E402
from repho_ros.train.refiner import Refiner  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--kind", default="lift_box")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gt-input", action="store_true")
    ap.add_argument("--every", type=int, default=3, help="print every N-th frame (and the last)")
    ap.add_argument("--updates", default=None, help="override buffer.kinematic_updates")
    ap.add_argument("--dual", default=None, help="override refine.dual")
    ap.add_argument("--input", default=None, help="a project .npz clip instead of the synthetic --kind")
    ap.add_argument("--checkpoint", default=None, help="trace this checkpoint instead of training")
    ap.add_argument("--config", default=None, help="another refine.yaml (the cpu preset of it is used)")
    ap.add_argument("--from-frame", type=int, default=0, help="print every frame from this one on")
    args = ap.parse_args()
    if args.input:
        from repho_ros.data.io_repho import load_sequence

        gt = noisy = load_sequence(args.input)
    else:
        gt, noisy = bundled_clip(args.kind, 0)
    over = {"max_seconds": 60.0 * args.minutes}
    if args.updates:
        over["buffer"] = {"kinematic_updates": args.updates}
    if args.dual:
        over["dual"] = args.dual
    cfg, env_cfg = load_refine_config("cpu", args.config, overrides={"refine": over})
    refiner = Refiner(gt if args.gt_input else noisy, cfg, env_cfg, seed=args.seed)
    if args.checkpoint:
        refiner.load(args.checkpoint)
    while not args.checkpoint and not refiner.finished:
        st = refiner.iterate()
        if st["evaluated"]:
            ev = refiner.last_eval
            print(
                f"it {st['iteration']}: SR-F {ev['SR-F']:.2f}, ends f{ev['last_frame']} {ev['failed_by']}", flush=True
            )
    fwd = refiner.envs["forward"]
    env = TrackingEnv(refiner.hoi_model, fwd.reference, fwd.cfg, 1, 0, "forward")
    policy = deterministic_policy(refiner.policies.for_direction("forward"))
    env.reset_to(np.zeros(1, np.int64), np.array([0]), None)
    obs, ref, key = env.get_observations(), env.reference, list(range(22))
    min_sq, floor = env_cfg.reward.interaction_min_sq_m2, env_cfg.termination.interaction_floor_m
    for k in range(ref.num_frames):
        obs, _, done, _ = env.step(policy(obs))
        s, row = env.sensed, int(env.row[0])
        if done[0]:  # the world was reset already: name the frame it failed at and the rules
            rules = [r for r, f in zip(termination.RULES, env.last_rule_flags[0]) if f] or ["unstable"]
            print(f"f{k + 1:3d} ended by: {', '.join(rules)}")
            break
        if k % args.every == 0 or k >= args.from_frame > 0:
            ratio = termination.interaction_ratio(s.d, env.tables.outcome.d_m[[row]], min_sq, floor)[0]
            body = np.linalg.norm(s.body_pos[0, key] - ref.body_pos[row, key], axis=-1).mean()
            print(
                f"f{row:3d} ratio {ratio:4.2f} body {body:.3f} m "
                f"obj {np.linalg.norm(s.obj_pos[0] - ref.obj_pos[row]):.3f} m"
                f" | pelvis z {s.body_pos[0, 0, 2]:.2f}/{ref.body_pos[row, 0, 2]:.2f} obj z {s.obj_pos[0, 2]:.2f}/"
                f"{ref.obj_pos[row, 2]:.2f} | hands {np.round(s.hand_dist[0], 3)}/{np.round(ref.hand_dist[row], 3)} m"
                f" c {s.c[0].astype(int)}/{ref.c[row].astype(int)} lost {env.contact_lost_steps[0]}"
                f" | wrists in object {wrists_in_object(s.body_pos[0], s.obj_pos[0], s.obj_rot[0])}"
                f"/{wrists_in_object(ref.body_pos[row], ref.obj_pos[row], ref.obj_rot[row])} m"
                f" force {np.round(s.hand_force_n[0], 0)} N"
            )
    return 0


def wrists_in_object(body_pos: np.ndarray, obj_pos: np.ndarray, obj_rot: np.ndarray) -> list:
    """The wrists (SMPL joints 20, 21) of joint positions (J, 3) in the frame of an object pose, rounded [m]."""
    return np.round((body_pos[[20, 21]] - obj_pos) @ obj_rot, 2).tolist()


if __name__ == "__main__":
    sys.exit(main())
