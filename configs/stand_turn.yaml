# Stand turning, symmrl's recipe: the reference's rsl_rl PPO hyperparameters (SymmLoco
# cyber2_stand_dance config) with a smaller initial action std (0.5; the reference: 1.0,
# docs/deviations.md §33) and 300M steps instead of 5.9B. eqic on the reference physics
# reached a settled heading error of 0.144 rad at 256M steps (paper: 0.254; 2000 envs x
# 10 episodes; docs/benchmarks.md, session 9). stand_turn_reference.yaml is the reference.
# door.yaml and slope.yaml extend this file (their reference configs extend the same
# CyberCommonCfgPPO), so a change to the recipe here changes theirs.
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
task: stand_turn
total_steps: 300000000     # the reference: 5898240000 (30000 iterations x 8192 x 24)
seed: 13
updates_per_call: 10
checkpoint_every: 100      # every 19.7M steps (a crash loses at most ~40 s on an H200)
ppo:
  num_envs: 8192
  num_steps: 24
  num_epochs: 5
  num_minibatches: 4        # minibatch 49152
  permutation: update       # one shuffle per update, shared by all epochs
  learning_rate: 1.0e-4
  lr_schedule: fixed        # desired_kl 0.005 unused
  desired_kl: 0.005
  clip_eps: 0.2
  dual_clip: 3.0            # not in the reference (docs/deviations.md, PPO): keeps aug finite
  aug_weight_max: 1.0       # not in the reference: mirrored samples weighted by pi_old(g.a|g.s)/pi_old(a|s), <= 1
  gamma: 0.99
  gae_lambda: 0.95
  value_coef: 1.0
  clip_value_loss: true
  entropy_coef: 0.01
  max_grad_global_norm: 1.0
  actor_hidden: [512, 256, 128]
  critic_hidden: [512, 256, 128]
  activation: elu
  init_std: 0.5             # the reference: 1.0 (§33)
env: {}
