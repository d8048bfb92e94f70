task: door
variant: eqic
nets: equivariant
seeds: 1
seed: 13
obs_size: 215
action_size: 12
actor_hidden:
- 256
- 256
- 256
activation: elu
obs_clip: 10.0
normalize_obs: true
std_param: log
env:
  side: right
