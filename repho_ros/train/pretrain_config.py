"""Settings of ``repho pretrain`` (one tracking policy over a corpus of clips). Presets in config/pretrain.yaml.

The observation, action, networks, PPO and environment come from a refine preset (``refine_preset``,
``load_refine_config``), so the prior's checkpoint loads into ``repho refine`` with that preset unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

from repho_ros.config import CONFIG_DIR, doc_field, from_dict, read_yaml_mapping
from repho_ros.errors import InputError


@dataclass
class PretrainConfig:
    """Everything ``repho pretrain`` needs besides the refine preset it borrows the model from."""

    refine_preset: str = doc_field(
        "cpu", "refine preset (config/refine.yaml) whose observation, networks, PPO and environment are trained"
    )
    kinds: list = doc_field([], "synthetic kinds of the corpus ([] = all 12)")
    seeds_per_kind: int = doc_field(20, "generator seeds per kind (from first_seed, skipping suite and held-out)")
    first_seed: int = doc_field(100, "first generator seed of the corpus (seeds 0-99 and 1000-1099 are skipped)")
    variants: list = doc_field(["gt", "noisy"], "copies of each synthetic clip: gt (ground truth), noisy")
    clips_per_round: int = doc_field(8, "clips trained side by side in a round (each its own environment)")
    worlds_per_clip: int = doc_field(8, "parallel worlds per clip; a PPO batch is clips x worlds x steps")
    iterations_per_round: int = doc_field(
        20, "PPO iterations before the clips are drawn again (all worlds restart: checkpoints fall here)"
    )
    uniform_share: float = doc_field(0.2, "share of the clip draws that ignore the failure weights, in [0, 1]")
    failure_floor: float = doc_field(0.05, "least failure weight of a clip (a mastered clip is still drawn)")
    failure_decay: float = doc_field(
        0.5, "weight of a clip's newest failure reading in its running failure rate, in (0, 1]"
    )
    evaluate_rounds: bool = doc_field(
        True,
        "end each round with a deterministic rollout of every clip in it from its first frame: its 1 - SR-F is "
        "the clip's failure reading (as PHC's hard-negative mining); off: the share of its episodes that failed",
    )
    env_cache_size: int = doc_field(64, "clip environments kept built (a clip costs about 2 s to build, 45 MB kept)")
    physics_threads: int = doc_field(0, "physics threads of an in-process collection (0 = all cores)")
    checkpoint_minutes: float = doc_field(5.0, "write the checkpoint and resume state at least this often [min]")
    max_samples: int = doc_field(0, "sample budget of the run, all sessions together (0 = unlimited)")
    max_minutes: float = doc_field(0.0, "wall-clock budget of this session [min] (0 = unlimited)")


def load_pretrain_config(preset: str = "default", path: str | None = None, overrides: dict | None = None):
    """``PretrainConfig`` of ``preset`` in ``config/pretrain.yaml`` (or ``path``), ``overrides`` applied last.
    Raises InputError for an unreadable file, an unknown preset or a bad field."""
    cfg_path = path or (CONFIG_DIR / "pretrain.yaml")
    data = read_yaml_mapping(cfg_path)
    if preset not in data:
        raise InputError(cfg_path, f"unknown preset {preset!r}; known: {sorted(data)}")
    block = dict(data[preset] or {})
    block.update(overrides or {})
    cfg = from_dict(PretrainConfig, block, f"{cfg_path}:{preset}")
    if cfg.clips_per_round < 1 or cfg.worlds_per_clip < 1 or cfg.iterations_per_round < 1:
        raise InputError(cfg_path, "clips_per_round, worlds_per_clip and iterations_per_round must be >= 1", preset)
    if not 0.0 <= cfg.uniform_share <= 1.0 or not 0.0 < cfg.failure_decay <= 1.0:
        raise InputError(cfg_path, "uniform_share must be in [0, 1] and failure_decay in (0, 1]", preset)
    return cfg
