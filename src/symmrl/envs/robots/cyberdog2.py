"""Xiaomi CyberDog2: named constants and the robot value `CYBERDOG2`.

Numbers follow the SymmLoco reference (HybridRobotics/SymmLoco, ``legged_gym/envs/
cyberdog2/``): default and "sit" poses, PD gains, torque limit, timing, the action delay, DR
ranges; the model is ``assets/mjcf/cyberdog2/cyberdog2.xml`` (see its README.md). Its
names (joints, feet and links in qpos order FL, FR, RL, RR × hip, thigh, calf) and
mirror representations are the quadruped convention's (`symmrl.envs.robots.quadruped`).

Actuation: the 12 actuators are MuJoCo ``<position>`` servos with kp = 30, kv = 3 and
forcerange ±12, so MuJoCo evaluates the reference law (`Robot.pd_torque`) itself at
every physics substep with ``data.ctrl = joint_targets(action)``. Why not ``<motor>`` +
an explicit torque: the light calves make an explicit ``−Kd q̇`` unstable at dt = 5 ms
(Kd dt / I_eff = 12.6 > 2 at the knee); the ``implicitfast`` integrator treats the kv
term implicitly and is stable.
"""

from __future__ import annotations

import numpy as np

from symmrl.envs.robots.base import ActionDelay, DRConfig

# the quadruped convention's names (joints, feet, links, mirror reps) are this robot's
from symmrl.envs.robots.quadruped import *  # noqa: F403
from symmrl.envs.robots.quadruped import FOOT_NAMES, quadruped_robot

BASE_GEOMS = ("trunk", "head", "head_top")
"""Collision geoms on the trunk body (the reference's base incl. the collapsed head)."""

DEFAULT_ANGLES = np.tile(np.array([0.0, -45.0 / 57.3, 70.0 / 57.3]), 4)
"""q0: joint angles for action = 0 (hip 0, thigh -0.7853, calf 1.2216 rad)."""
SIT_ANGLES = np.tile(np.array([0.0, -80.0 / 57.3, 135.0 / 57.3]), 4)
"""Initial "sit" pose of the stand_turn / slope / door tasks."""
SIT_BASE_HEIGHT = 0.11
"""Reference initial base z for the sit pose. NB: the feet start 2.5 cm inside the
floor there (lowest point of the legs is 0.135 m below the base); PhysX pushes the robot
out. Also the keyframe ``sit`` in scene_flat.xml."""

ACTION_SCALE = 0.25
KP = 30.0
KD = 3.0
TORQUE_LIMIT = 12.0
"""Motor torque limit, N m (the URDF says 12.0001)."""
FOOT_RADIUS = 0.019
SIM_DT = 0.005
N_SUBSTEPS = 4
CTRL_DT = SIM_DT * N_SUBSTEPS
"""Policy period: 0.02 s (50 Hz)."""

HIP_LIMIT = 0.680678408278
THIGH_RANGE_FRONT = (-2.79252680319, 1.32645023152)
THIGH_RANGE_REAR = (-3.14159265359, 0.977384381117)
CALF_RANGE = (0.523598775598, 2.53072741539)
JOINT_LOWER = np.array([-HIP_LIMIT, THIGH_RANGE_FRONT[0], CALF_RANGE[0]] * 2
                       + [-HIP_LIMIT, THIGH_RANGE_REAR[0], CALF_RANGE[0]] * 2)
JOINT_UPPER = np.array([HIP_LIMIT, THIGH_RANGE_FRONT[1], CALF_RANGE[1]] * 2
                       + [HIP_LIMIT, THIGH_RANGE_REAR[1], CALF_RANGE[1]] * 2)

FLOOR_FRICTION = 0.2
DR = DRConfig(
    friction=(1.0, 3.0), restitution=(0.0, 0.4), base_mass=(-0.5, 0.5), com_xz=(-0.01, 0.01),
    hip_mass=(0.0, 0.1), thigh_mass=(-0.05, 0.05), calf_mass=(-0.05, 0.05),
    foot_mass=(-0.01, 0.01), joint_damping=(0.02, 0.06), joint_friction=(0.03, 0.08),
    kp_factor=(0.8, 1.2), kd_factor=(0.8, 1.2), floor_friction=FLOOR_FRICTION,
)
"""The reference's domain randomization, shared by the stand_turn, slope and door tasks."""

SUPPORT_BODIES = FOOT_NAMES + ("RL_calf", "RR_calf")
"""Bodies whose floor contacts stay in the solver with ``solver_contacts="support"``:
the feet and the rear knees, what a standing or turning robot rests on."""

PHYSICS = {
    # the MJCF's <option> (Newton, 2 iterations), every robot-floor contact solved, no
    # rotor inertia: the reference's physics as far as MuJoCo can follow PhysX
    "reference": {"solver_contacts": "all"},
    # 2.4x the reference's speed on an H100 (docs/deviations.md §27). The rotor inertia
    # changes the dynamics: policies trained here fall far more often in "reference"
    "fast": {"solver": "CG", "solver_iterations": 1, "armature": 0.005,
             "solver_contacts": "support"},
}
"""Physics profiles: defaults for the solver fields of a task config left at None."""

SCENES = ("flat", "door", "slope")
"""Scene files ``assets/mjcf/cyberdog2/scene_<name>.xml``."""

CYBERDOG2 = quadruped_robot(
    name="cyberdog2", scenes=SCENES, support_bodies=SUPPORT_BODIES,
    default_pose=tuple(DEFAULT_ANGLES.tolist()), poses={"sit": tuple(SIT_ANGLES.tolist())},
    action_scale=ACTION_SCALE, kp=KP, kd=KD, torque_limit=TORQUE_LIMIT,
    joint_lower=tuple(JOINT_LOWER.tolist()), joint_upper=tuple(JOINT_UPPER.tolist()),
    foot_radius=FOOT_RADIUS,
    sim_dt=SIM_DT, n_substeps=N_SUBSTEPS, delay=ActionDelay(depth=7, lag_swing=6, lag_stance=1),
    dr=DR, physics=PHYSICS,
)
"""CyberDog2 as a value: what `symmrl.envs.legged.LeggedEnv` builds an env from."""
