# Stand turning exactly as the reference trained it: rsl_rl's PPO settings of SymmLoco's
# cyber2_stand_dance config, its network parameterisation (raw std, PyTorch init, no
# observation normalisation) and its storage-time augmentation for aug (copied
# log-probs), without symmrl's safeguards (dual clip, behaviour weights).
# docs/deviations.md §22-§24 and §28-§31 say what each of these changes. One difference
# stays: eqic ties its std across mirrored joints (the reference: a free 12-vector),
# which exact equivariance needs (symmrl.nets.policy).
# configs/stand_turn.yaml with these keys on top (extends: nested sections key by key).
# Partial TrainConfig; unknown keys are errors. env: task overrides for symmrl.envs.make.
extends: stand_turn
total_steps: 5898240000    # 30000 iterations x 8192 envs x 24 steps
checkpoint_every: 500
ppo:
  dual_clip: null           # the reference has none (symmrl's presets: 3.0, §23)
  aug_weight_max: null      # weight 1 (symmrl's presets: 1.0, §24)
  aug_mode: reference       # mirrored copies with copied log-prob and value (§31)
  init_std: 1.0
  std_param: raw            # sigma itself is the parameter (rsl_rl; §28)
  weight_init: torch        # PyTorch nn.Linear init (§29)
  normalize_obs: false      # raw observations (§30)
