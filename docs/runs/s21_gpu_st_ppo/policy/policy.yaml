task: stand_turn
variant: ppo
nets: mlp
seeds: 1
seed: 13
obs_size: 141
action_size: 12
actor_hidden:
- 512
- 256
- 128
activation: elu
obs_clip: 10.0
normalize_obs: true
std_param: log
env: {}
