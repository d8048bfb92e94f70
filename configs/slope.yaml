# Slope walking, symmrl's recipe (as configs/stand_turn.yaml): the reference's rsl_rl PPO
# hyperparameters (SymmLoco cyber2_walk_slope config: lr 6e-5, [512, 256, 128] ELU) with
# a smaller initial action std (0.5; the reference: 1.0, docs/deviations.md §33) and 300M
# steps instead of 5.9B. slope_reference.yaml is the reference.
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
task: slope
total_steps: 300000000     # the reference: 5898240000 (30000 iterations x 8192 envs x 24 steps)
seed: 13
updates_per_call: 10
checkpoint_every: 100      # every 19.7M steps
ppo:
  num_envs: 8192
  num_steps: 24
  num_epochs: 5
  num_minibatches: 4        # minibatch 49152
  permutation: update       # one shuffle per update, shared by all epochs
  learning_rate: 6.0e-5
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
  init_std: 0.5             # the reference: 1.0 (docs/deviations.md §33)
env: {}
