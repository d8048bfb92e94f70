"""The legged-robot layer between a robot value and a task: `LeggedEnv`.

* `env`: `LeggedEnv` (model build, reset of the physics state, DR, the delayed PD loop,
  contacts, feet, pushes, the obs noise, the `State` of a reset and of a step,
  `carry_over`, the generic `mirror_state`);
* `config`: `LeggedConfig`, the physics, DR and push settings a task config inherits;
* `geometry`: quaternions (wxyz), heading, the upright cosine;
* `dr`, `control`, `contacts`, `ids`: the machinery's pure functions;
* `obs`: the observation terms every task's actor frame has (gravity, forward, q − q0);
* `rear_stand`: what the three CyberDog2 tasks share (privileged critic terms, info
  entries, terminations, reward terms, the reward curriculum's update).

Everything acts on one unbatched env; `VecEnv` vmaps it. The reward terms and the
reward curriculum tasks share are in `symmrl.envs.rewards`.
"""

from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.legged.contacts import contact_forces, floor_distance
from symmrl.envs.legged.control import delay_push, init_delay, physics_step, push
from symmrl.envs.legged.dr import (
    apply_dr,
    default_float,
    motor_from_uniform,
    motor_uniforms,
    physx_friction,
    sample_dr,
)
from symmrl.envs.legged.env import DATA_INPUTS, Kinematics, LeggedEnv, Simulated
from symmrl.envs.legged.geometry import (
    heading,
    quat_rotate,
    quat_rotate_inv,
    upright_cos,
    wrap_angle,
    yaw_quat,
)
from symmrl.envs.legged.ids import RobotIds, robot_ids

__all__ = [
    "DATA_INPUTS",
    "Kinematics",
    "LeggedConfig",
    "LeggedEnv",
    "RobotIds",
    "Simulated",
    "apply_dr",
    "contact_forces",
    "default_float",
    "delay_push",
    "floor_distance",
    "heading",
    "init_delay",
    "motor_from_uniform",
    "motor_uniforms",
    "physics_step",
    "physx_friction",
    "push",
    "quat_rotate",
    "quat_rotate_inv",
    "robot_ids",
    "sample_dr",
    "upright_cos",
    "wrap_angle",
    "yaw_quat",
]
