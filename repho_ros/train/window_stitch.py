"""One physically continuous motion from the policies of several windows (``windows.py``).

The rollout starts as a single-sequence refinement does: window 0's policy from frame 0 of its tracked
reference. At window k's switch frame the simulated state is handed over as it is: qpos, qvel, the
constraint solver's warm start and the environment's hand-contact counter (:class:`HandedState`) become the
start of window k + 1's policy at that frame (its own reference and frame numbering), so the motion goes on
without a jump; the step after the switch is one ordinary simulator step, driven by the next policy. Where a
rollout fails, the frames of its collapse (``invalid_tail_steps``) are invalid and the next rollout starts at
the next frame from the best state the window that drives it knows there (``output.restart_states``), as
``output.rollout_segments`` does within one sequence.
"""

from __future__ import annotations

import contextlib
import copy
from dataclasses import dataclass, field

import numpy as np

from repho_ros.train.output import RefinedRollout, restart_states


@dataclass
class HandedState:
    """The simulated state of one world at one frame, as handed to the next window's policy.

    Attributes:
        qpos: (nq,) generalised positions; qvel: (nv,) velocities (forward time).
        warmstart: (nv,) or None, the constraint solver's warm start (MuJoCo ``qacc_warmstart``).
        contact_lost_steps: steps in a row a hand with reference contact had none (a termination counter).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    warmstart: np.ndarray | None = None
    contact_lost_steps: int = 0


@dataclass
class Piece:
    """One rollout of one window: states (L, nq) / (L, nv) at window-local ``frames`` (L,), reset state first."""

    qpos: np.ndarray
    qvel: np.ndarray
    frames: np.ndarray
    terminated: bool
    handed: HandedState | None = None


class WindowRoller:
    """A window's forward policy (as loaded in ``refiner`` now) rolled deterministically in one world of its own,
    tracking ``refiner.reference``; restarts after a failure start from ``restart_states`` of its buffer."""

    def __init__(self, refiner):
        from repho_ros.sim import TrackingEnv
        from repho_ros.train.learner import deterministic_policy

        train_env = refiner.envs["forward"]
        cfg = copy.deepcopy(train_env.cfg)
        cfg.max_episode_steps = len(refiner.reference.qpos) + 1  # no time-out: the window's end or a failure
        cfg.num_threads, cfg.record_rollouts = 1, True
        self.env = TrackingEnv(refiner.hoi_model, refiner.reference, cfg, 1, 0, "forward", train_env.kernels)
        self.env.held_up, self.env.follow_tol_m = train_env.held_up, train_env.follow_tol_m
        self.policy = deterministic_policy(refiner.policies.for_direction("forward"))
        self.restart_qpos, self.restart_qvel = restart_states(refiner.reference, refiner.buffer)

    def restart_state(self, frame: int) -> HandedState:
        """The state a restart at window-local ``frame`` starts from."""
        return HandedState(self.restart_qpos[frame].copy(), self.restart_qvel[frame].copy())

    def roll(self, start: int, state: HandedState | None, stop: int) -> Piece:
        """Roll from window-local frame ``start`` (at ``state``, or the reference state) until a failure, the
        window's last frame, or frame ``stop``; at ``stop`` the simulated state is returned as ``handed``."""
        env = self.env
        states = None if state is None else (state.qpos[None], state.qvel[None])
        env.reset_to(np.zeros(1, np.int64), np.array([start]), states)
        if state is not None:
            env.contact_lost_steps[0] = int(state.contact_lost_steps)
            if state.warmstart is not None:
                env.worlds.warmstart[0] = state.warmstart
        env.recorder.pop()
        obs = env.get_observations()
        qs, vs, fs = [env.worlds.qpos[0].copy()], [env.worlds.qvel[0].copy()], [start]
        while True:
            obs, _, done, _ = env.step(self.policy(obs))
            if bool(done[0]):
                rec = env.recorder.pop()[0]
                return Piece(rec.qpos, rec.qvel, np.asarray(rec.frames, np.int64), bool(rec.terminated))
            row = int(env.row[0])
            qs.append(env.worlds.qpos[0].copy())
            vs.append(env.worlds.qvel[0].copy())
            fs.append(row)
            if row >= stop:
                handed = HandedState(
                    qs[-1].copy(), vs[-1].copy(), env.worlds.warmstart[0].copy(), int(env.contact_lost_steps[0])
                )
                return Piece(np.array(qs), np.array(vs), np.array(fs, np.int64), False, handed)


