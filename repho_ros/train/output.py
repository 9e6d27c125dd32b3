"""The refined sequence: deterministic forward rollouts converted back to SMPL-H + object poses.

Assembly: roll the forward policy out from frame 0 of the tracked reference (exactly the periodic
evaluation's rollout). If it fails at frame ``f`` (and ``restart_after_failure`` is on), restart at
``f + 1`` from the best state known for that frame (:func:`restart_states`: an updated buffer state,
else the tracked reference) and go on to the clip end. Frames simulated by a rollout that was still
alive are valid, except the last ``invalid_tail_steps`` before a failure (the collapse). Invalid frames
hold the kinematic input so the output always covers the clip; the ``valid`` mask says which frames are
physically refined. SR-B is 1 when the first rollout reaches the clip end; SR-F is the longest valid run
over the clip length, runs under 2 s ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.data.sequence import HOISequence


@dataclass
class RefinedRollout:
    """The restart loop's result.

    Attributes:
        qpos: (T, nq) simulated states where valid, the kinematic input elsewhere.
        valid: (T,) bool, the frames physically refined.
        segments: ``[(first frame, last frame, terminated)]`` per rollout, in order.
        sr_b: the first rollout reached the clip end.
    """

    qpos: np.ndarray
    valid: np.ndarray
    segments: list[tuple[int, int, bool]]
    sr_b: bool


def evaluation(env, policy, num_frames: int, fps: float) -> dict:
    """The periodic evaluation: a deterministic rollout of ``policy`` (obs -> actions) in ``env`` from its
    direction's first frame, on a clip of ``num_frames`` at ``fps`` [1/s]. Returns SR-B, SR-F, ``frames``
    (states visited), ``terminated``, the ``last_frame`` reached and ``failed_by``, the termination rules
    that ended it (comma-separated; empty when it reached the end)."""
    from repho_ros.metrics import success_rates

    qpos, frames, terminated = env.evaluate_rollout(policy, start_frame=None)
    valid = np.zeros(num_frames, bool)
    valid[np.asarray(frames, np.int64)] = True
    rates = success_rates(valid, fps)
    return {
        "SR-B": float(rates["SR-B"]),
        "SR-F": float(rates["SR-F"]),
        "frames": int(len(frames)),
        "terminated": bool(terminated),
        "last_frame": int(frames[-1]),
        "failed_by": ",".join(env.last_eval_failure),
    }


def restart_states(reference, buffer) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the state a restart there starts from: ``buffer``'s best updated state where it has one,
    else the tracked forward ``reference``'s. Returns qpos (T, nq), qvel (T, nv)."""
    num_frames = len(reference.qpos)
    has, upd_q, upd_v = buffer.initial_states(np.arange(num_frames))
    if upd_q is None:
        return reference.qpos, reference.qvel
    return np.where(has[:, None], upd_q, reference.qpos), np.where(has[:, None], upd_v, reference.qvel)


def rollout_segments(
    env,
    policy,
    input_qpos: np.ndarray,
    restart_qpos: np.ndarray,
    restart_qvel: np.ndarray,
    *,
    invalid_tail_steps: int,
    restart_after_failure: bool,
) -> RefinedRollout:
    """Run the restart loop with ``policy`` (obs -> actions) in the forward ``env``.

    Args:
        input_qpos: (T, nq) the kinematic input, kept at frames no rollout covers validly.
        restart_qpos, restart_qvel: (T, nq), (T, nv) the start state of a restart at each frame
            (:func:`restart_states`); the first rollout starts as the evaluation does, from the tracked
            reference's first frame.
        invalid_tail_steps: frames before a failure that are not valid (the collapse).
        restart_after_failure: go on after a failure from the next frame; else stop at the first.
    """
    t_total = len(input_qpos)
    qpos_out = input_qpos.copy()
    valid = np.zeros(t_total, bool)
    segments: list[tuple[int, int, bool]] = []
    start, sr_b = 0, False
    while start < t_total - 1:
        state = None if start == 0 else (restart_qpos[start], restart_qvel[start])
        qpos, frames, terminated = env.evaluate_rollout(policy, start_frame=start, state=state)
        frames = np.asarray(frames, np.int64)
        qpos_out[frames] = qpos
        keep = len(frames) - (invalid_tail_steps if terminated else 0)
        valid[frames[: max(keep, 0)]] = True
        segments.append((int(frames[0]), int(frames[-1]), bool(terminated)))
        if not segments[1:]:
            sr_b = (not terminated) and int(frames[-1]) == t_total - 1
        if not terminated or not restart_after_failure:
            break
        start = int(frames[-1]) + 1
    return RefinedRollout(qpos_out, valid, segments, sr_b)


def assemble_refined(
    seq: HOISequence, hoi_model, rollout: RefinedRollout, *, iteration: int, samples: int
) -> tuple[HOISequence, dict]:
    """The refined :class:`HOISequence` of input ``seq`` (valid mask = refined frames; ``meta`` records the
    success rates, segments and the training ``iteration`` / ``samples`` it came from) and
    ``{"SR-B", "SR-F", "valid_fraction", "segments"}``. ``hoi_model`` is the sequence's MuJoCo model."""
    from repho_ros.metrics import success_rates
    from repho_ros.sim import qpos_to_seq

    valid = rollout.valid
    out = qpos_to_seq(rollout.qpos, seq, hoi_model)
    out.valid = valid.copy()
    rates = success_rates(valid, seq.fps)
    result = {
        "SR-B": 1.0 if rollout.sr_b else 0.0,
        "SR-F": float(rates["SR-F"]),
        "valid_fraction": float(valid.mean()),
        "segments": rollout.segments,
    }
    out.meta = {
        **seq.meta,
        "refined_by": "repho",
        "source_sequence": seq.name,
        "SR-B": result["SR-B"],
        "SR-F": result["SR-F"],
        "segments": rollout.segments,
        "iterations": iteration,
        "samples": samples,
    }
    return out, result
