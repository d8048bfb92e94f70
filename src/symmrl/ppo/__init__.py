"""PPO for symmrl: one algorithm, three variants (ppo, aug, eqic).

`config` (typed hyperparameters, the `Variant` table), `gae`, `losses` (pure, tested by
hand), `state` (the train state pytree), `rollout` and `train` (the jitted update and its
`lax.scan`), `checkpoint` (orbax) and `logging` (progress, CSV, TensorBoard).
"""
