"""The vectorised HOI tracking environment (rsl_rl ``VecEnv``).

One control step (``1 / control_hz``) = ``substeps`` physics steps in every world. Actions are
exp-map PD targets per hinged joint (N, 3 J): with ``residual_actions`` (default) the target of
joint j is ``R_ref,j(t+1) @ exp(action_scale * a_j)``, converted to the three hinge angles
(``ctrl = q_ref + wrap(euler(R_ref exp(.)) - euler(R_ref))``, so a zero action is exactly the
reference pose); otherwise ``exp(action_scale * a_j)`` alone. The observation is described in
``observations.py``; the reward is ``r_h r_o r_c r_d r_e`` (``rewards.py``); terminations are in
``termination.py``. The per-world work of a step (PD targets, sensing with the nearest-surface
queries, rewards and terminations, observations) is done by a backend chosen once at construction
(``backend.py``): the compiled single-threaded kernels, or with ``kernels=False`` the plain-numpy
versions (same results up to rounding). Its inputs are the reference's tables and the environment's
constants (``tables.py``). A world whose simulation goes unstable (MuJoCo warning, non-finite or huge
velocities) ends its episode as a failure and is reset alone; ``extras['log']['/sim/unstable_total']``
counts them.

Directions: a ``backward`` environment tracks the reversed reference (it sees past frames as its
goals); frames and states it reports or accepts are forward-time (velocities negated on the way in
and out).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from repho_ros.buffer.records import DIRECTIONS, RolloutRecord
from repho_ros.errors import InputError
from repho_ros.sim import termination
from repho_ros.sim.backend import make_backend
from repho_ros.sim.config import EnvConfig
from repho_ros.sim.kinematics import lowest_point_z
from repho_ros.sim.model import FINGERTIPS
from repho_ros.sim.obs_columns import observed_columns
from repho_ros.sim.observations import NUM_CRITIC_EXTRA, critic_extras
from repho_ros.sim.recorder import EpisodeRecorder
from repho_ros.sim.reference import Reference
from repho_ros.sim.sensing import Sensed
from repho_ros.sim.tables import ReferenceTables
from repho_ros.sim.worlds import Worlds

__all__ = ["NUM_CRITIC_EXTRA", "TrackingEnv"]


class TrackingEnv(VecEnv):
    """N worlds tracking one reference.

    Args:
        hoi_model: the HOIModel (its SimConfig sets the timing).
        reference: the reference (either direction; it is reversed to match ``direction``).
        cfg: EnvConfig.
        num_envs: N worlds.
        seed: seeds the start-frame sampling (same seed, same trajectories).
        direction: ``"forward"`` or ``"backward"``.
        kernels: run the compiled per-world kernels (default) or the plain-numpy reference code.
    """

    def __init__(
        self,
        hoi_model,
        reference: Reference,
        cfg: EnvConfig | None = None,
        num_envs: int = 64,
        seed: int = 0,
        direction: str = "forward",
        kernels: bool = True,
    ):
        if direction not in DIRECTIONS:
            raise InputError("TrackingEnv", f"direction must be one of {DIRECTIONS}, got {direction!r}", "direction")
        if num_envs < 1:
            raise InputError("TrackingEnv", f"num_envs must be >= 1, got {num_envs}", "num_envs")
        self.hoi, self.cfg, self.direction = hoi_model, cfg or EnvConfig(), direction
        self.kernels = bool(kernels)
        #: The per-world work of a step (``backend.py``): compiled kernels or plain numpy, chosen here once.
        self.backend = make_backend(hoi_model, self.cfg, self.kernels)
        self.num_envs, self.num_actions, self.device = int(num_envs), int(hoi_model.nu), "cpu"
        self.max_episode_length = int(self.cfg.max_episode_steps)
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.seed = int(seed)
        self.rng = np.random.default_rng(seed)
        self.worlds = Worlds(hoi_model, self.num_envs, self.cfg.num_threads, self.cfg.max_abs_qvel)
        self._goal_offsets = np.array(self.cfg.goal_offsets, np.int64)
        #: Kept policy / critic columns (None: all are kept; ``observation_columns``).
        self._columns = observation_columns(hoi_model, self.cfg)
        self._sampler = None
        self._eval_env: TrackingEnv | None = None
        self.last_eval_failure: list[str] = []
        n = self.num_envs
        self.row = np.zeros(n, np.int64)
        #: (N,) int64: consecutive steps in which some hand with reference contact has none.
        self.contact_lost_steps = np.zeros(n, np.int64)
        #: (N, len(termination.RULES)) bool: the rules each world broke in the last step.
        self.last_rule_flags = np.zeros((n, len(termination.RULES)), bool)
        self._unstable_total = 0
        self._bad_actions_total = 0
        self._set_reference(reference)
        self.hold_interaction_of(self._ref)
        self.recorder = EpisodeRecorder(
            n, self.max_episode_length + 1, hoi_model.nq, hoi_model.nv, direction, self.cfg.max_pending_states
        )
        #: What the worlds read after the last step or reset (a :class:`~repho_ros.sim.sensing.Sensed`).
        self.sensed: Sensed | None = None
        self._prev_hinge_qvel = np.zeros((n, hoi_model.hinge_qvel.stop - hoi_model.hinge_qvel.start))
        frames, states = self._sample_starts(n)
        self.reset_to(np.arange(n), frames, states)

    # ----------------------------------------------------------------- reference
    @property
    def reference(self) -> Reference:
        """The tracked reference, in this environment's direction."""
        return self._ref

    def _set_reference(self, reference: Reference) -> None:
        if reference.direction != self.direction:
            reference = reference.reversed()
        if abs(reference.fps - self.hoi.cfg.control_hz) > 1e-6:
            raise InputError(
                "TrackingEnv",
                f"reference fps {reference.fps} != control rate {self.hoi.cfg.control_hz}; "
                "resample the sequence or set SimConfig.control_hz",
                "reference.fps",
            )
        if hasattr(self, "_ref") and reference.num_frames != self._ref.num_frames:
            raise InputError(
                "TrackingEnv.set_reference",
                f"{reference.num_frames} frames, the environment tracks {self._ref.num_frames}",
                "reference",
            )
        self._ref = reference
        self.T = reference.num_frames
        #: What the backend reads of the tracked reference (:class:`~repho_ros.sim.tables.ReferenceTables`).
        self.tables = ReferenceTables.build(reference, self.hoi, self.cfg)

    def hold_interaction_of(self, reference: Reference, held_up: np.ndarray | None = None) -> None:
        """Judge the ``object_kept`` rule by ``reference`` (the input's, not a later tracking target, so that
        an update that drops the object cannot make dropping it a success): ``held_up`` (T,) bool forward-time
        frames where it holds the object up (default: :func:`~repho_ros.sim.termination.held_up_frames` of it)
        and :attr:`follow_tol_m`, the follow tolerance of its object (``termination.follow_tolerance_m``)."""
        fwd, term = reference.forward(), self.cfg.termination
        if held_up is None:
            clearance = lowest_point_z(self.hoi.obj.points_m, fwd.obj_pos, fwd.obj_rot)
            held_up = termination.held_up_frames(clearance, fwd.fps, term)
        #: (T,) bool, forward-time: the input reference holds the object up (the ``object_kept`` rule).
        self.held_up = np.asarray(held_up, bool)
        #: The ``object_kept`` rule's follow tolerance [m].
        self.follow_tol_m = termination.follow_tolerance_m(fwd.obj_pos, self.held_up, fwd.fps, term)

    def set_reference(self, reference: Reference) -> None:
        """Track ``reference`` (same frame count, either direction) from the next step on."""
        self._set_reference(reference)
        self._obs = self._compute_obs()

    # ----------------------------------------------------------------- resets
    def set_start_sampler(self, fn) -> None:
        """``fn(n, rng) -> (frames (n,) forward-time, (qpos, qvel forward-time) or None)``; None = uniform."""
        self._sampler = fn

    def _sample_starts(self, n: int):
        if self._sampler is not None:
            return self._sampler(n, self.rng)
        lo = 0 if self.direction == "forward" else 1
        return self.rng.integers(lo, lo + self.T - 1, size=n), None

    def reset_to(self, env_ids, frames, states=None) -> None:
        """Reset worlds ``env_ids`` to forward-time ``frames`` (clamped so one step is left), at the
        reference state or at ``states = (qpos (n, nq), qvel (n, nv) forward-time)``.

        Episodes in progress there end as non-failures (their records are kept).
        """
        ids = np.asarray(env_ids, np.int64).reshape(-1)
        frames = np.asarray(frames, np.int64).reshape(-1)
        if ids.size == 0:
            return
        if frames.shape != ids.shape:
            raise InputError("TrackingEnv.reset_to", f"{frames.size} frames for {ids.size} worlds", "frames")
        rows = np.clip(self._ref.row_of_frame(np.clip(frames, 0, self.T - 1)), 0, self.T - 2)
        if states is None:
            qpos, qvel = self._ref.qpos[rows].copy(), self._ref.qvel[rows].copy()
        else:
            qpos, qvel = np.array(states[0], np.float64), np.array(states[1], np.float64)
            if qpos.shape != (ids.size, self.hoi.nq) or qvel.shape != (ids.size, self.hoi.nv):
                raise InputError(
                    "TrackingEnv.reset_to",
                    f"states must be ({ids.size}, {self.hoi.nq}) and "
                    f"({ids.size}, {self.hoi.nv}), got {qpos.shape} and {qvel.shape}",
                    "states",
                )
            if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
                raise InputError("TrackingEnv.reset_to", "non-finite start states", "states")
            if self.direction == "backward":
                qvel = -qvel
        self.recorder.finish(ids[self.recorder.length[ids] > 1], np.zeros(ids.size, bool))
        self._reset_worlds(ids, rows, qpos, qvel)
        if self.sensed is not None:
            self._obs = self._compute_obs()

    def _reset_worlds(self, ids, rows, qpos, qvel) -> None:
        for s in (slice(3, 7), slice(self.hoi.obj_qpos.start + 3, self.hoi.obj_qpos.stop)):
            qpos[:, s] /= np.linalg.norm(qpos[:, s], axis=1, keepdims=True)
        self.worlds.set_state(ids, qpos, qvel, qpos[:, self.hoi.hinge_qpos])
        self.row[ids] = rows
        self.episode_length_buf[torch.from_numpy(ids)] = 0
        self.contact_lost_steps[ids] = 0
        self._prev_hinge_qvel[ids] = qvel[:, self.hoi.hinge_qvel]
        fwd_v = qvel if self.direction == "forward" else -qvel
        if self.cfg.record_rollouts:
            self.recorder.start(ids, self._ref.frames[rows], qpos, fwd_v)
        if self.sensed is None:
            self.sensed = self.backend.sense(self.worlds, ids)
        else:
            self.backend.sense_into(self.worlds, ids, self.sensed)

    def reset(self):
        """Reset every world to sampled starts; returns ``(observations, extras)``."""
        frames, states = self._sample_starts(self.num_envs)
        self.reset_to(np.arange(self.num_envs), frames, states)
        return self.get_observations(), {}

    # ----------------------------------------------------------------- stepping
    def step(self, actions: torch.Tensor):
        """Advance all worlds one control step. Returns ``(obs, rewards (N,), dones (N,), extras)``."""
        a = np.asarray(torch.as_tensor(actions).detach().cpu(), np.float64).reshape(self.num_envs, self.num_actions)
        if not np.isfinite(a.sum()):  # some action is not finite (or they overflow: checked one by one)
            bad_a = ~np.isfinite(a).all(1)
            a = np.where(np.isfinite(a), a, 0.0)
            self._bad_actions_total += int(bad_a.sum())
        nxt = np.minimum(self.row + 1, self.T - 1)
        ctrl = self.backend.targets(self.tables, nxt, a)
        unstable = self.worlds.step(ctrl, self.hoi.substeps)
        self.row = nxt
        self.episode_length_buf += 1
        prev, s = self.sensed, self.backend.sense(self.worlds)
        out = self.backend.outcome(
            self.tables, nxt, s, prev, self.worlds.qvel, self._prev_hinge_qvel, self.contact_lost_steps
        )
        dropped = np.zeros(self.num_envs, bool)
        if self.cfg.termination.object_kept:
            held = self.held_up[self._ref.frames[nxt]]
            if held.any():
                dropped = termination.object_not_kept(
                    held, s.obj_on_floor, s.obj_pos, self._ref.obj_pos[nxt], self.follow_tol_m
                )
        self.last_rule_flags = np.concatenate([out.rule_flags, dropped[:, None]], axis=1)
        failed = out.failed | dropped | unstable
        ep_len = self.episode_length_buf.numpy()
        time_out = ~failed & ((ep_len >= self.max_episode_length) | (nxt >= self.T - 1))
        done = failed | time_out
        rew = np.where(unstable | ~np.isfinite(out.reward), 0.0, out.reward)
        self._unstable_total += int(unstable.sum())
        ok = np.flatnonzero(~unstable)
        if self.cfg.record_rollouts and ok.size:
            every = ok.size == self.num_envs  # then no gathers
            qv = self.worlds.qvel if every else self.worlds.qvel[ok]
            self.recorder.append(
                ok,
                self._ref.frames[nxt if every else nxt[ok]],
                self.worlds.qpos if every else self.worlds.qpos[ok],
                qv if self.direction == "forward" else -qv,
                rew if every else rew[ok],
            )
        self._prev_hinge_qvel = np.array(self.worlds.qvel[:, self.hoi.hinge_qvel])
        self.sensed = s
        done_ids = np.flatnonzero(done)
        if done_ids.size:
            if self.cfg.record_rollouts:
                self.recorder.finish(done_ids, failed[done_ids])
            frames, states = self._sample_starts(done_ids.size)
            self.reset_to(done_ids, frames, states)  # recomputes the observation
        else:
            self._obs = self._compute_obs()
        log = {f"/reward/{k}": v for k, v in out.term_means.items()}
        log.update({f"/termination/{k}": v for k, v in out.rule_fractions.items()})
        log["/termination/object_kept"] = float(dropped.mean())
        log.update(
            {
                "/termination/time_out": float(time_out.mean()),
                "/sim/unstable": float(unstable.sum()),
                "/sim/unstable_total": float(self._unstable_total),
                "/sim/bad_actions_total": float(self._bad_actions_total),
            }
        )
        extras = {"time_outs": torch.from_numpy(time_out.copy()), "log": log}
        return self._obs, torch.from_numpy(rew.astype(np.float32)), torch.from_numpy(done.astype(np.int64)), extras

    # ----------------------------------------------------------------- observations
    def _compute_obs(self) -> TensorDict:
        """The observation TensorDict: ``policy`` (N, D) and ``critic`` (N, D + NUM_CRITIC_EXTRA) float32."""
        extra = critic_extras(self.sensed, self.episode_length_buf.numpy(), self.max_episode_length, self.row, self.T)
        goal_rows = np.minimum(self.row[None, :] + self._goal_offsets[:, None], self.T - 1)  # (G, N)
        policy, crit = self.backend.observations(self.tables, self.sensed, goal_rows, extra)
        if self._columns is not None:
            policy, crit = policy[:, self._columns[0]], crit[:, self._columns[1]]
        return TensorDict(
            {"policy": torch.from_numpy(policy), "critic": torch.from_numpy(crit)}, batch_size=[self.num_envs]
        )

    def get_observations(self) -> TensorDict:
        return self._obs

    # ----------------------------------------------------------------- buffer / evaluation hooks
    def pop_finished_rollouts(self) -> list[RolloutRecord]:
        """Finished episodes since the last call (forward-time frames and velocities)."""
        return self.recorder.pop()

    def evaluate_rollout(self, policy_fn, start_frame: int | None = None, state=None):
        """Deterministic single-world rollout from ``start_frame`` (forward-time; default: the first frame
        in this direction) until failure or the clip end (no time-out).

        Args:
            policy_fn: ``obs TensorDict (1 world) -> actions (1, num_actions)``.
            state: optional start state ``(qpos (nq,), qvel (nv,))`` with forward-time velocities
                (e.g. an updated buffer frame); default the reference state at ``start_frame``.
        Returns:
            ``(qpos (L, nq), frames (L,), terminated)``: visited states in visiting order (reset state
            first) and their forward-time frames. ``self.last_eval_failure`` then names the rules of
            :data:`repho_ros.sim.termination.RULES` that ended it (``["unstable"]`` for a simulation
            blow-up; empty when it was not terminated).
        """
        if self._eval_env is None:
            cfg = copy.deepcopy(self.cfg)
            cfg.max_episode_steps = self.T + 1
            cfg.num_threads = 1
            cfg.record_rollouts = True
            self._eval_env = TrackingEnv(self.hoi, self._ref, cfg, 1, 0, self.direction, self.kernels)
        env = self._eval_env
        env.held_up, env.follow_tol_m = self.held_up, self.follow_tol_m
        env.set_reference(self._ref)
        if start_frame is None:
            start_frame = 0 if self.direction == "forward" else self.T - 1
        states = None if state is None else (np.asarray(state[0])[None], np.asarray(state[1])[None])
        env.reset_to(np.zeros(1, np.int64), np.array([start_frame]), states)
        env.recorder.pop()
        obs = env.get_observations()
        for _ in range(self.T):
            obs, _, done, _ = env.step(policy_fn(obs))
            if bool(done[0]):
                break
        rec = env.recorder.pop()[0]
        self.last_eval_failure = (
            ([r for r, f in zip(termination.RULES, env.last_rule_flags[0]) if f] or ["unstable"])
            if rec.terminated
            else []
        )
        return rec.qpos, rec.frames, rec.terminated


def observation_columns(hoi_model, cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """The policy and critic columns the environment keeps of the full observation (None: all of them):
    without the raw goal features (``cfg.raw_goal_features``) and, in the ``body`` preset, without the
    welded fingertips' kinematics or all their features (``cfg.rigid_fingertip_features``)."""
    mode = cfg.rigid_fingertip_features
    if mode not in ("all", "distances", "none"):
        raise ValueError(f"rigid_fingertip_features must be all, distances or none, not {mode!r}")
    joints = np.asarray(hoi_model.obs_joints)
    rigid = np.isin(joints, FINGERTIPS) if hoi_model.cfg.preset == "body" else np.zeros(joints.size, bool)
    if cfg.raw_goal_features and (mode == "all" or not rigid.any()):
        return None
    kinematic = np.flatnonzero(~rigid) if mode != "all" else None
    distance = np.flatnonzero(~rigid) if mode == "none" else None
    j, g = joints.size, len(cfg.goal_offsets)
    return tuple(
        observed_columns(j, g, extra, cfg.raw_goal_features, kinematic, distance) for extra in (0, NUM_CRITIC_EXTRA)
    )
