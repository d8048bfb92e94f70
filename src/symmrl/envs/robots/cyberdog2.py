"""Xiaomi CyberDog2: named constants, the reference PD control law and model loading.

Everything a task needs to know about the robot lives here, as named values:
joint and foot names in qpos order (FL, FR, RL, RR x hip, thigh, calf), default and
"sit" poses, PD gains, torque limit, timing, and the mirror representation of joint
quantities. Numbers follow the SymmLoco reference (spec/reference-tasks.md section 1);
the model itself is ``assets/mjcf/cyberdog2/cyberdog2.xml`` (see its README.md).

Actuation: the 12 actuators are MuJoCo ``<position>`` servos with kp = 30, kv = 3 and
forcerange +-12, so MuJoCo evaluates the reference law `pd_torque` itself at every
physics substep with ``data.ctrl = joint_targets(action)``; ``actuator_force`` is that
torque. Why not ``<motor>`` + an explicit torque: the light calves make an explicit
``-Kd qdot`` unstable at dt = 5 ms (Kd dt / I_eff = 12.6 > 2 at the knee); the
``implicitfast`` integrator treats the kv term implicitly and is stable. Per-joint gain
factors (kp_f, kd_f) are applied to the model with `set_pd_gains`.
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from symmrl.envs.robots import asset_path
from symmrl.symmetry import quadruped_joints

LEGS = ("FL", "FR", "RL", "RR")
"""Leg order used for every per-leg and per-joint array (qpos[7:19], qvel[6:18])."""
JOINT_KINDS = ("hip", "thigh", "calf")
JOINT_NAMES = tuple(f"{leg}_{kind}_joint" for leg in LEGS for kind in JOINT_KINDS)
ACTUATOR_NAMES = tuple(f"{leg}_{kind}" for leg in LEGS for kind in JOINT_KINDS)
FOOT_NAMES = tuple(f"{leg}_foot" for leg in LEGS)
"""Foot body, foot sphere geom and foot-centre site all carry these names."""
CALF_NAMES = tuple(f"{leg}_calf" for leg in LEGS)
THIGH_NAMES = tuple(f"{leg}_thigh" for leg in LEGS)
HIP_NAMES = tuple(f"{leg}_hip" for leg in LEGS)
TRUNK_BODY = "trunk"
BASE_GEOMS = ("trunk", "head", "head_top")
"""Collision geoms on the trunk body (the reference's base incl. the collapsed head)."""
IMU_SITE = "imu"
ROOT_JOINT = "root"
NUM_JOINTS = 12

JOINT_REP = quadruped_joints()
"""Mirror action on every 12-vector of joint quantities (q, qdot, actions, targets)."""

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

ROBOT_FRICTION_RANGE = (1.0, 3.0)
FLOOR_FRICTION = 0.2

SCENES = ("flat",)
"""Scene files ``assets/mjcf/cyberdog2/scene_<name>.xml``."""


def joint_targets(action: jnp.ndarray) -> jnp.ndarray:
    """PD targets from a policy action: ``q0 + 0.25 a``. Shapes ``[..., 12]``."""
    return jnp.asarray(DEFAULT_ANGLES) + ACTION_SCALE * action


def action_for_targets(q: jnp.ndarray) -> jnp.ndarray:
    """The action whose PD targets are ``q``: ``(q − q0)/0.25``, the inverse of `joint_targets`."""
    return (q - jnp.asarray(DEFAULT_ANGLES)) / ACTION_SCALE


def pd_torque(
    target: jnp.ndarray,
    q: jnp.ndarray,
    qd: jnp.ndarray,
    kp_factor: jnp.ndarray | float = 1.0,
    kd_factor: jnp.ndarray | float = 1.0,
) -> jnp.ndarray:
    """The reference joint torque, recomputed every physics substep.

    ``tau = clip(Kp kp_f (target - q) - Kd kd_f qd, +-12)``.

    Args:
      target: ``[..., 12]`` joint targets (see `joint_targets`).
      q, qd: ``[..., 12]`` joint angles and velocities (qpos[7:19], qvel[6:18]).
      kp_factor, kd_factor: per-joint gain factors (``[12]`` or scalar); domain
        randomization samples them in U(0.8, 1.2).

    Returns:
      ``[..., 12]`` torques; equal to ``data.actuator_force`` when ``data.ctrl = target``
      and the actuator gains are set with `set_pd_gains(model, kp_factor, kd_factor)`.
    """
    tau = KP * kp_factor * (target - q) - KD * kd_factor * qd
    return jnp.clip(tau, -TORQUE_LIMIT, TORQUE_LIMIT)


def physx_friction(mu_robot, mu_floor=FLOOR_FRICTION):
    """PhysX's default combine mode (average) of two friction coefficients.

    MuJoCo uses the higher-priority geom's friction; the floor has priority 1, so a task
    reproduces PhysX by writing this value into the floor's ``geom_friction[:, 0]``.
    """
    return 0.5 * (mu_robot + mu_floor)


def scene_path(scene: str = "flat") -> str:
    """Absolute path of ``scene_<scene>.xml``; raises ValueError on an unknown name."""
    if scene not in SCENES:
        raise ValueError(f"unknown cyberdog2 scene {scene!r}; choose one of: {', '.join(SCENES)}")
    return str(asset_path("cyberdog2", f"scene_{scene}.xml"))


def load_model(scene: str = "flat") -> mujoco.MjModel:
    """Compile the CyberDog2 scene ``scene`` (e.g. ``"flat"``) into an ``mujoco.MjModel``."""
    return mujoco.MjModel.from_xml_path(scene_path(scene))


def joint_qpos_adr(model: mujoco.MjModel) -> np.ndarray:
    """``[12]`` qpos addresses of the actuated joints, looked up by name."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])


def joint_dof_adr(model: mujoco.MjModel) -> np.ndarray:
    """``[12]`` qvel addresses of the actuated joints, looked up by name."""
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in JOINT_NAMES])


def set_pd_gains(model, kp_factor=1.0, kd_factor=1.0):
    """Return ``model`` (``mjx.Model``) with the servo gains ``Kp kp_f`` and ``Kd kd_f``.

    Pure and jit/vmap-friendly (it only replaces two arrays). Assumes the 12 actuators are
    the model's only ones, in `ACTUATOR_NAMES` order (true for every CyberDog2 scene).

    Args:
      model: an ``mjx.Model`` (anything with ``actuator_gainprm``/``actuator_biasprm``
        and ``.replace``).
      kp_factor, kd_factor: ``[12]`` or scalar per-joint factors.
    """
    kp = KP * jnp.broadcast_to(jnp.asarray(kp_factor, float), (NUM_JOINTS,))
    kd = KD * jnp.broadcast_to(jnp.asarray(kd_factor, float), (NUM_JOINTS,))
    gain = jnp.asarray(model.actuator_gainprm).at[:, 0].set(kp)
    bias = jnp.asarray(model.actuator_biasprm).at[:, 1].set(-kp).at[:, 2].set(-kd)
    return model.replace(actuator_gainprm=gain, actuator_biasprm=bias)
