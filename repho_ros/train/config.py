"""Refinement settings: PPO, the adaptive buffer, dual propagation, budgets. Presets in config/refine.yaml."""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.buffer.adaptive import BufferConfig
from repho_ros.config import CONFIG_DIR, doc_field, from_dict, load_config
from repho_ros.train.windows import WindowConfig

DUAL_MODES = ("off", "shared", "two")
FINAL_POLICIES = ("best", "last")


@dataclass
class PPOConfig:
    """rsl_rl PPO and actor/critic settings (one set per direction)."""

    actor_hidden_dims: list = doc_field([512, 256, 128], "actor MLP hidden layer sizes")
    critic_hidden_dims: list = doc_field([512, 256, 128], "critic MLP hidden layer sizes")
    activation: str = doc_field("elu", "MLP activation")
    obs_normalization: bool = doc_field(True, "empirical observation normalisation in actor and critic")
    init_std: float = doc_field(0.3, "initial action std (actions are scaled residuals)")
    std_min: float = doc_field(0.05, "lower clamp of the action std")
    learn_std: bool = doc_field(True, "learn the action std (False: fixed at init_std)")
    learning_rate: float = doc_field(3e-4, "Adam learning rate (start value for the adaptive schedule)")
    schedule: str = doc_field("fixed", "fixed | adaptive (KL-based; with 63+ action dims it pins the rate at 1e-5)")
    desired_kl: float = doc_field(0.01, "target KL for the adaptive schedule")
    num_learning_epochs: int = doc_field(5, "PPO epochs per iteration")
    num_mini_batches: int = doc_field(4, "mini-batches per epoch")
    clip_param: float = doc_field(0.2, "PPO ratio clip")
    gamma: float = doc_field(0.99, "discount")
    lam: float = doc_field(0.95, "GAE lambda")
    value_loss_coef: float = doc_field(1.0, "value loss weight")
    entropy_coef: float = doc_field(0.0, "entropy bonus weight")
    max_grad_norm: float = doc_field(1.0, "gradient clip norm")


