# Door pushing, symmrl's recipe: configs/stand_turn.yaml (the reference's common rsl_rl
# PPO settings, CyberCommonCfgPPO, with init_std 0.5 and 300M steps, docs/deviations.md
# §33) with what the reference's door config changes (SymmLoco c2_pushdoor_config.py,
# CyberPushDoorCfgPPO* extends CyberCommonCfgPPO: lr 2.5e-4, [256, 256, 256] ELU). The
# reference trains 3.9B steps (20000 iterations x 8192 envs x 24 steps).
# door_reference.yaml is the reference. One side (the reference's default, right); the
# paper's "2 sides": --env side=both.
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
extends: stand_turn
task: door
ppo:
  learning_rate: 2.5e-4
  actor_hidden: [256, 256, 256]
  critic_hidden: [256, 256, 256]
env:
  side: right               # right | left | both (each episode draws its side)
