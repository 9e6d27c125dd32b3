# Presets of `repho pretrain --preset NAME` (repho_ros.train.pretrain_config.PretrainConfig; unset fields
# take the dataclass defaults, documented there). The model is the `cpu` refine preset's, so the prior's
# checkpoint loads into `repho refine` (and `repho batch`, the graph's trackers) unchanged.
# default: all 12 kinds x 20 generator seeds (100-119) x ground truth and noisy copy = 480 clips; 8 clips x
# 8 worlds x 32 steps = 2048 samples per PPO iteration (the cpu preset's batch), 20 iterations per round.
# A clip costs about 2 s to build and 45 MB kept built: 64 are kept (about 3 GB), and a round is long
# enough (about 40 s on 2 cores) that building its new clips costs a fraction of it.
default:
  refine_preset: cpu
  seeds_per_kind: 20
  first_seed: 100
  clips_per_round: 8
  worlds_per_clip: 8
  iterations_per_round: 20
  env_cache_size: 64
  checkpoint_minutes: 5.0
# test: two clips, tiny batches (the test suite).
test:
  refine_preset: cpu
  kinds: [kick_ball]
  seeds_per_kind: 1
  variants: [noisy, gt]
  clips_per_round: 2
  worlds_per_clip: 2
  iterations_per_round: 1
  env_cache_size: 4
  checkpoint_minutes: 60.0
  max_samples: 128