@dataclass
class RefineConfig:
    """Everything ``repho refine`` and the tracker node need besides the environment."""

    num_envs: int = doc_field(64, "parallel worlds per direction")
    num_steps_per_env: int = doc_field(32, "control steps per world per PPO iteration")
    dual: str = doc_field("two", "dual propagation: off (forward only) | shared (one policy, both directions) | two")
    direction_split: str = doc_field(
        "halves",
        "how the two directions share the samples (train/schedule.py): halves "
        "(each iteration collects once per direction) | forward_share (the forward "
        "direction gets the fixed share forward_share of all samples) | failing (each iteration's "
        "collections go to the directions in proportion to how much they still fail, "
        "1 - mean normalised rollout length from their start frames)",
    )
    forward_share: float = doc_field(
        0.5, "with direction_split forward_share: the forward direction's share of all samples, in (0, 1)"
    )
    min_direction_share: float = doc_field(
        0.25, "with direction_split failing: the least share of the samples a direction gets"
    )
    target_refresh_iterations: int = doc_field(
        10, "rebuild the tracked reference from updated frames every N iterations"
    )
    eval_interval_iterations: int = doc_field(10, "deterministic SR-F evaluation every N iterations")
    target_trial_evaluations: int = doc_field(
        0,
        "K: after a change of the tracked targets, if none of the next K evaluations reaches as many frames as "
        "the best of the K before it (less target_trial_tolerance_frames), the change is undone and no segment may "
        "change its frames again (target_trial.py); 0 = no trial. Needs the refiner's evaluations: off in the graph",
    )
    target_trial_tolerance_frames: int = doc_field(
        10, "frames fewer than before a change of the targets the evaluations after it may reach [frames]"
    )
    rest_trial: bool = doc_field(
        False,
        "when the evaluations are stuck next to a resting run that the other reading of the input moves (the "
        "object where the hands pick it up or put it down), track and start from that reading there, and keep it "
        "if half of the next evaluations get further (rest_trial.py). In the graph only the forward tracker "
        "evaluates, so only it switches",
    )
    rest_stuck_evaluations: int = doc_field(6, "evaluations in a row stuck near one run before it is tried")
    rest_trial_evaluations: int = doc_field(4, "evaluations after a switch of reading before it is judged")
    rest_window_frames: int = doc_field(15, "how far outside a run a failure frame still counts as near it [frames]")
    rest_gain_frames: int = doc_field(
        10, "frames further the trial must get; a smaller spread of frames reached counts as stuck [frames]"
    )
    rest_min_move_m: float = doc_field(
        0.1,
        "least move of the object for a run of the other reading [m]; below 10 cm the clean-up's reading was the "
        "closer one to the ground truth more often (10 of 18 runs, against 6; docs/RESULTS.md)",
    )
    rest_stuck_rules: list = doc_field(
        ["contact_loss", "interaction", "object_error", "object_kept"],
        "termination rules of which each stuck evaluation must have failed by one (sim.termination.RULES; [] = "
        "any): a body that cannot follow its reference (body_error alone) is not the resting object's doing. "
        "The kept trials were stuck by contact_loss or interaction, most undone ones by body_error "
        "(docs/RESULTS.md)",
    )
    rest_undo_restores_policies: bool = doc_field(
        True,
        "when a trial of the other reading is undone, the policies and the averaged actor go back to their "
        "weights and optimiser state from the start of the trial (rest_trial.py); the trial's samples stay spent. "
        "Without it the training on the undone reading changed the rest of the run like another seed would "
        "(lift_box 1 at 426k: 1.00 -> 0.83; with it 1.00; docs/RESULTS.md)",
    )
    stop_when_tracked_evaluations: int = doc_field(
        0,
        "K: training ends before its budget once K evaluations in a row had SR-B 1 (the live or the averaged "
        "actor tracked the whole sequence; the progress line says so); max_seconds and max_samples stay upper "
        "bounds; 0 = off. Needs the refiner's evaluations (eval_interval_iterations)",
    )
    checkpoint_interval_iterations: int = doc_field(50, "checkpoint (and truncate all episodes) every N iterations")
    max_seconds: float = doc_field(1200.0, "wall-clock training budget [s] (0 = unlimited)")
    max_samples: int = doc_field(0, "sample budget, all directions together (0 = unlimited)")
    torch_threads: int = doc_field(1, "torch threads while collecting (1 leaves the cores to the physics threads)")
    update_threads: int = doc_field(2, "torch threads for the PPO update (no physics runs then)")
    restart_after_failure: bool = doc_field(
        True, "refined output: restart the rollout after a failure to cover the clip"
    )
    invalid_tail_steps: int = doc_field(10, "refined output: frames before a failure marked invalid")
    final_policy: str = doc_field(
        "best",
        "refined output from: best = the better of the last forward policy and "
        "the best-evaluated one (by the output's SR-F) | last = the last one only",
    )
    average_decay: float = doc_field(
        0.0,
        "per-iteration decay of a moving average of the forward actor's weights "
        "(snapshot.ActorAverage), evaluated next to the live actor for the best "
        "snapshot; 0 = off",
    )
    init_policy: str = doc_field(
        "",
        "checkpoint whose policies training starts from: 'prior' = the tracking prior shipped in the package "
        "(repho_ros/models/prior.pt, trained by repho pretrain), a path relative to the package root or absolute; "
        "'' = from scratch",
    )
    buffer: BufferConfig = doc_field(BufferConfig, "adaptive buffer and kinematic updates")
    ppo: PPOConfig = doc_field(PPOConfig, "PPO hyper-parameters")
    windows: WindowConfig = doc_field(WindowConfig, "windowed refinement of long sequences (train/windows.py)")

    def directions(self) -> tuple[str, ...]:
        """Directions trained under the dual mode."""
        if self.dual not in DUAL_MODES:
            raise ValueError(f"dual must be one of {DUAL_MODES}, got {self.dual!r}")
        return ("forward",) if self.dual == "off" else ("forward", "backward")


