"""``repho pretrain``: one PPO tracking policy trained over a corpus of clips at once (a tracking prior).

The run goes in rounds. A round draws ``clips_per_round`` clips by failure rate (``clip_sampler.py``, PHC's
hard-negative mining), starts ``worlds_per_clip`` worlds on each from the refiner's start sampling (Traverse
RSI, then the clip's buffer), and runs ``iterations_per_round`` PPO iterations: the collectors
(``collector.py``, in-process or Ray actors) step every clip ``num_steps_per_env`` steps with the learner's
actor, the learner (here, on the driver) puts the clips' transitions side by side into one rsl_rl storage and
updates. The round ends with a deterministic rollout of each of its clips from the first frame; 1 - its SR-F
is the clip's failure reading.

The model (observation, action, networks, normaliser, PPO) is the refine preset's (``refine_preset``), so
the checkpoint is a refiner checkpoint that ``Refiner.load(path, weights_only=True)`` (``refine.init_policy``,
``--init-policy``) loads unchanged. Next to it ``resume.pt`` holds the rest of the run's state; both are
written at round boundaries, where every world restarts and every random stream is re-seeded from (seed,
round, slot), so a resumed run continues exactly as the uninterrupted one would have.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import time
from pathlib import Path

import numpy as np
import torch

from repho_ros.errors import InputError
from repho_ros.train.checkpoint import CHECKPOINT_FORMAT, read_checkpoint, write_checkpoint
from repho_ros.train.clip_sampler import FailureSampler
from repho_ros.train.collector import slot_seed
from repho_ros.train.pretrain_config import PretrainConfig
from repho_ros.train.pretrain_curves import kind_success, write_curves
from repho_ros.train.rng import TorchRNG

RESUME_FORMAT = "repho-pretrain-1"
#: The files of a run folder: the prior (a refiner checkpoint), the rest of the resume state, the corpus, the
#: manifest (``repho pretrain``'s ``prior.json``) and the curves.
RUN_NAMES = {
    "checkpoint": "checkpoint.pt",
    "resume": "resume.pt",
    "corpus": "corpus.json",
    "manifest": "prior.json",
    "curves_csv": "curves.csv",
    "curves_png": "curves.png",
}
#: The same files as the package ships them (``repho_ros/models/``).
SHIPPED_NAMES = {
    "checkpoint": "prior.pt",
    "resume": "prior_resume.pt",
    "corpus": "prior_corpus.json",
    "manifest": "prior.json",
    "curves_csv": "prior_curves.csv",
    "curves_png": "prior_curves.png",
}


def run_files(folder: str | os.PathLike) -> dict[str, Path]:
    """The paths of :data:`RUN_NAMES` in ``folder``, or of :data:`SHIPPED_NAMES` where ``folder`` holds a
    ``prior.pt`` and no ``checkpoint.pt`` (``repho pretrain --out repho_ros/models --resume`` continues the
    shipped prior in place)."""
    folder = Path(folder)
    shipped = (folder / SHIPPED_NAMES["checkpoint"]).is_file() and not (folder / RUN_NAMES["checkpoint"]).is_file()
    return {k: folder / v for k, v in (SHIPPED_NAMES if shipped else RUN_NAMES).items()}


def pack_buffers(buffers: dict[int, dict]) -> bytes:
    """The clips' buffer states (``{clip index: AdaptiveBuffer.state_dict()}``) as one compressed npz (they
    are mostly zeros: about 25 kB per clip raw, a few kB packed)."""
    import io

    flat = {f"{c}|{k}": v for c, st in buffers.items() for k, v in st.items()}
    out = io.BytesIO()
    np.savez_compressed(out, **flat)
    return out.getvalue()


def unpack_buffers(blob: bytes) -> dict[int, dict]:
    """:func:`pack_buffers`' input back."""
    import io

    out: dict[int, dict] = {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        for name in data.files:
            c, key = name.split("|", 1)
            out.setdefault(int(c), {})[key] = data[name]
    return out


class Pretrainer:
    """The learner of a pretraining run and its round loop.

    Args:
        cfg: pretraining settings.
        clips: the corpus (``corpus.build_corpus``).
        pool: the collectors (``collector.LocalPool`` / ``RayPool``), each built on ``clips`` with
            ``worlds_per_clip`` worlds; the slots of a round are split between them in order.
        refine_cfg, env_cfg: the refine preset's settings (``load_refine_config(cfg.refine_preset)``).
        seed: seeds the network initialisation, the clip draws, every slot's streams and the PPO updates.
    """

    def __init__(self, cfg: PretrainConfig, clips, pool, refine_cfg, env_cfg, seed: int = 0):
        from tensordict import TensorDict

        self.cfg, self.clips, self.pool = cfg, list(clips), pool
        self.refine_cfg, self.env_cfg, self.seed = refine_cfg, env_cfg, int(seed)
        self.num_slots = min(cfg.clips_per_round, len(self.clips))
        if len(pool) > self.num_slots:
            raise InputError("--workers", f"{len(pool)} collectors for {self.num_slots} clips per round")
        self.split = np.array_split(np.arange(self.num_slots), len(pool))
        self.kinds = [c.kind for c in self.clips]
        self.sampler = FailureSampler(len(self.clips), cfg.uniform_share, cfg.failure_floor, cfg.failure_decay)
        self.buffers: dict[int, dict] = {}
        self.last_srf = np.full(len(self.clips), np.nan)  # (N,) each clip's latest evaluation SR-F
        self.round = self.iteration = self.samples = 0
        self.elapsed_s = 0.0
        self.rows: list[dict] = []
        self._torch_rng = TorchRNG(self.seed)
        spec = pool.call(0, "spec", 0)
        n = self.num_slots * cfg.worlds_per_clip
        self.batch = n * refine_cfg.num_steps_per_env
        obs = TensorDict({g: torch.zeros(n, d) for g, d in spec["obs"].items()}, batch_size=[n])
        torch.set_num_threads(max(1, refine_cfg.update_threads))
        with self._torch_rng.active():
            from types import SimpleNamespace

            from repho_ros.train.learner import build_ppo

            shim = SimpleNamespace(num_envs=n, num_actions=spec["num_actions"], get_observations=lambda: obs)
            self.alg = build_ppo(shim, refine_cfg.ppo, refine_cfg.num_steps_per_env)
        self._boundary = self.state()

    # ------------------------------------------------------------------ training
    def weights(self) -> dict:
        """The learner's actor and critic state dicts (normalisers included), for the collectors."""
        return {
            "actor": {k: v.clone() for k, v in self.alg.get_policy().state_dict().items()},
            "critic": {k: v.clone() for k, v in self.alg.critic.state_dict().items()},
        }

    def budget_spent(self, session_start_s: float | None = None) -> bool:
        """Whether ``max_samples`` (the run's) or ``max_minutes`` (this session's, from ``session_start_s``,
        ``time.monotonic()``) is spent."""
        if self.cfg.max_samples and self.samples >= self.cfg.max_samples:
            return True
        return bool(self.cfg.max_minutes and session_start_s is not None) and (
            time.monotonic() - session_start_s >= 60.0 * self.cfg.max_minutes
        )

    def run_round(self, stop_event=None) -> dict | None:
        """One round; returns its curve row, or None when ``stop_event`` was set before it ended (the round is
        then abandoned: the state stays the last boundary's, :attr:`boundary_state`)."""
        t0 = time.perf_counter()
        cfg = self.cfg
        rng = np.random.default_rng([self.seed, self.round, 0xC11B])
        picked = self.sampler.choose(self.num_slots, rng)
        slots = [
            (s, int(c), self.buffers.get(int(c)), slot_seed(self.seed, self.round, s)) for s, c in enumerate(picked)
        ]
        self.pool.map("start_round", [([slots[s] for s in part],) for part in self.split])
        rewards, losses = [], {}
        for _ in range(cfg.iterations_per_round):
            if stop_event is not None and stop_event.is_set():
                return None
            w = self.weights()
            parts = [
                p
                for res in self.pool.map("collect", [(w, self.refine_cfg.num_steps_per_env)] * len(self.pool))
                for p in res
            ]
            losses = self._update(sorted(parts, key=lambda p: p["slot"]))
            rewards.append(sum(p["reward_sum"] for p in parts) / self.batch)
            self.iteration += 1
            self.samples += self.batch
        ends = [
            e
            for res in self.pool.map("end_round", [(self.weights(), cfg.evaluate_rounds)] * len(self.pool))
            for e in res
        ]
        round_srf = {}
        for e in sorted(ends, key=lambda e: e["slot"]):
            c = int(picked[e["slot"]])
            self.buffers[c] = e["buffer"]
            if e["eval"] is not None:
                self.last_srf[c] = e["eval"]["SR-F"]
                round_srf[self.clips[c].clip_id] = e["eval"]["SR-F"]
                failure = 1.0 - e["eval"]["SR-F"]
            else:
                failure = e["failed"] / max(1, e["episodes"])
            self.sampler.report(c, failure)
        self.round += 1
        dt = time.perf_counter() - t0
        self.elapsed_s += dt
        row = {
            "round": self.round,
            "iteration": self.iteration,
            "samples": self.samples,
            "elapsed_s": self.elapsed_s,
            "samples_per_s": cfg.iterations_per_round * self.batch / max(dt, 1e-9),
            "mean_reward": float(np.mean(rewards)),
            "round_sr_f": float(np.mean(list(round_srf.values()))) if round_srf else float("nan"),
            "seen": int((self.sampler.readings > 0).sum()),
            **{f"loss/{k}": v for k, v in losses.items()},
            **{f"success/{k}": v for k, v in kind_success(self.kinds, self.sampler).items()},
        }
        row["_round_clips"] = round_srf
        self.rows.append({k: v for k, v in row.items() if not k.startswith("_")})
        self._boundary = self.state()
        return row

    def _update(self, parts: list[dict]) -> dict:
        """Fill the learner's storage with the slots' transitions side by side (slot order), compute returns
        and advantages over the whole batch and run the PPO update; returns rsl_rl's mean losses."""
        from tensordict import TensorDict

        st, alg = self.alg.storage, self.alg
        for g in st.observations.keys():
            st.observations[g].copy_(torch.cat([p["obs"][g] for p in parts], dim=1))
        st.actions.copy_(torch.cat([p["actions"] for p in parts], dim=1))
        st.rewards.copy_(torch.cat([p["rewards"] for p in parts], dim=1))
        st.dones.copy_(torch.cat([p["dones"] for p in parts], dim=1))
        st.values.copy_(torch.cat([p["values"] for p in parts], dim=1))
        st.actions_log_prob.copy_(torch.cat([p["log_prob"] for p in parts], dim=1))
        st.distribution_params = tuple(torch.cat(ps, dim=1) for ps in zip(*(p["params"] for p in parts)))
        st.step = st.num_transitions_per_env
        last = TensorDict(
            {g: torch.cat([p["last_obs"][g] for p in parts], dim=0) for g in parts[0]["last_obs"]},
            batch_size=[st.num_envs],
        )
        threads = torch.get_num_threads()
        torch.set_num_threads(max(1, self.refine_cfg.update_threads))
        with self._torch_rng.active():
            alg.train_mode()
            with torch.inference_mode():
                alg.compute_returns(last)
            losses = alg.update()
        torch.set_num_threads(threads)
        return {k: float(v) for k, v in losses.items() if v is not None}

    # ------------------------------------------------------------------ persistence
    @property
    def boundary_state(self) -> dict:
        """:meth:`state` as of the last round boundary (what a checkpoint written now holds)."""
        return self._boundary

    def state(self) -> dict:
        """Everything an exact continue needs (a deep copy): ``policies`` (the refiner-format part) and the
        run's own state."""
        return copy.deepcopy(
            {
                "policies": {"forward": self.alg.save()},
                "round": self.round,
                "iteration": self.iteration,
                "samples": self.samples,
                "elapsed_s": self.elapsed_s,
                "seed": self.seed,
                "sampler": self.sampler.state_dict(),
                "buffers": self.buffers,
                "last_srf": self.last_srf,
                "torch_rng": self._torch_rng.state,
                "rows": self.rows,
            }
        )

    def save(self, run_dir: str | os.PathLike, state: dict | None = None) -> Path:
        """Write ``state`` (default :attr:`boundary_state`) as ``checkpoint.pt`` (a refiner checkpoint: what
        ``repho refine --init-policy`` loads) and ``resume.pt`` (the rest), both atomically and stamped with
        the round (:func:`run_files`' names); returns the checkpoint's path."""
        state = state or self._boundary
        files = run_files(run_dir)
        ckpt = {
            "format": CHECKPOINT_FORMAT,
            "sequence": "corpus",
            "directions": ("forward",),
            "config": dataclasses.asdict(self.refine_cfg),
            "env_config": dataclasses.asdict(self.env_cfg),
            "policies": state["policies"],
            "samples": state["samples"],
            "pretrain_round": state["round"],
        }
        resume = {k: v for k, v in state.items() if k not in ("policies", "buffers")}
        resume.update(
            buffers=pack_buffers(state["buffers"]),
            format=RESUME_FORMAT,
            pretrain_config=dataclasses.asdict(self.cfg),
            clip_ids=[c.clip_id for c in self.clips],
        )
        write_checkpoint(files["resume"], resume)
        return write_checkpoint(files["checkpoint"], ckpt)

    def load(self, run_dir: str | os.PathLike) -> None:
        """Continue from ``run_dir``'s ``checkpoint.pt`` and ``resume.pt``. Raises InputError when they are
        missing, of another round than each other, or of another corpus or model."""
        files = run_files(run_dir)
        ckpt = read_checkpoint(files["checkpoint"])
        path = files["resume"]
        try:
            resume = torch.load(path, weights_only=False, map_location="cpu")
        except Exception as exc:  # torch raises many types on a corrupt file
            raise InputError(path, f"cannot read resume state ({exc.__class__.__name__}: {exc})") from None
        if not isinstance(resume, dict) or resume.get("format") != RESUME_FORMAT:
            raise InputError(path, f"not a {RESUME_FORMAT} resume state")
        if resume["round"] != ckpt.get("pretrain_round"):
            raise InputError(path, f"round {resume['round']} but the checkpoint's is {ckpt.get('pretrain_round')}")
        if resume["clip_ids"] != [c.clip_id for c in self.clips]:
            raise InputError(path, "written for another corpus (other kinds, seeds, variants or user files)")
        try:
            self.alg.load(ckpt["policies"]["forward"], None, strict=True)
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[0]
            raise InputError(files["checkpoint"], f"policy does not fit this model: {first}") from None
        self.seed = int(resume["seed"])
        self.round, self.iteration = resume["round"], resume["iteration"]
        self.samples, self.elapsed_s = resume["samples"], resume["elapsed_s"]
        self.sampler.load_state_dict(resume["sampler"])
        self.buffers = unpack_buffers(resume["buffers"])
        self.last_srf = np.array(resume["last_srf"], float)
        self._torch_rng.state = resume["torch_rng"].clone()
        self.rows = list(resume["rows"])
        self._boundary = self.state()

    def write_curves(self, run_dir: str | os.PathLike) -> None:
        """``curves.csv`` (one row per round) and ``curves.png`` (per-kind success against samples)."""
        files = run_files(run_dir)
        write_curves(files["curves_csv"], files["curves_png"], self.rows, sorted(set(self.kinds)))
