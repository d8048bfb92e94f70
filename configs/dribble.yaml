# Dribbling (Go1), reference hyperparameters (SymmLoco branch dribbling, dribblebot configs): 3000 envs, 15000 iterations,
# lr 5e-5. As the reference, the actor reads the 15-frame history and the output of an adaptation
# module [256, 128] -> 6 (an MLP of the history, trained end to end; equivariant in eqic).
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
task: dribble
total_steps: 1080000000    # 15000 iterations x 3000 envs x 24 steps
seed: 13
updates_per_call: 10
checkpoint_every: 500
ppo:
  num_envs: 3000
  num_steps: 24
  num_epochs: 5
  num_minibatches: 4        # minibatch 18000
  permutation: update       # one shuffle per update, shared by all epochs
  learning_rate: 5.0e-5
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
  adaptation_hidden: [256, 128]   # the actor's adaptation module: history -> 6, fed to the actor
  activation: elu
  init_std: 1.0
env: {}                    # the reference's task settings are DribbleConfig's defaults