@dataclass
class Stitched:
    """The stitched rollout: ``rollout`` (qpos, valid, segments, SR-B over the whole sequence), the simulated
    velocities ``qvel`` (T, nv) (zero where no rollout was), and per switch passed the ``handovers``
    (``{"frame", "from", "to", "qpos", "qvel"}``: the state window ``from`` reached and window ``to`` started
    from)."""

    rollout: RefinedRollout
    qvel: np.ndarray
    handovers: list[dict] = field(default_factory=list)


def stitch(
    plan, open_window, input_qpos: np.ndarray, *, invalid_tail_steps: int, restart_after_failure: bool
) -> Stitched:
    """Roll the windows of ``plan`` (a :class:`~repho_ros.train.windows.WindowPlan`) out as one motion.

    Args:
        open_window: ``k -> context manager`` giving window k's :class:`WindowRoller` (None: the window has no
            policy, its frames keep the input); windows are opened in order, each once, and closed before the
            next opens (one window's refiner in memory at a time).
        input_qpos: (T, nq) the kinematic input, kept at frames no rollout covers validly.
        invalid_tail_steps, restart_after_failure: as ``output.rollout_segments``.
    """
    t_total = plan.num_frames
    qpos_out = input_qpos.copy()
    qvel_out = np.zeros((t_total, 0))
    valid = np.zeros(t_total, bool)
    segments: list[tuple[int, int, bool]] = []
    handovers: list[dict] = []
    frame, state, seg_start, failed, reached = 0, None, 0, False, False
    with contextlib.ExitStack() as stack:
        open_k, roller = -1, None
        while frame < t_total - 1:
            k = plan.owner(frame)
            if k != open_k:
                stack.close()
                roller, open_k = stack.enter_context(open_window(k)), k
            if roller is None:  # a window without a policy: its frames keep the input, the next one restarts
                if k == plan.count - 1:
                    break
                frame, state, seg_start = plan.end_of(k), None, plan.end_of(k)
                continue
            first = int(plan.starts[k])
            if state is None and frame > 0:
                state = roller.restart_state(frame - first)
            piece = roller.roll(frame - first, state, plan.end_of(k) - first)
            frames = piece.frames + first
            if qvel_out.shape[1] == 0:
                qvel_out = np.zeros((t_total, piece.qvel.shape[1]))
            qpos_out[frames], qvel_out[frames] = piece.qpos, piece.qvel
            if piece.terminated:
                keep = len(frames) - invalid_tail_steps
                valid[frames[: max(keep, 0)]] = True
                segments.append((seg_start, int(frames[-1]), True))
                failed = True
                if not restart_after_failure:
                    break
                frame, state, seg_start = int(frames[-1]) + 1, None, int(frames[-1]) + 1
                continue
            valid[frames] = True
            if piece.handed is None:  # the sequence's last frame
                segments.append((seg_start, int(frames[-1]), False))
                reached = int(frames[-1]) == t_total - 1
                break
            frame, state = int(frames[-1]), piece.handed
            handovers.append({"frame": frame, "from": k, "to": k + 1, "qpos": state.qpos, "qvel": state.qvel})
    rollout = RefinedRollout(qpos_out, valid, segments, sr_b=reached and not failed)
    return Stitched(rollout, qvel_out, handovers)
