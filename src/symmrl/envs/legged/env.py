"""`LeggedEnv`: a robot in an MJX scene, with the machinery every legged task shares.

Built from a `Robot` value, a scene name and a `LeggedConfig`, it owns: the model
(the robot's physics profile and solver fields, nominal DR, geometric contacts), the
reset of the physics state, DR (`model`), the delayed PD loop (`simulate`), contact
forces (`contacts`), feet kinematics (`feet`), pushes (`push`), the obs noise and the
`State` a reset or a step returns (`first_state`, `next_state`), `carry_over` of the
physics state across auto-resets, and a generic `mirror_state` driven by the robot's
representations and the task's `InfoSpec`. A task subclasses it and adds commands,
observations, rewards, terminations and curricula (`symmrl.envs.stand_turn`).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from symmrl.envs.base import Env, State
from symmrl.envs.info_spec import InfoSpec, InfoTerm
from symmrl.envs.legged.config import LeggedConfig
from symmrl.envs.legged.contacts import (
    GEOMETRIC_FORCE,
    contact_forces,
    floor_distance,
    geometric_contacts,
    plane_distance,
    terrain_planes,
)
from symmrl.envs.legged.control import delay_info_spec, init_delay, physics_step, push
from symmrl.envs.legged.dr import (
    apply_dr,
    dr_info_spec,
    motor_from_uniform,
    motor_info_spec,
    motor_uniforms,
    sample_dr,
)
from symmrl.envs.legged.geometry import heading
from symmrl.envs.legged.ids import robot_ids, tracked_index
from symmrl.envs.robots.base import Robot
from symmrl.symmetry import MDPSymmetry

ACTION_CLIP = 100.0
"""Actions are clipped to ±this (the reference's ``clip_actions``: effectively none)."""
RESET_NOISE = 0.1
"""At reset: joints U(pose ± this) rad, every velocity U(± this) (the reference's)."""
DATA_INPUTS = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plugin_state",
               "ctrl", "qfrc_applied", "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat",
               "userdata")
"""``mjx.Data`` fields that ``mjx.step`` reads (state, controls, inputs); the rest it
recomputes from these before use."""


class Simulated(NamedTuple):
    """One policy step of physics (`LeggedEnv.simulate`)."""

    action: jax.Array
    """``[J]`` the clipped action"""
    q_pre: jax.Array
    """``[J]`` joint angles before the step"""
    model: mjx.Model
    """this env's (randomized) model"""
    data: mjx.Data
    info: dict
    """the machinery's new info entries: delay, feet_z"""
    tau: jax.Array
    """``[J]`` the last substep's torques"""
    pos_power: jax.Array
    """Σ_substeps Σ_joints relu(τ·q̇)"""
    applied: jax.Array | None = None
    """``[J]`` the delayed action the last substep applied"""


class Kinematics(NamedTuple):
    """What rewards and terminations read from a step's physics (`LeggedEnv.kinematics`)."""

    quat: jax.Array
    """[4] base orientation, wxyz"""
    q: jax.Array
    """[J] joint angles"""
    qd: jax.Array
    """[J] joint velocities"""
    heading: jax.Array
    force: jax.Array
    """[T, 3] world-frame contact force on each contact body"""
    fnorm: jax.Array
    """[T] its norm (geometric contacts count as GEOMETRIC_FORCE)"""
    feet: jax.Array
    """[L, 3] foot positions (at the start of the last substep)"""
    foot_v: jax.Array
    """[L, 3] foot linear velocities"""
    foot_w: jax.Array
    """[L, 3] foot angular velocities"""


