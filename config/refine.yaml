# Refinement presets for `repho refine --preset NAME` and the tracker node.
# Each preset: refine -> repho_ros.train.config.RefineConfig, env -> repho_ros.sim.config.EnvConfig.
# Unset fields take the dataclass defaults (documented there).
# cpu: what 20 minutes on 2 cores does best on the bundled lift_box clip (README, "Refinement on
# lift_box"): the forward policy alone, uniform starts, no kinematic updates, with all samples going to
# the policy the output uses; the paper's full method is `--ablation full` (graph: `method: full`).
# Goals are observed as differences only (raw_goal_features: false) and without the fingertips that the
# body preset welds to the hands (rigid_fingertip_features: none): 964 inputs instead of 1978. PPO runs 2
# epochs on [256, 256, 128] networks. Per sample this was level with or better than the wider
# observation and networks on lift_box clips 0 and 7 and sit_stool, and 2 epochs against 3 gave lift_box 0
# 1.00 against 0.57 and sit_stool 0.72 against 0.75 at 300k samples: docs/RESULTS.md, "Sample efficiency
# without the welded fingertips", "Sample efficiency of the faster loop".
# Grip: human-object friction 1.0 (skin on a box or a case; SimConfig's 0.6 lets a held suitcase slide
# down in the rigid flat hands) and a 10 cm squeeze of the arms' PD targets instead of 5. At 300k samples
# this took the bundled lift_box clip to SR-F 1.00 for training seeds 0 and 1 (0.52 for seed 1 before) and
# the 5-clip suite from 0.496 to 0.548: docs/RESULTS.md, "Grip friction and squeeze". A 15 cm squeeze
# keeps a held suitcase from sliding out of the grip while the person stands up with it: at 426k samples
# (six minutes) it took all 9 runs of lift_box clips 0, 1 and 7 x training seeds 0-2 to SR-F 1.00 (8 of 9
# with 10 cm): docs/RESULTS.md, "A firmer squeeze".
# Carried objects (carry_seat_min_height_m 0.1, sim/rigid_hold.py): an object lifted above 10 cm for 1 s
# with both hands within 35 cm is placed in the hands (one rotation in their frame, their height, centred
# between them, its position smoothed over 0.2 s), since a reconstruction's object leaves the hands by its
# own depth error. At 426k samples this took lift_box clips 1 and 7 from a mean SR-F of 0.46 to 0.92 over
# training seeds 0-2 (5 of 6 runs at 1.00, before 0), kept the bundled clip at 1.00 for all three seeds,
# and raised carry_box 0.00 -> 0.29 and turn_ball 0.39 -> 0.56 at 300k: docs/RESULTS.md, "Carried
# objects in the hands".
# Where a resting object lies (rest_trial, train/rest_trial.py): when 6 evaluations in a row are stuck next
# to a resting run that the other reading of the input (the object where the hands pick it up or put it
# down) moves by 10 cm or more, each ended by a hand-object rule (rest_stuck_rules), that reading is
# tracked and started from there, and kept if 2 of the next 4 evaluations get 10 frames further. At 300k
# samples it took carry_box 0 from a mean SR-F of 0.16 to 0.36 over training seeds 0-2 (kept in all three)
# and carry_box 10 from 0.23 to 0.28. An undone trial puts the policies back (rest_undo_restores_policies).
# lift_box 1 at 426k reaches 1.00 in seeds 0-2 (seed 0 undone; seeds 1 and 2 never stuck by those rules,
# where the trial of before cost seed 0 1.00 -> 0.83): docs/RESULTS.md, "Where a resting object lies".
# The best-policy snapshot (final_policy: best) is picked from an evaluation every 4 iterations (~0.25 s
# each against ~1.7 s per iteration), of the live actor and of a moving
# average of its weights (average_decay).
# Start and stop: training starts from the tracking prior shipped in the package (init_policy: prior =
# repho_ros/models/prior.pt, trained by `repho pretrain` with this preset's model; docs/PRIOR.md;
# `--init-policy none` trains from scratch) and ends once 5 evaluations in a row (20 iterations, 41k
# samples) tracked the whole sequence, SR-B 1 (stop_when_tracked_evaluations); the budget stays the bound.
cpu:
  refine:
    init_policy: prior
    stop_when_tracked_evaluations: 5
    num_envs: 64
    num_steps_per_env: 32
    dual: "off"
    max_seconds: 1200.0
    eval_interval_iterations: 4
    average_decay: 0.9
    checkpoint_interval_iterations: 50
    rest_trial: true
    ppo:
      num_learning_epochs: 2
      actor_hidden_dims: [256, 256, 128]
      critic_hidden_dims: [256, 256, 128]
    buffer:
      adaptive_sampling: false
      kinematic_updates: "off"
  env:
    raw_goal_features: false
    rigid_fingertip_features: none
    sim:
      preset: body
      object_friction: 1.0
      grasp_squeeze_m: 0.15
      carry_seat_min_height_m: 0.1
test:
  refine:
    num_envs: 4
    num_steps_per_env: 8
    dual: two
    max_seconds: 0.0
    max_samples: 128
    eval_interval_iterations: 2
    checkpoint_interval_iterations: 2
    target_refresh_iterations: 1
    ppo:
      actor_hidden_dims: [32, 32]
      critic_hidden_dims: [32, 32]
      num_mini_batches: 2
      num_learning_epochs: 1
    buffer:
      traverse_passes: 1
      ramp_rollouts: 20
      min_rollout_steps: 3
      skip_first_steps: 1
      skip_last_steps: 1
      min_update_score: 0.05
      min_segment_frames: 3
      blend_frames: 1
  env:
    sim:
      preset: body
