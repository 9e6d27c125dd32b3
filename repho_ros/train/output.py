"""The refined sequence: deterministic forward rollouts converted back to SMPL-H + object poses.

Assembly: roll the forward policy out from frame 0 of the tracked reference (exactly the periodic
evaluation's rollout). If it fails at frame ``f`` (and ``restart_after_failure`` is on), restart at
``f + 1`` from the best state known for that frame (an updated buffer state, else the tracked reference) and go on to
the clip end. Frames simulated by
a rollout that was still alive are valid, except the last ``invalid_tail_steps`` before a failure
(the collapse). Invalid frames hold the kinematic input so the output always covers the clip; the
``valid`` mask says which frames are physically refined. SR-B is 1 when the first rollout reaches
the clip end; SR-F is the longest valid run over the clip length, runs under 2 s ignored.
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.sequence import HOISequence


def rollout_segments(refiner, env, policy) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, bool]], bool]:
    """Run the restart loop. Returns qpos (T, nq), valid (T,), segments [(start, end, terminated)], sr_b."""
    cfg = refiner.cfg
    t_total = refiner.seq.num_frames
    qpos_out = refiner.base_reference.qpos.copy()
    valid = np.zeros(t_total, bool)
    segments: list[tuple[int, int, bool]] = []
    has, upd_q, upd_v = refiner.buffer.initial_states(np.arange(t_total))
    start, sr_b = 0, False
    while start < t_total - 1:
        if start == 0:
            state = None  # as Refiner.evaluate starts: the tracked reference's first frame
        elif upd_q is not None and has[start]:
            state = (upd_q[start], upd_v[start])
        else:
            state = (refiner.reference.qpos[start], refiner.reference.qvel[start])
        qpos, frames, terminated = env.evaluate_rollout(policy, start_frame=start, state=state)
        frames = np.asarray(frames, np.int64)
        qpos_out[frames] = qpos
        keep = len(frames) - (cfg.invalid_tail_steps if terminated else 0)
        valid[frames[: max(keep, 0)]] = True
        segments.append((int(frames[0]), int(frames[-1]), bool(terminated)))
        if not segments[1:]:
            sr_b = (not terminated) and int(frames[-1]) == t_total - 1
        if not terminated or not cfg.restart_after_failure:
            break
        start = int(frames[-1]) + 1
    return qpos_out, valid, segments, sr_b


def assemble_refined(refiner, env, policy) -> tuple[HOISequence, dict]:
    """The refined :class:`HOISequence` (valid mask = refined frames) and ``{"SR-B", "SR-F", ...}``."""
    from repho_ros.metrics import success_rates
    from repho_ros.sim import qpos_to_seq

    qpos, valid, segments, sr_b = rollout_segments(refiner, env, policy)
    out = qpos_to_seq(qpos, refiner.seq, refiner.hoi_model)
    out.valid = valid.copy()
    rates = success_rates(valid, refiner.seq.fps)
    result = {
        "SR-B": 1.0 if sr_b else 0.0,
        "SR-F": float(rates["SR-F"]),
        "valid_fraction": float(valid.mean()),
        "segments": segments,
    }
    out.meta = {
        **refiner.seq.meta,
        "refined_by": "repho",
        "source_sequence": refiner.seq.name,
        "SR-B": result["SR-B"],
        "SR-F": result["SR-F"],
        "segments": segments,
        "iterations": refiner.iteration,
        "samples": refiner.samples,
    }
    return out, result
