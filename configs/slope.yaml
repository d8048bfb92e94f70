# Slope walking, symmrl's recipe: configs/stand_turn.yaml (the reference's common rsl_rl
# PPO settings with init_std 0.5 and 300M steps, docs/deviations.md §33) with the
# reference's slope learning rate (SymmLoco cyber2_walk_slope config: lr 6e-5,
# [512, 256, 128] ELU as stand_turn). The reference trains 5.9B steps (30000 iterations
# x 8192 envs x 24 steps). slope_reference.yaml is the reference.
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
extends: stand_turn
task: slope
ppo:
  learning_rate: 6.0e-5
