"""A legged robot as a value: `Robot`, with its `DRConfig` and `ActionDelay`.

A robot module (``symmrl.envs.robots.<name>``) builds one frozen `Robot` from named
constants, in the manner of Playground's ``go1/base.py`` + ``go1_constants.py`` but as
data: MJCF scenes; joint, actuator, foot and link names in qpos order; default and
named poses; action scale, PD gains, torque and joint limits; timing; the action delay;
the mirror representations of its joints, legs and free root; domain-randomization
ranges; physics profiles. `Robot.load_model` compiles a scene and checks, once per
scene, that the model is mirror symmetric with exactly the declared representations
(`symmrl.envs.mirror_check.check_mirror`).

Actuation is MuJoCo ``<position>`` servos: ``ctrl`` is the joint target
``q0 + action_scale · a`` (per joint, `Robot.action_scales`), and MuJoCo evaluates ``τ =
clip(Kp kp_f (target − q) − Kd kd_f q̇, ±torque_limit)`` at every physics substep
(`Robot.pd_torque` is that law; `Robot.set_pd_gains` writes the per-joint gain factors
into an ``mjx.Model``). `Robot.actuator` is the hook that turns targets into ``ctrl``
(`symmrl.envs.robots.actuator`: the PD servos, or a learned actuator model).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp
import mujoco
import numpy as np

from symmrl.envs.robots import asset_path
from symmrl.envs.robots.actuator import Actuator, PDServo
from symmrl.symmetry import SignedPerm

__all__ = ["ActionDelay", "DRConfig", "Robot"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class DRConfig:
    """Domain-randomization ranges (SymmLoco's scheme); each robot gives its values
    (`Robot.dr`). Per env "at creation" (kept across resets) unless noted."""

    friction: tuple[float, float]
    """robot friction μ ~ U(range); the floor gets PhysX's average (μ + floor_friction)/2"""
    restitution: tuple[float, float]
    """restitution ~ U(range): observed by the critic only (MuJoCo has no counterpart)"""
    base_mass: tuple[float, float]
    """trunk mass offset, kg"""
    com_xz: tuple[float, float]
    """trunk COM offset in x and in z, m (y = 0: the mirror keeps it)"""
    hip_mass: tuple[float, float]
    """hip mass offset, kg, shared by the legs (inertia scaled with the mass)"""
    thigh_mass: tuple[float, float]
    """thigh mass offset, kg, shared by the legs"""
    calf_mass: tuple[float, float]
    """calf mass offset, kg, shared by the legs"""
    foot_mass: tuple[float, float]
    """foot mass offset, kg, shared by the legs"""
    joint_damping: tuple[float, float]
    """per-joint damping, N m s/rad"""
    joint_friction: tuple[float, float]
    """per-joint friction (MuJoCo frictionloss), N m"""
    kp_factor: tuple[float, float]
    """per-joint Kp factor, resampled at every reset"""
    kd_factor: tuple[float, float]
    """per-joint Kd factor, resampled at every reset"""
    floor_friction: float
    """the floor's own friction coefficient (PhysX-averaged with the robot's)"""
    motor_strength: tuple[float, float] | None = None
    """motor strength s ~ U(range), one per env, drawn with the gain factors: scales the
    torque (Kp and Kd); None: not drawn (1)"""
    motor_offset: tuple[float, float] | None = None
    """per-joint motor offset ~ U(range), rad, drawn with the gain factors: added to the
    PD target; None: not drawn (0)"""


@dataclasses.dataclass(frozen=True)
class ActionDelay:
    """The reference's action delay, in physics substeps (`symmrl.envs.legged.delay_push`).

    Each substep the action enters a ``depth``-deep buffer; a leg's joints read it
    ``lag_swing`` substeps back while its foot is above the terrain by more than the
    foot radius, else ``lag_stance``; the lag grows by at most 1 per substep.
    """

    depth: int
    lag_swing: int
    lag_stance: int
    fill: str = "targets"
    """the buffer at reset: ``"targets"``, the action whose targets are the reset q (the
    CyberDog2 reference); ``"zero"``, zeros (the Go1 reference)"""

    def __post_init__(self):
        if self.fill not in ("targets", "zero"):
            raise ValueError(f"ActionDelay.fill must be 'targets' or 'zero', got {self.fill!r}")


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Robot:
    """A legged robot's constants (compared by identity: each robot module builds one).

    Per-joint tuples are in qpos order; per-leg tuples in `legs` order.
    """

    name: str
    """directory under assets/mjcf, holding scene_<scene>.xml files"""
    scenes: tuple[str, ...]
    """the scene names"""
    legs: tuple[str, ...]
    """leg names, the order of every per-leg array"""
    joint_names: tuple[str, ...]
    """actuated joints in qpos order (legs × hip, thigh, calf)"""
    actuator_names: tuple[str, ...]
    """the position servos, in joint order (the model's only actuators)"""
    trunk_body: str
    foot_bodies: tuple[str, ...]
    """one per leg"""
    link_bodies: tuple[tuple[str, ...], ...]
    """[link kind][leg] bodies whose masses DR shifts: hip, thigh, calf, foot"""
    contact_bodies: tuple[str, ...]
    """bodies whose contact forces the env reads (trunk first)"""
    support_bodies: tuple[str, ...]
    """bodies whose floor contacts the solver keeps with solver_contacts='support'"""
    body_aliases: Mapping[str, str] = dataclasses.field(default_factory=dict)
    """reference names of bodies (e.g. 'base' for the trunk)"""
    floor_geom: str = "floor"
    default_pose: tuple[float, ...]
    """q0: joint angles at action 0, rad"""
    poses: Mapping[str, tuple[float, ...]]
    """named joint poses (e.g. the initial 'sit' pose), rad"""
    action_scale: float
    action_scale_factors: tuple[float, ...] | None = None
    """per-joint factors on action_scale (Go1: 0.5 on the hips); None: all 1"""
    kp: float
    kd: float
    torque_limit: float
    """N m"""
    joint_lower: tuple[float, ...]
    joint_upper: tuple[float, ...]
    foot_radius: float
    sim_dt: float
    """physics step, s (the MJCF's <option timestep>)"""
    n_substeps: int
    """physics steps per policy step"""
    delay: ActionDelay
    joint_rep: SignedPerm
    """the mirror on joint quantities (q, q̇, actions)"""
    leg_rep: SignedPerm
    """the mirror on per-leg values (feet)"""
    root_qpos_rep: SignedPerm
    """the mirror on the free joint's qpos (position, wxyz quaternion)"""
    root_qvel_rep: SignedPerm
    """the mirror on the free joint's qvel (linear, angular velocity)"""
    dr: DRConfig
    """the robot's domain-randomization ranges"""
    physics: Mapping[str, Mapping[str, Any]]
    """physics profiles: name -> solver settings (see symmrl.envs.legged.LeggedConfig)"""
    actuator: Actuator = PDServo()
    """how joint targets become ctrl (symmrl.envs.robots.actuator): the PD servos, or a
    learned actuator model"""

    def __post_init__(self):
        nj, nl = len(self.joint_names), len(self.legs)
        for name in ("actuator_names", "default_pose", "joint_lower", "joint_upper"):
            if len(getattr(self, name)) != nj:
                raise ValueError(f"robot {self.name!r}: {name} has {len(getattr(self, name))} "
                                 f"entries, joint_names {nj}")
        if nj % nl or self.joint_rep.size != nj or self.leg_rep.size != nl:
            raise ValueError(f"robot {self.name!r}: {nj} joints, {nl} legs, joint_rep of "
                             f"size {self.joint_rep.size}, leg_rep of size {self.leg_rep.size}")
        per_leg = nj // nl
        expect = [self.leg_rep.perm[j // per_leg] * per_leg + j % per_leg for j in range(nj)]
        if list(self.joint_rep.perm) != expect:
            raise ValueError(f"robot {self.name!r}: joint_rep {self.joint_rep} does not swap "
                             f"the joints of the legs leg_rep swaps ({self.leg_rep})")
        if self.action_scale_factors is not None and len(self.action_scale_factors) != nj:
            raise ValueError(f"robot {self.name!r}: action_scale_factors has "
                             f"{len(self.action_scale_factors)} entries, joint_names {nj}")
        for pose, q in self.poses.items():
            if len(q) != nj:
                raise ValueError(f"robot {self.name!r}: pose {pose!r} has {len(q)} angles")

    # ------------------------------------------------------------------ sizes, reps
    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def ctrl_dt(self) -> float:
        """The policy period, s."""
        return self.sim_dt * self.n_substeps

    @property
    def joint_perm_rep(self) -> SignedPerm:
        """The mirror on per-joint values without a sign (frictions, gain factors, lags)."""
        return SignedPerm(self.joint_rep.perm)

    def pose(self, name: str) -> tuple[float, ...]:
        if name not in self.poses:
            raise KeyError(f"robot {self.name!r} has no pose {name!r}; poses: "
                           f"{', '.join(self.poses)}")
        return self.poses[name]

    # ------------------------------------------------------------------ control law
    @property
    def action_scales(self) -> float | np.ndarray:
        """``action_scale`` (a float), or ``[J]`` with `action_scale_factors` applied."""
        if self.action_scale_factors is None:
            return self.action_scale
        return self.action_scale * np.asarray(self.action_scale_factors)

    def joint_targets(self, action: jnp.ndarray) -> jnp.ndarray:
        """PD targets of a policy action: ``q0 + action_scales·a``. Shapes ``[..., J]``."""
        return jnp.asarray(self.default_pose) + self.action_scales * action

    def action_for_targets(self, q: jnp.ndarray) -> jnp.ndarray:
        """The action whose PD targets are ``q``: the inverse of `joint_targets`."""
        return (q - jnp.asarray(self.default_pose)) / self.action_scales

    def pd_torque(self, target, q, qd, kp_factor=1.0, kd_factor=1.0) -> jnp.ndarray:
        """The reference joint torque ``clip(Kp kp_f (target − q) − Kd kd_f q̇, ±limit)``.

        Args:
          target: ``[..., J]`` joint targets (see `joint_targets`).
          q, qd: ``[..., J]`` joint angles and velocities.
          kp_factor, kd_factor: per-joint gain factors (``[J]`` or scalar).

        Returns:
          ``[..., J]`` torques; ``data.actuator_force`` when ``data.ctrl = target`` and
          the model's gains are set with `set_pd_gains(model, kp_factor, kd_factor)`.
        """
        tau = self.kp * kp_factor * (target - q) - self.kd * kd_factor * qd
        return jnp.clip(tau, -self.torque_limit, self.torque_limit)

    def set_pd_gains(self, model, kp_factor=1.0, kd_factor=1.0):
        """``model`` (an ``mjx.Model``) with servo gains ``Kp kp_f`` and ``Kd kd_f``.

        Pure and jit/vmap-friendly (it replaces two arrays). Assumes the servos are the
        model's only actuators, in `actuator_names` order (checked by `load_model`).
        """
        n = self.num_joints
        kp = self.kp * jnp.broadcast_to(jnp.asarray(kp_factor, float), (n,))
        kd = self.kd * jnp.broadcast_to(jnp.asarray(kd_factor, float), (n,))
        gain = jnp.asarray(model.actuator_gainprm).at[:, 0].set(kp)
        bias = jnp.asarray(model.actuator_biasprm).at[:, 1].set(-kp).at[:, 2].set(-kd)
        return model.replace(actuator_gainprm=gain, actuator_biasprm=bias)

    # ------------------------------------------------------------------ model
    def scene_path(self, scene: str) -> str:
        """Absolute path of ``scene_<scene>.xml``; raises ValueError on an unknown name."""
        if scene not in self.scenes:
            raise ValueError(f"unknown {self.name} scene {scene!r}; choose one of: "
                             f"{', '.join(self.scenes)}")
        return str(asset_path(self.name, f"scene_{scene}.xml"))

    def load_model(self, scene: str) -> mujoco.MjModel:
        """Compiles scene ``scene`` (a fresh ``MjModel``, yours to modify).

        Raises:
          ValueError: if the model's actuators, mirror symmetry or mirror
            representations disagree with this robot's (checked once per scene).
        """
        path = self.scene_path(scene)
        model = mujoco.MjModel.from_xml_path(path)
        problems = _model_problems(self, path)
        if problems:
            raise ValueError(f"robot {self.name!r}, scene {scene!r}: the model disagrees "
                             "with the robot's declaration:\n" + "\n".join(problems))
        return model

    def joint_qpos_adr(self, model: mujoco.MjModel) -> np.ndarray:
        """``[J]`` qpos addresses of the actuated joints, looked up by name."""
        return np.array([model.jnt_qposadr[model.joint(n).id] for n in self.joint_names])

    def joint_dof_adr(self, model: mujoco.MjModel) -> np.ndarray:
        """``[J]`` qvel addresses of the actuated joints, looked up by name."""
        return np.array([model.jnt_dofadr[model.joint(n).id] for n in self.joint_names])


@functools.cache
def _model_problems(robot: Robot, path: str) -> tuple[str, ...]:
    """What the compiled model at ``path`` says against ``robot`` (empty: agrees)."""
    from symmrl.envs.mirror_check import check_mirror, free_joint_reps

    m = mujoco.MjModel.from_xml_path(path)
    out = []
    actuated = tuple(m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu))
    if tuple(m.actuator(i).name for i in range(m.nu)) != robot.actuator_names:
        out.append(f"actuators {[m.actuator(i).name for i in range(m.nu)]}, declared "
                   f"{list(robot.actuator_names)}")
    if actuated != robot.joint_names:
        out.append(f"actuated joints {list(actuated)}, declared {list(robot.joint_names)}")
    if m.opt.timestep != robot.sim_dt:
        out.append(f"timestep {m.opt.timestep}, declared sim_dt {robot.sim_dt}")
    report = check_mirror(m)
    if not report.ok:
        out.append(str(report))
    if report.joint_rep != robot.joint_rep:
        out.append(f"check_mirror derives the joint rep {report.joint_rep}, declared "
                   f"{robot.joint_rep}")
    feet = {f: report.body_pairs.get(f) for f in robot.foot_bodies}
    want = {f: robot.foot_bodies[robot.leg_rep.perm[i]] for i, f in enumerate(robot.foot_bodies)}
    if feet != want:
        out.append(f"mirror partners of the feet {feet}, leg_rep says {want}")
    reps = free_joint_reps(m)
    if reps is None:
        out.append("the root is not a free joint at qpos[0:7], qvel[0:6]")
    elif reps != (robot.root_qpos_rep, robot.root_qvel_rep):
        out.append(f"free-joint reps {reps}, declared {robot.root_qpos_rep}, "
                   f"{robot.root_qvel_rep}")
    return tuple(out)
