# Probe task (symmrl.envs.probe): small nets and batches so a correct PPO solves it in
# well under a minute on 2 CPU cores. Any TrainConfig field may appear; unknown keys are
# errors. The env: section holds task overrides passed to symmrl.envs.make.
task: probe
total_steps: 153600        # 100 updates of 64 envs x 24 steps
updates_per_call: 10
checkpoint_every: 50
ppo:
  num_envs: 64
  num_steps: 24
  num_epochs: 5
  num_minibatches: 4
  learning_rate: 1.0e-3
  actor_hidden: [32, 32]
  critic_hidden: [32, 32]
  activation: elu
  init_std: 1.0
env:
  episode_length: 50