#: Table 3 rows of the paper. Each row sets all three switches (dual mode, adaptive sampling, kinematic
#: updates), so a row means the same whatever a preset's own defaults are.
ABLATIONS = {
    "naive": {"dual": "off", "buffer": {"adaptive_sampling": False, "kinematic_updates": "off"}},
    "adaptive": {"dual": "off", "buffer": {"adaptive_sampling": True, "kinematic_updates": "off"}},
    "adaptive_updates": {"dual": "off", "buffer": {"adaptive_sampling": True, "kinematic_updates": "init_target"}},
    "dual_init_only": {"dual": "two", "buffer": {"adaptive_sampling": True, "kinematic_updates": "init"}},
    "dual_shared": {"dual": "shared", "buffer": {"adaptive_sampling": True, "kinematic_updates": "init_target"}},
    "full": {"dual": "two", "buffer": {"adaptive_sampling": True, "kinematic_updates": "init_target"}},
}
#: ``--ablation`` value that leaves the preset's own switches as they are.
PRESET_ROW = "preset"


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out.get(k, {}), v) if isinstance(v, dict) else v
    return out


def load_refine_config(
    preset: str = "cpu", path: str | None = None, ablation: str = PRESET_ROW, overrides: dict | None = None
):
    """Load ``(RefineConfig, EnvConfig)`` for a preset from ``config/refine.yaml`` (or ``path``).

    The YAML maps preset names to ``{refine: {...}, env: {...}}``; ``ablation`` applies a Table 3
    row from :data:`ABLATIONS` (``"preset"``: the preset's own switches); ``overrides`` (nested dict) is
    applied last.
    """
    import yaml

    from repho_ros.errors import InputError
    from repho_ros.sim.config import EnvConfig

    cfg_path = path or (CONFIG_DIR / "refine.yaml")
    try:
        with open(cfg_path) as fh:
            data = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(cfg_path, f"cannot read refine config: {exc}") from None
    if preset not in data:
        raise InputError(cfg_path, f"unknown preset {preset!r}; known: {sorted(data)}")
    if ablation != PRESET_ROW and ablation not in ABLATIONS:
        raise InputError("--ablation", f"unknown ablation {ablation!r}; known: {sorted(ABLATIONS)} or {PRESET_ROW!r}")
    block = data[preset] or {}
    refine_dict = _merge(block.get("refine", {}) or {}, ABLATIONS.get(ablation, {}))
    env_dict = dict(block.get("env", {}) or {})
    if overrides:
        stray = sorted(set(overrides) - {"refine", "env"})
        if stray:  # a key outside the two sections would otherwise change nothing, silently
            raise InputError("overrides", f"keys must start with refine. or env., got {stray}")
        refine_dict = _merge(refine_dict, overrides.get("refine", {}))
        env_dict = _merge(env_dict, overrides.get("env", {}))
    if "max_episode_steps" in (refine_dict.get("buffer") or {}):
        raise InputError(
            cfg_path,
            "the episode time-out is set once, as env.max_episode_steps",
            f"{preset}.refine.buffer.max_episode_steps",
        )
    refine_cfg = from_dict(RefineConfig, refine_dict, f"{cfg_path}:{preset}.refine")
    env_cfg = from_dict(EnvConfig, env_dict, f"{cfg_path}:{preset}.env")
    refine_cfg.buffer.max_episode_steps = env_cfg.max_episode_steps  # one source: the environment's time-out
    from repho_ros.sim.termination import RULES

    unknown = sorted(set(refine_cfg.rest_stuck_rules) - set(RULES))
    if unknown:  # a misspelt rule would never match, and the trial would silently never start
        raise InputError(
            cfg_path, f"unknown termination rules {unknown}; known: {list(RULES)}", f"{preset}.refine.rest_stuck_rules"
        )
    return refine_cfg, env_cfg


__all__ = ["PPOConfig", "RefineConfig", "ABLATIONS", "PRESET_ROW", "DUAL_MODES", "load_refine_config", "load_config"]