class LeggedEnv(Env):
    """A robot in an MJX scene (pure, unbatched); tasks subclass it.

    A task declares its actor frame and critic extras (the class attributes
    ``obs_spec``, ``critic_extras_spec``, `obs_noise`), an ``observe(data, info) ->
    (frame, extras)`` and a config with ``episode_length``, ``history_length`` and a
    ``reward_scales`` dataclass; the sizes, the symmetry and the obs noise follow.

    Attributes:
      robot, config, randomize: as built.
      ids: the model's ids (`symmrl.envs.legged.ids.RobotIds`).
      mj_model, mjx_model: the model with the physics settings applied.
      dt: the policy period, s.
      legged_info: the `InfoSpec` of the machinery's info entries (dr, motor, delay,
        feet_z, and actuator for an actuator with state); a task's ``info_spec`` adds its
        own to it.
    """

    info_spec: InfoSpec
    """Every info entry of the task's reset dict, with its mirror (set by the task)."""
    action_limit: float = ACTION_CLIP
    """`simulate` clips actions to ±`action_limit` (the reference's ``clip_actions``; a
    task may lower it)."""
    flat_terrain: bool = True
    """The ground is the floor plane z = 0: `terrain_height` is 0 and the delay's swing
    test skips the query. A task on a terrain sets False and overrides `terrain_height`."""
    obs_noise: np.ndarray | None = None
    """``[frame]`` the half-widths of the uniform noise on each actor frame entry (the
    task's ``NOISE_SCALE``); `noisy` adds it while ``_noise`` is on (DR on; a task may
    turn it off, e.g. in its test mode)."""

    def __init__(self, robot: Robot, scene: str, config: LeggedConfig, *,
                 randomize: bool = True):
        self.robot, self.config, self.randomize = robot, config, randomize
        mj = robot.load_model(scene)
        ids = self.ids = robot_ids(mj, robot)
        nominal = jax.tree.map(np.asarray, sample_dr(jax.random.PRNGKey(0), config.dr,
                                                     robot.num_joints, False))
        # MJX decides statically which dofs get frictionloss rows: make them all nonzero.
        mj.dof_frictionloss[ids.dadr] = nominal["frictionloss"]
        mj.dof_damping[ids.dadr] = nominal["damping"]
        self._geo_geoms = self._geo_rows = None
        self._terrain_planes = terrain_planes(mj, ids)
        phys = config.solver_settings(robot.physics)
        if phys["solver_contacts"] == "support":
            self._geo_geoms, self._geo_rows = geometric_contacts(mj, ids, robot.support_bodies)
            mj.geom_conaffinity[self._geo_geoms] = 0
        if phys["armature"] is not None:
            mj.dof_armature[ids.dadr] = phys["armature"]
        if phys["solver_iterations"] is not None:
            mj.opt.iterations = phys["solver_iterations"]
        if phys["ls_iterations"] is not None:
            mj.opt.ls_iterations = phys["ls_iterations"]
        if phys["solver"] is not None:
            mj.opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{phys['solver'].upper()}")
        self.mj_model = mj
        self.mjx_model = mjx.put_model(mj)
        self._nominal_model = apply_dr(self.mjx_model, ids, nominal, config.dr.floor_friction,
                                       self._terrain_planes)
        self._data0 = mjx.make_data(self.mjx_model)
        self.dt = robot.ctrl_dt
        self._push = randomize and config.push
        self._noise = randomize
        self._zero_com = False  # a task's test mode as the reference's test.py (`reset_state`)
        # other free bodies of the scene (a ball): the mirror acts on them as on the root
        free = [j for j in range(mj.njnt) if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
                and mj.jnt_bodyid[j] != ids.trunk]
        self._free_objects = tuple((int(mj.jnt_qposadr[j]), int(mj.jnt_dofadr[j])) for j in free)
        act_spec = robot.actuator.info_spec(robot)
        self._actuator_state = bool(act_spec.terms)
        self.legged_info = InfoSpec((
            InfoTerm("dr", dr_info_spec(robot), "per-env DR parameters (kept across resets)"),
            InfoTerm("motor", motor_info_spec(robot, config.dr),
                     "motor factors: PD gains, strength, offsets (drawn every reset)"),
            InfoTerm("delay", delay_info_spec(robot), "the action delay's state"),
            InfoTerm("feet_z", robot.leg_rep,
                     "[L] foot heights above the terrain before the next substep"),
        ) + ((InfoTerm("actuator", act_spec, "the actuator model's state"),)
             if self._actuator_state else ()))

    action_size = property(lambda self: self.robot.num_joints)
    obs_size = property(lambda self: self.obs_spec.size)
    critic_obs_size = property(lambda self: self.obs_spec.size + self.critic_extras_spec.size)
    episode_length = property(lambda self: self.config.episode_length)
    history_length = property(lambda self: self.config.history_length)

    @property
    def symmetry(self) -> MDPSymmetry:
        """The actor frame's, frame ⊕ extras' and the robot's joint representations."""
        frame = self.obs_spec.rep
        return MDPSymmetry(frame, frame.concat(self.critic_extras_spec.rep),
                           self.robot.joint_rep)

    def model(self, info: dict) -> mjx.Model:
        """This env's model: DR parameters written in (the nominal model when off)."""
        if not self.randomize:
            return self._nominal_model
        return apply_dr(self.mjx_model, self.ids, info["dr"], self.config.dr.floor_friction,
                        self._terrain_planes)

    def tracked_index(self, names) -> np.ndarray:
        """Rows of the `contacts` arrays for body names (or aliases such as ``"base"``)."""
        return tracked_index(self.robot, names)

    # ------------------------------------------------------------------ reset
    @property
    def reset_uniforms(self) -> int:
        """U(0, 1) draws `reset_state` consumes: joints, velocities, motor factors."""
        nj = self.robot.num_joints
        return nj + self.mj_model.nv + motor_uniforms(self.config.dr, nj)

    def reset_state(self, k_dr: jax.Array, u: jax.Array, pose, base_z: float):
        """The physics state and the machinery's info at an episode start.

        Args:
          k_dr: key of the DR parameters (`sample_dr`; midpoints without randomize).
          u: ``[n]`` U(0, 1) draws, ``n >= reset_uniforms``: joints U(pose ± 0.1), all
            velocities U(±0.1), motor factors; the rest is returned for the task.
          pose: ``[J]`` joint angles; base_z: the base height, upright.

        Returns:
          ``(data, info, rest)``: ``data`` the cached `mjx.make_data` template with qpos,
          qvel replaced (no `mjx.forward`: reset stays cheap; other free bodies at the
          model's ``qpos0``), ``info`` the `legged_info` entries, ``rest`` the unused draws.
          With ``_zero_com`` (set by a task's test mode) the trunk COM offset is 0, as the
          reference's ``test.py`` sets ``com_displacement_range``.
        """
        nj, nv = self.robot.num_joints, self.mj_model.nv
        n_motor = motor_uniforms(self.config.dr, nj)
        u_q, u_qd, u_motor, rest = jnp.split(u, np.cumsum([nj, nv, n_motor]))
        q = jnp.asarray(pose) + RESET_NOISE * (2.0 * u_q - 1.0)
        qpos0 = np.array(self.mj_model.qpos0)
        qpos0[0:7] = (0.0, 0.0, base_z, 1.0, 0.0, 0.0, 0.0)
        qpos = jnp.asarray(qpos0).at[self.ids.qadr].set(q)
        qvel = RESET_NOISE * (2.0 * u_qd - 1.0)
        dr = sample_dr(k_dr, self.config.dr, nj, self.randomize)
        if self._zero_com:
            dr["com"] = jnp.zeros_like(dr["com"])
        info = {"dr": dr,
                "motor": motor_from_uniform(u_motor, self.config.dr, self.randomize, nj),
                "delay": init_delay(self.robot, q), "feet_z": jnp.zeros(len(self.robot.legs))}
        if self._actuator_state:
            info["actuator"] = self.robot.actuator.init_state(self.robot)
        return self._data0.replace(qpos=qpos, qvel=qvel), info, rest

    def carry_over(self, old: State, new: State) -> State:
        """Keeps persistent info (`Env.persistent_info`) and the finished state's derived
        physics fields.

        The fresh state takes the reset's *input* fields of ``data`` (`DATA_INPUTS`:
        qpos, qvel, qacc_warmstart, ctrl, time, ...) and keeps the finished state's
        derived fields (xpos, efc_*, contacts, ...). ``mjx.step`` recomputes every
        derived field before reading it, so the dynamics are those of the pure reset;
        but auto-reset's ``where`` over ``data`` then reduces to the input fields (XLA
        folds ``select(p, x, x)``), instead of ~80 arrays per env.
        """
        data = old.data.replace(**{k: getattr(new.data, k) for k in DATA_INPUTS})
        return super().carry_over(old, new.replace(data=data))

    def first_state(self, data: mjx.Data, info: dict, u_noise: jax.Array,
                    metrics: Iterable[str]) -> State:
        """The `State` a reset returns: `observation` of ``data`` and ``info``, zero
        reward and done flags, and zero metrics: ``reward/<term>`` for every field of the
        config's ``reward_scales`` and the task's other ``metrics`` keys."""
        obs, critic_obs = self.observation(data, info, u_noise)
        zeros = {f"reward/{f.name}": jnp.zeros(())
                 for f in dataclasses.fields(self.config.reward_scales)}
        zeros.update({k: jnp.zeros(()) for k in metrics})
        return State(data=data, obs=obs, critic_obs=critic_obs, reward=jnp.zeros(()),
                     terminated=jnp.zeros(()), truncated=jnp.zeros(()), info=info,
                     metrics=zeros)

    # ------------------------------------------------------------------ observation
    def observe(self, data: mjx.Data, info: dict) -> tuple[jax.Array, jax.Array]:
        """The task's noise-free ``(frame, extras)`` from ``data`` and ``info``."""
        raise NotImplementedError(f"{type(self).__name__} does not implement observe")

    def noisy(self, u: jax.Array, frame: jax.Array) -> jax.Array:
        """``frame`` plus the obs noise U(±`obs_noise`) from ``u [frame]`` ~ U(0, 1) (the
        frame itself while the noise is off)."""
        if not self._noise:
            return frame
        return frame + (2.0 * u - 1.0) * jnp.asarray(self.obs_noise, frame.dtype)

    def observation(self, data: mjx.Data, info: dict,
                    u_noise: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(obs, critic_obs)``: the task's ``observe(data, info)`` frame with the obs
        noise (`noisy`), and that frame ⊕ the critic extras."""
        frame, extras = self.observe(data, info)
        frame = self.noisy(u_noise, frame)
        return frame, jnp.concatenate([frame, extras])

    # ------------------------------------------------------------------ step
    def next_state(self, state: State, observed: mjx.Data, info: dict, u_noise: jax.Array,
                   reward: jax.Array, terminated: jax.Array, metrics: dict,
                   data: mjx.Data | None = None) -> State:
        """The `State` a step returns: `observation` of ``observed`` and the new ``info``;
        the physics ``data`` (default ``observed``; e.g. after a `push`, which the
        observation does not see); ``terminated`` in the reward's dtype; never truncated
        (the time limit is `EpisodeLimit`'s)."""
        obs, critic_obs = self.observation(observed, info, u_noise)
        return state.replace(
            data=observed if data is None else data, obs=obs, critic_obs=critic_obs,
            reward=reward, terminated=terminated.astype(reward.dtype),
            truncated=jnp.zeros(()), info=info, metrics=metrics)

    def simulate(self, state: State, action: jax.Array) -> Simulated:
        """The physics of one policy step: the delayed PD loop on this env's model."""
        info = state.info
        a = jnp.clip(action, -self.action_limit, self.action_limit)
        q_pre = state.data.qpos[self.ids.qadr]
        model = self.model(info)
        precision = self.config.matmul_precision
        terrain = None if self.flat_terrain else (lambda xy: self.terrain_height(info, xy))
        with (jax.default_matmul_precision(precision) if precision != "default"
              else contextlib.nullcontext()):  # read when the step is traced
            data, delay, feet_z, aux = physics_step(
                self.robot, model, state.data, a, info["delay"], info["motor"],
                info["feet_z"], self.ids, info.get("actuator"), terrain=terrain)
        new = {"delay": delay, "feet_z": feet_z}
        if self._actuator_state:
            new["actuator"] = aux["actuator"]
        return Simulated(a, q_pre, model, data, new, aux["tau"], aux["pos_power"],
                         aux["applied"])

    def terrain_height(self, info: dict, xy: jax.Array) -> jax.Array:
        """``[...]`` terrain height under the points ``xy [..., 2]`` as the task reads it
        (rewards, terminations, the delay's swing test); the flat floor: 0."""
        return jnp.zeros(xy.shape[:-1], xy.dtype)

    def contacts(self, model: mjx.Model, data: mjx.Data) -> tuple[jax.Array, jax.Array]:
        """``(force [T, 3], |force| [T])`` on each of the robot's contact bodies (last
        substep); a geometric contact with the floor (or a further terrain plane of the
        scene, `terrain_planes`) counts as `GEOMETRIC_FORCE` in the norm."""
        force = contact_forces(model, data, self.ids)
        fnorm = jnp.linalg.norm(force, axis=-1)
        if self._geo_geoms is not None:
            dist = floor_distance(self.mj_model, self._geo_geoms, data.geom_xpos,
                                  data.geom_xmat)
            for g in self._terrain_planes:  # the solid is the union of the half-spaces
                dist = jnp.minimum(dist, plane_distance(
                    self.mj_model, self._geo_geoms, data.geom_xpos, data.geom_xmat,
                    data.geom_xpos[g], data.geom_xmat[g]))
            hit = jnp.where(dist < 0, GEOMETRIC_FORCE, 0.0).astype(fnorm.dtype)
            fnorm = fnorm.at[self._geo_rows].max(hit)
        return force, fnorm

    def feet(self, data: mjx.Data) -> tuple[jax.Array, jax.Array, jax.Array]:
        """``(position, linear velocity, angular velocity)`` of each foot, ``[L, 3]``
        each, world frame (positions at the start of the last substep)."""
        ids = self.ids
        feet = data.xpos[ids.feet]
        cvel = data.cvel[ids.feet]
        off = feet - data.subtree_com[ids.trunk]
        return feet, cvel[:, 3:] - jnp.cross(off, cvel[:, :3]), cvel[:, :3]

    def kinematics(self, sim: Simulated) -> Kinematics:
        """The base, joints, contacts and feet after a `simulate` step."""
        data, ids = sim.data, self.ids
        quat = data.qpos[3:7]
        force, fnorm = self.contacts(sim.model, data)
        feet, foot_v, foot_w = self.feet(data)
        return Kinematics(quat, data.qpos[ids.qadr], data.qvel[ids.dadr], heading(quat),
                          force, fnorm, feet, foot_v, foot_w)

    def push(self, data: mjx.Data, u: jax.Array, step: jax.Array) -> mjx.Data:
        """Every env is pushed when ``step % push_interval == 0`` (pushes on): root
        v_xy += U(±push_vel) from ``u[:2]`` ~ U(0, 1)."""
        if not self._push:
            return data
        kick = step % self.config.push_interval == 0
        qvel = data.qvel
        return data.replace(qvel=jnp.where(kick, push(u, qvel, self.config.push_vel), qvel))

    # ------------------------------------------------------------------ mirror
    def mirror_state(self, state: State) -> State:
        """The mirror image (y → −y) of an unbatched state.

        Physics: qpos, qvel, qacc_warmstart mirrored with the robot's root and joint
        representations (other free bodies, e.g. a ball, with the root's); other ``data`` fields are derived and recomputed by the next
        ``mjx.step`` (nothing in `step` reads them before). Observations: the env's own
        frame and critic reps (a wrapper mirrors its stacked history and final
        observations itself). Info: every entry of ``info_spec``.
        """
        r, ids, d = self.robot, self.ids, state.data

        def mir(x, root, adr, objects):
            x = x.at[:root.size].set(root(x[:root.size])).at[adr].set(r.joint_rep(x[adr]))
            for i in objects:
                x = x.at[i:i + root.size].set(root(x[i:i + root.size]))
            return x

        qpos_objects = [q for q, _ in self._free_objects]
        dof_objects = [v for _, v in self._free_objects]
        data = d.replace(qpos=mir(d.qpos, r.root_qpos_rep, ids.qadr, qpos_objects),
                         qvel=mir(d.qvel, r.root_qvel_rep, ids.dadr, dof_objects),
                         qacc_warmstart=mir(d.qacc_warmstart, r.root_qvel_rep, ids.dadr,
                                            dof_objects))
        sym = self.symmetry
        return state.replace(data=data, obs=sym.obs(state.obs),
                             critic_obs=sym.critic_obs(state.critic_obs),
                             info=self.info_spec.mirror(state.info))
