# Slope walking exactly as the reference trained it: rsl_rl's PPO settings of SymmLoco's
# cyber2_walk_slope config (lr 6e-5, [512, 256, 128] ELU, 30000 iterations), its network
# parameterisation (raw std, PyTorch init, no observation normalisation) and its
# storage-time augmentation for aug, without symmrl's safeguards (dual clip, behaviour
# weights); docs/deviations.md §22-§24 and §28-§31. eqic still ties its std across
# mirrored joints, which exact equivariance needs (symmrl.nets.policy).
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
task: slope
total_steps: 5898240000    # 30000 iterations x 8192 envs x 24 steps
seed: 13
updates_per_call: 10
checkpoint_every: 500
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
  dual_clip: null           # the reference has none (symmrl's presets: 3.0, §23)
  aug_weight_max: null      # weight 1 (symmrl's presets: 1.0, §24)
  aug_mode: reference       # mirrored copies with copied log-prob and value (§31)
  gamma: 0.99
  gae_lambda: 0.95
  value_coef: 1.0
  clip_value_loss: true
  entropy_coef: 0.01
  max_grad_global_norm: 1.0
  actor_hidden: [512, 256, 128]
  critic_hidden: [512, 256, 128]
  activation: elu
  init_std: 1.0
  std_param: raw            # sigma itself is the parameter (rsl_rl; §28)
  weight_init: torch        # PyTorch nn.Linear init (§29)
  normalize_obs: false      # raw observations (§30)
env: {}
