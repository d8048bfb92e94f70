"""Unitree Go1: named constants and the robot value `GO1`.

Numbers follow the SymmLoco reference's ``dribbling`` branch (a DribbleBot fork:
``dribblebot/envs/go1/go1_config.py``, ``scripts/train_dribbling.py``, the Go1 URDF):
the default pose, action scale 0.25 with the hip actions ×0.5, decimation 4 at dt 0.005, a fixed
30 ms (6-substep) action delay, the torque limit 33.5 N m, the DR ranges of the
dribbling task; the model is ``assets/mjcf/go1/go1.xml`` (see its README.md). Its
names (joints, feet and links in qpos order FL, FR, RL, RR × hip, thigh, calf) and
mirror representations are the quadruped convention's (`symmrl.envs.robots.quadruped`;
the origins of the thigh bodies, `THIGH_NAMES`, are the reference's ``*_thigh_shoulder``).

Actuation: the reference drives Go1 with a learned actuator net (``unitree_go1.pt``);
`GO1` uses a PD law with the reference's (unused) gains Kp 20, Kd 0.5 instead, as
MuJoCo ``<position>`` servos clipped at ±33.5 N m (docs/deviations.md, "Go1 /
dribble"). ``dataclasses.replace(GO1, actuator=ActuatorNet.load(path))`` swaps in a
learned actuator model (`symmrl.envs.robots.actuator`).
"""

from __future__ import annotations

import numpy as np

from symmrl.envs.robots.base import ActionDelay, DRConfig

# the quadruped convention's names (joints, feet, links, mirror reps) are this robot's
from symmrl.envs.robots.quadruped import *  # noqa: F403
from symmrl.envs.robots.quadruped import FOOT_NAMES, quadruped_robot

DEFAULT_ANGLES = np.array([0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5])
"""q0: joint angles for action = 0 (hips ±0.1 outward, thighs 0.8 front / 1.0 rear,
calves −1.5 rad)."""
BASE_HEIGHT = 0.34
"""Reference initial base z."""

ACTION_SCALE = 0.25
HIP_SCALE = 0.5
"""The reference's ``hip_scale_reduction``: hip targets move half as far per action."""
ACTION_SCALE_FACTORS = tuple(np.tile([HIP_SCALE, 1.0, 1.0], 4).tolist())
KP = 20.0
KD = 0.5
TORQUE_LIMIT = 33.5
"""Motor torque limit, N m (the URDF's effort)."""
FOOT_RADIUS = 0.02
SIM_DT = 0.005
N_SUBSTEPS = 4
CTRL_DT = SIM_DT * N_SUBSTEPS
"""Policy period: 0.02 s (50 Hz)."""
DELAY_SUBSTEPS = 6
"""The reference's fixed ``lag_timesteps``: 6 substeps = 30 ms."""

HIP_LIMIT = 0.802851455917
THIGH_RANGE = (-1.0471975512, 4.18879020479)
CALF_RANGE = (-2.69653369433, -0.916297857297)
JOINT_LOWER = np.array([-HIP_LIMIT, THIGH_RANGE[0], CALF_RANGE[0]] * 4)
JOINT_UPPER = np.array([HIP_LIMIT, THIGH_RANGE[1], CALF_RANGE[1]] * 4)

ROBOT_FRICTION = 1.0
"""The robot's friction, not randomized in the dribbling task (assumed Isaac Gym's
default material, 1.0)."""
GROUND_FRICTION = (0.7, 4.0)
"""The dribbling task's per-tile ground friction range."""
DR = DRConfig(
    friction=(ROBOT_FRICTION, ROBOT_FRICTION), restitution=(0.0, 0.0), base_mass=(-1.0, 3.0),
    com_xz=(0.0, 0.0), hip_mass=(0.0, 0.0), thigh_mass=(0.0, 0.0), calf_mass=(0.0, 0.0),
    foot_mass=(0.0, 0.0), joint_damping=(0.0, 0.0), joint_friction=(0.0, 0.0),
    kp_factor=(1.0, 1.0), kd_factor=(1.0, 1.0), floor_friction=float(np.mean(GROUND_FRICTION)),
    motor_strength=(0.99, 1.01), motor_offset=(-0.002, 0.002),
)
"""The dribbling task's randomization of the robot: payload U(−1, 3) kg, motor strength
U(0.99, 1.01) and offsets U(±0.002) rad (the reference also draws Kp/Kd factors, which
its actuator net ignores: 1 here). The task draws the ground friction per env."""

SUPPORT_BODIES = FOOT_NAMES
"""Bodies whose floor contacts stay in the solver with ``solver_contacts="support"``."""

PHYSICS = {
    # the MJCF's <option> (Newton, 2 iterations), every floor contact solved, no armature
    "reference": {"solver_contacts": "all"},
}
"""Physics profiles: defaults for the solver fields of a task config left at None."""

SCENES = ("flat", "ball")
"""Scene files ``assets/mjcf/go1/scene_<name>.xml`` (``ball``: with the dribbling ball)."""

GO1 = quadruped_robot(
    name="go1", scenes=SCENES, support_bodies=SUPPORT_BODIES,
    default_pose=tuple(DEFAULT_ANGLES.tolist()), poses={},
    action_scale=ACTION_SCALE, action_scale_factors=ACTION_SCALE_FACTORS,
    kp=KP, kd=KD, torque_limit=TORQUE_LIMIT,
    joint_lower=tuple(JOINT_LOWER.tolist()), joint_upper=tuple(JOINT_UPPER.tolist()),
    foot_radius=FOOT_RADIUS, sim_dt=SIM_DT, n_substeps=N_SUBSTEPS,
    delay=ActionDelay(depth=DELAY_SUBSTEPS + 1, lag_swing=DELAY_SUBSTEPS,
                      lag_stance=DELAY_SUBSTEPS, fill="zero"),
    dr=DR, physics=PHYSICS,
)
"""Go1 as a value: what `symmrl.envs.legged.LeggedEnv` builds an env from."""
