"""The mirror symmetry of MuJoCo Playground's Go1 joystick task (``Go1JoystickFlatTerrain``).

Playground's Go1 (``mujoco_playground/_src/locomotion/go1``) orders its joints FR, FL,
RR, RL × (abduction, hip, knee), qpos ``[7:19]``; the mirror y → −y swaps the legs of
each pair and negates the abduction joints, which is `quadruped_joints()` for this order
too (the swap is FR↔FL, RR↔RL either way). Its observations (``joystick.py``,
``_get_obs``), term by term, with each term's representation:

* ``state`` (48): local linear velocity (3, polar), gyro (3, axial), gravity in the IMU
  frame (3, polar), joint angles − default pose (12, joints), joint velocities (12),
  last action (12), command (vx, vy, ωz) (3, velocity command);
* ``privileged_state`` (123): ``state`` and then the noise-free gyro, accelerometer
  (polar), gravity, local linear velocity, world angular velocity (axial), joint angles,
  joint velocities, actuator forces (joints), foot contacts (4, legs), foot world
  velocities (4 × 3, legs × polar), feet air time (4, legs), the perturbation force on
  the trunk (3, polar) and the "perturbation due" flag (1, invariant).

`GO1_JOYSTICK` is the `MDPSymmetry`, `GO1_JOYSTICK_MIRROR` the `StateMirror` (qpos,
qvel, ctrl and every info entry of the joystick's reset dict). `make_env(name)` loads a
Playground Go1 joystick env and wraps it (`symmrl.envs.playground.from_playground`),
with Playground's own Go1 domain randomiser when ``randomize``.

The model is not exactly mirror symmetric (the mirror check, tests/test_playground.py):
the trunk's COM is at y = +2 mm and its inertia has asymmetric products, the calves'
COMs are not mirrored (y = +1 mm on both sides), and the IMU site (where the gyro,
accelerometer and velocimeter sit) is at y = −66.6 mm, so the local linear velocity and
the accelerometer of a mirrored state differ from the mirrored readings by the ω × r
terms of that offset. `symmetrize(env)` (``--env symmetric=true``) removes all of
these, as symmrl's own Go1 MJCF does (docs/deviations.md).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.playground import PlaygroundEnv, StateMirror, from_playground, load
from symmrl.symmetry import (
    MDPSymmetry,
    ObsSpec,
    SignedPerm,
    Term,
    axial_vector,
    invariant,
    leg_perm_joints,
    polar_vector,
    quadruped_joints,
    quadruped_legs,
    velocity_command,
)

__all__ = ["GO1_JOYSTICK", "GO1_JOYSTICK_MIRROR", "TASKS", "STATE_SPEC", "PRIVILEGED_SPEC",
           "PlaygroundGo1Config", "make_env", "symmetrize", "task_spec"]

TASKS = ("Go1JoystickFlatTerrain", "Go1JoystickRoughTerrain")
"""The Playground envs this symmetry describes (the same observations and info)."""
J = quadruped_joints()
FEET_VEC = leg_perm_joints([1, 0, 3, 2], [1, -1, 1])
"""Per-foot 3-vectors, leg-major: legs swap, each a polar vector."""

STATE_SPEC = ObsSpec((
    Term("local_linvel", polar_vector(), "IMU-frame linear velocity, m/s (noisy)"),
    Term("gyro", axial_vector(), "IMU angular velocity, rad/s (noisy)"),
    Term("gravity", polar_vector(), "gravity direction in the IMU frame (noisy)"),
    Term("joint_pos", J, "joint angles − default pose, rad (noisy)"),
    Term("joint_vel", J, "joint velocities, rad/s (noisy)"),
    Term("last_act", J, "previous action"),
    Term("command", velocity_command(), "(vx, vy, ωz) command"),
))
PRIVILEGED_SPEC = ObsSpec((
    Term("gyro_true", axial_vector()),
    Term("accelerometer", polar_vector()),
    Term("gravity_true", polar_vector()),
    Term("local_linvel_true", polar_vector()),
    Term("global_angvel", axial_vector()),
    Term("joint_pos_true", J),
    Term("joint_vel_true", J),
    Term("actuator_force", J),
    Term("last_contact", quadruped_legs()),
    Term("feet_vel", FEET_VEC, "world-frame foot velocities, 4 × 3"),
    Term("feet_air_time", quadruped_legs()),
    Term("pert_force", polar_vector(), "push force on the trunk, N"),
    Term("pert_due", invariant(), "1 when a push is due"),
))
"""The privileged extras: ``privileged_state = concat(state, extras)``."""

GO1_JOYSTICK = MDPSymmetry(STATE_SPEC.rep, STATE_SPEC.rep.concat(PRIVILEGED_SPEC.rep),
                           J)

_ROOT_QPOS = SignedPerm(range(7), [1, -1, 1, 1, -1, 1, -1])  # (x, −y, z), (w, −qx, qy, −qz)
_ROOT_QVEL = SignedPerm.concat([polar_vector(), axial_vector()])
GO1_JOYSTICK_MIRROR = StateMirror(
    qpos=SignedPerm.concat([_ROOT_QPOS, J]),
    qvel=SignedPerm.concat([_ROOT_QVEL, J]),
    ctrl=J,
    info=InfoSpec((
        InfoTerm("rng", None, "key (not mirrored: noise and command draws differ)"),
        InfoTerm("command", velocity_command()),
        InfoTerm("steps_until_next_cmd", None),
        InfoTerm("last_act", J),
        InfoTerm("last_last_act", J),
        InfoTerm("feet_air_time", quadruped_legs()),
        InfoTerm("last_contact", quadruped_legs()),
        InfoTerm("swing_peak", quadruped_legs()),
        InfoTerm("steps_until_next_pert", None),
        InfoTerm("pert_duration_seconds", None),
        InfoTerm("pert_duration", None),
        InfoTerm("steps_since_last_pert", None),
        InfoTerm("pert_steps", None),
        InfoTerm("pert_dir", polar_vector()),
        InfoTerm("pert_mag", None),
    )),
)


def symmetrize(env: Any) -> Any:
    """Makes the Go1 model mirror symmetric, in place, and rebuilds the env's MJX model.

    The IMU site and the trunk's COM move onto the sagittal plane (y = 0), the trunk's
    inertia becomes its mirror average ``(I + M I M) / 2``, and each right body's COM and
    inertia become the mirror image of its left partner's (the pairing of
    `symmrl.envs.mirror_check.check_mirror`). Returns ``env``.
    """
    import mujoco
    from mujoco import mjx

    from symmrl.envs.mirror_check import M, check_mirror

    m = env.mj_model
    m.site_pos[m.site("imu").id, 1] = 0.0
    pairs = check_mirror(m).body_pairs
    for name, partner in pairs.items():
        a, b = m.body(name).id, m.body(partner).id
        if a != b and m.body_ipos[a, 1] < m.body_ipos[b, 1]:
            continue  # set each pair once, from its left (y > 0) body
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[a])
        rot = rot.reshape(3, 3)
        tensor = M @ rot @ np.diag(m.body_inertia[a]) @ rot.T @ M
        if a == b:
            tensor = 0.5 * (tensor + rot @ np.diag(m.body_inertia[a]) @ rot.T)
        values, vectors = np.linalg.eigh(tensor)
        if np.linalg.det(vectors) < 0:
            vectors[:, 0] *= -1
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, vectors.ravel())
        m.body_ipos[b] = M @ m.body_ipos[a] if a != b else 0.5 * (
            m.body_ipos[a] + M @ m.body_ipos[a])
        m.body_iquat[b], m.body_inertia[b] = quat, values
    env._mjx_model = mjx.put_model(m, impl=env.mjx_model.impl.value)
    return env


def make_env(name: str = "Go1JoystickFlatTerrain", *, randomize: bool = True,
             config_overrides: dict | None = None, symmetric: bool = False) -> PlaygroundEnv:
    """Playground's Go1 joystick env ``name`` as a symmrl env.

    Args:
      name: one of `TASKS`.
      randomize: Playground's Go1 domain randomiser (floor friction, joint friction and
        armature, trunk COM, link masses, qpos0) on.
      config_overrides: Playground config overrides (``impl`` defaults to ``"jax"``).
      symmetric: `symmetrize` the model first.

    Raises:
      ValueError: an unknown ``name``.
    """
    if name not in TASKS:
        raise ValueError(f"no symmrl symmetry for Playground env {name!r}; choose one of: "
                         f"{', '.join(TASKS)}")
    env = load(name, config_overrides)
    if symmetric:
        symmetrize(env)
    dr = None
    if randomize:
        from mujoco_playground import registry

        dr = registry.get_domain_randomizer(name)
    return from_playground(env, GO1_JOYSTICK, mirror=GO1_JOYSTICK_MIRROR,
                           randomization_fn=dr)


@dataclasses.dataclass(frozen=True)
class PlaygroundGo1Config:
    """Settings of a ``playground:Go1Joystick...`` task (``--env KEY=VALUE``)."""

    symmetric: bool = False
    """move the trunk COM and the IMU site onto the mirror plane (`symmetrize`)"""
    impl: str = "jax"
    """MJX implementation: jax (MJX on JAX) or warp (needs NVIDIA Warp)"""
    noise_level: float = 1.0
    """Playground's observation noise level (0: none)"""


def task_spec(name: str):
    """The registry's `TaskSpec` of ``playground:<name>`` (eval: the mean return)."""
    from symmrl.envs.registry import TaskSpec

    def factory(config: PlaygroundGo1Config, *, randomize: bool = True) -> PlaygroundEnv:
        overrides = {"impl": config.impl, "noise_config.level": config.noise_level}
        return make_env(name, randomize=randomize, config_overrides=overrides,
                        symmetric=config.symmetric)

    return TaskSpec(factory, PlaygroundGo1Config)
