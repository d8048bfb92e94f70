"""The door task: CyberDog2 rises onto its rear legs, pushes a heavy door open with its
front legs and walks through (SymmLoco's ``cyber2_push_door``). Registered as ``"door"``.

This module holds the task only: the reset of the door and the robot, rewards,
terminations, the reward curriculum and its info entries. Its config (reward scales
included) is `symmrl.envs.door_config`, its observation terms `symmrl.envs.door_obs`,
the door's numbers, placement and mirror `symmrl.envs.door_scene`, its eval protocol
`symmrl.envs.door_eval`; the robot is the value `CYBERDOG2` in the scene ``door``;
physics, robot DR, the delayed PD, contacts, `carry_over` of the physics and the generic
mirror are `symmrl.envs.legged.LeggedEnv`'s.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from symmrl.envs import door_obs as dob
from symmrl.envs import door_scene as ds
from symmrl.envs import legged as lg
from symmrl.envs import rewards as rw
from symmrl.envs.base import State
from symmrl.envs.door_config import DoorConfig, DoorRewards
from symmrl.envs.door_eval import PROTOCOL
from symmrl.envs.door_obs import ALLOWED_INITIAL, CONTACT_BODIES, EXTRAS_SPEC, FRAME_SPEC
from symmrl.envs.info_spec import InfoSpec, InfoTerm, PhaseShift, RowsCols
from symmrl.envs.legged.control import push as push_root
from symmrl.envs.registry import TaskSpec
from symmrl.envs.robots.cyberdog2 import CYBERDOG2
from symmrl.symmetry import MDPSymmetry, polar_vector, swap_pair

__all__ = ["EXTRAS_SPEC", "FRAME_SPEC", "TASK", "Door", "DoorConfig", "DoorRewards",
           "make_env", "success"]

TASK_INFO = InfoSpec((
    InfoTerm("key", None, "the step's PRNG key"),
    InfoTerm("t", None, "policy steps in this episode"),
    InfoTerm("phase", PhaseShift(0.5), "gait phase φ in [0, 1)"),
    InfoTerm("shared", None, "curricula replicated over the batch: step, cl"),
    InfoTerm("side", swap_pair(), "[2] door side one-hot: [1, 0] right, [0, 1] left"),
    InfoTerm("door", ds.door_info_spec(), "per-env door DR (kept across resets)"),
    InfoTerm("door_corner", polar_vector(), "[3] noisy initial door corner, frozen"),
    InfoTerm("door_normal", polar_vector(), "[3] noisy initial door normal, frozen"),
    InfoTerm("last_action", CYBERDOG2.joint_rep, "[12] previous action"),
    InfoTerm("last_qvel", CYBERDOG2.joint_rep, "[12] previous joint velocities"),
    InfoTerm("feet_init", RowsCols(CYBERDOG2.leg_rep, polar_vector()),
             "[4, 3] foot positions at t = 1"),
    InfoTerm("contacts", EXTRAS_SPEC.term("contacts").rep, "[9] contact flags"),
    InfoTerm("end", None, "[3] success, hinge angle, base x at the last step (0 at reset): "
                          "the eval metrics are their increments"),
))
"""The task's info entries; `Door.info_spec` adds the machinery's (`legged_info`)."""
EVAL_KEYS = ("eval/success", "eval/door_angle", "eval/base_x")
"""Per-step increments of the success flag, the hinge angle and the base x: an
episode's sum of each is its value at the episode's last step."""
_TERM_KEYS = ("term/contact", "term/joint_limit", "term/stand_air", "term/abrupt",
              "term/hand_down")
"""Per-step flags of each termination cause (several may hold at once)."""
_N_TASK_U = 1 + 2 + 1 + 4 + 1 + 3
"""Reset uniforms of the task: phase, dx and dy, hinge angle, corner/normal noise, side,
roll/pitch/yaw (the obs noise comes after them)."""


def success(t: jax.Array, x: jax.Array, angle: jax.Array) -> jax.Array:
    """The reference's success rule (``collect_test_stats``), applied at an episode's
    end: t > 150 steps and ((x − x0 > 2 m and hinge angle > π/3) or angle > π/2 − 0.1);
    x is the base x relative to the env origin (the start)."""
    return (t > 150) & (((x > 2.0) & (angle > math.pi / 3)) | (angle > math.pi / 2 - 0.1))


def r_feet_clearance_door(rear_z: jax.Array, phase: jax.Array, t: jax.Array) -> jax.Array:
    """Σ over RL, RR of (0.05 relu(±sin 2πφ) + 0.02 − z)² (RL +, RR −), only when t > 30."""
    s = jnp.sin(2.0 * jnp.pi * phase)
    target = 0.05 * jax.nn.relu(jnp.stack([s, -s])) + 0.02
    return jnp.sum((target - rear_z) ** 2) * (t > 30)


def r_only_move_forward(v_world: jax.Array, z: jax.Array, t: jax.Array, vx: float,
                        after: int) -> jax.Array:
    """exp(−|v − (vx, 0, 0)|²/0.05) while the base is above 0.35 m and t > ``after``."""
    err = jnp.sum((v_world - jnp.array([vx, 0.0, 0.0])) ** 2)
    return jnp.exp(-err / 0.05) * (z > 0.35) * (t > after)


def euler_xyz_quat(rpy: jax.Array) -> jax.Array:
    """wxyz quaternion of R = Rz(yaw) Ry(pitch) Rx(roll) (Isaac Gym's quat_from_euler_xyz)."""
    h = 0.5 * rpy
    cr, sr, cp, sp, cy, sy = (jnp.cos(h[0]), jnp.sin(h[0]), jnp.cos(h[1]), jnp.sin(h[1]),
                              jnp.cos(h[2]), jnp.sin(h[2]))
    return jnp.stack([cy * cr * cp + sy * sr * sp, cy * sr * cp - sy * cr * sp,
                      cy * cr * sp + sy * sr * cp, sy * cr * cp - cy * sr * sp])


class Door(lg.LeggedEnv):
    """Push a door open and walk through it (pure, unbatched).

    Attributes (besides `LeggedEnv`'s): door: the door's model ids (`door_scene.DoorIds`).
    """

    obs_spec = FRAME_SPEC
    critic_extras_spec = EXTRAS_SPEC
    persistent_info = ("dr", "shared", "door")
    obs_size = property(lambda self: FRAME_SPEC.size)
    critic_obs_size = property(lambda self: FRAME_SPEC.size + EXTRAS_SPEC.size)
    episode_length = property(lambda self: self.config.episode_length)
    history_length = property(lambda self: self.config.history_length)

    def __init__(self, config: DoorConfig = DoorConfig(), *, randomize: bool = True):
        super().__init__(CYBERDOG2, "door", config, randomize=randomize)
        self.info_spec = self.legged_info + TASK_INFO
        self.door = ds.door_ids(self.mj_model)
        self._contact_idx = self.tracked_index(CONTACT_BODIES)
        self._term_idx = self.tracked_index(dob.TERMINATE_BODIES)
        self._allowed_idx = self.tracked_index(ALLOWED_INITIAL)
        self._rear_calf_idx = self.tracked_index(("RL_calf", "RR_calf"))
        self._rear_foot_idx = self.tracked_index(("RL_foot", "RR_foot"))
        self._lower = np.asarray(CYBERDOG2.joint_lower)
        self._upper = np.asarray(CYBERDOG2.joint_upper)
        self._soft = rw.soft_limits(self._lower, self._upper, 0.95)
        self._noise = randomize
        self._push = self._push and not config.test_mode
        self._curriculum = config.curriculum and not config.test_mode

    @property
    def symmetry(self) -> MDPSymmetry:
        frame = FRAME_SPEC.rep
        return MDPSymmetry(frame, frame.concat(EXTRAS_SPEC.rep), CYBERDOG2.joint_rep)

    def model(self, info: dict):
        """The robot's DR (`LeggedEnv.model`) and the door's: panel mass, hinge damping
        and friction, robot-panel friction."""
        m = super().model(info)
        if not self.randomize:
            return m
        return ds.apply_door_dr(m, self.door, info["door"], info["dr"]["friction"])

    # ------------------------------------------------------------------ observation
    def observe(self, data, info) -> tuple[jax.Array, jax.Array]:
        """Noise-free (frame [43], extras [35]) from qpos/qvel and info (no forward)."""
        return dob.observe(self, data, info)

    def _noisy(self, u, frame):
        """Adds the obs noise U(±scale) from ``u[43]`` ~ U(0, 1) (none when off)."""
        if not self._noise:
            return frame
        return frame + (2.0 * u - 1.0) * jnp.asarray(dob.NOISE_SCALE, frame.dtype)

    # ------------------------------------------------------------------ reset
    def _side(self, u: jax.Array) -> jax.Array:
        """1.0 for a left door, 0.0 for a right one ('both': u < 0.5 is left)."""
        if self.config.side == "both":
            return (u < 0.5).astype(u.dtype)
        return jnp.full_like(u, 1.0 if self.config.side == "left" else 0.0)

    def reset(self, key: jax.Array) -> State:
        """A fresh episode: the sit pose at the origin facing +x (roll, pitch, yaw
        U(±rot_range) with randomize_rot), the door placed and opened to θ0 ~ U(range)
        at rest, a random phase. One uniform draw; no `mjx.forward`."""
        k_info, k_dr, k_door, k_u = jax.random.split(key, 4)
        cfg, d = self.config, self.door
        u = jax.random.uniform(k_u, (self.reset_uniforms + _N_TASK_U + FRAME_SPEC.size,))
        data, legged, rest = self.reset_state(k_dr, u, CYBERDOG2.pose("sit"), cfg.base_z)
        u_phase, u_dx, u_dy, u_angle, u_cn, u_side, u_rot, u_noise = jnp.split(
            rest, np.cumsum([1, 1, 1, 1, 4, 1, 3]))
        if cfg.test_mode:  # the reference's test.py: no COM displacement
            legged["dr"] = {**legged["dr"], "com": jnp.zeros_like(legged["dr"]["com"])}
        left = self._side(u_side[0])
        span = lambda rng, x: rng[0] + (rng[1] - rng[0]) * x
        dx, dy = span(cfg.door_dx, u_dx[0]), span(cfg.door_dy, u_dy[0])
        theta0 = span(cfg.door_init_angle, u_angle[0])
        pos, quat = ds.placement(left, dx, dy)
        corner, normal = ds.corner_normal(pos[:2], left, theta0, u_cn)
        qpos = data.qpos.at[d.hinge_qadr].set(theta0)
        if cfg.randomize_rot:
            qpos = qpos.at[3:7].set(euler_xyz_quat(cfg.rot_range * (2.0 * u_rot - 1.0)))
        data = data.replace(qpos=qpos, qvel=data.qvel.at[d.hinge_dadr].set(0.0),
                            mocap_pos=pos[None].astype(data.mocap_pos.dtype),
                            mocap_quat=quat[None].astype(data.mocap_quat.dtype))
        shared = {"step": jnp.zeros((), jnp.int32),
                  "cl": jnp.asarray(cfg.cl_init if self._curriculum else 1.0, float)}
        info = self.info_spec.build({
            **legged, "key": k_info, "t": jnp.zeros((), jnp.int32), "phase": u_phase[0],
            "shared": shared, "side": jnp.stack([1.0 - left, left]),
            "door": ds.sample_door_dr(k_door, cfg, self.randomize),
            "door_corner": corner, "door_normal": normal,
            "last_action": jnp.zeros(12), "last_qvel": data.qvel[self.ids.dadr],
            "feet_init": jnp.zeros((4, 3)), "contacts": jnp.zeros(len(CONTACT_BODIES)),
            "end": jnp.zeros(3),
        })
        frame, extras = self.observe(data, info)
        frame = self._noisy(u_noise, frame)
        metrics = {f"reward/{f.name}": jnp.zeros(())
                   for f in dataclasses.fields(cfg.reward_scales)}
        metrics.update({k: jnp.zeros(()) for k in (*EVAL_KEYS, *_TERM_KEYS)})
        return State(data=data, obs=frame, critic_obs=jnp.concatenate([frame, extras]),
                     reward=jnp.zeros(()), terminated=jnp.zeros(()), truncated=jnp.zeros(()),
                     info=info, metrics=metrics)

    def carry_over(self, old: State, new: State) -> State:
        """Also recomputes the critic extras from the carried robot and door DR (the
        frame holds no DR parameter)."""
        new = super().carry_over(old, new)
        _, extras = self.observe(new.data, new.info)
        obs = new.obs  # a wrapped state's history: extras follow all the frames
        return new.replace(critic_obs=jnp.concatenate([obs, extras]))

    # ------------------------------------------------------------------ step
    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        sim = self.simulate(state, action)
        key, k_u = jax.random.split(info["key"])
        u_push, u_noise = jnp.split(jax.random.uniform(k_u, (3 + FRAME_SPEC.size,)), [3])
        t = info["t"] + 1
        shared = {**info["shared"], "step": info["shared"]["step"] + 1}
        k = self.kinematics(sim)
        nxt = {
            **info, **sim.info, "key": key, "t": t, "shared": shared,
            "phase": jnp.mod(info["phase"] + 2.5 * self.dt, 1.0),
            "last_action": sim.action, "last_qvel": k.qd,
            "feet_init": jnp.where(t == 1, k.feet, info["feet_init"]),
            "contacts": (k.fnorm[self._contact_idx] > 0.1).astype(k.fnorm.dtype),
        }
        causes = self._terminations(t, sim, k)
        terminated = jnp.any(jnp.stack(list(causes.values())))
        terms = self._reward_terms(info, nxt, sim, k)
        reward = jnp.maximum(sum(terms.values()), 0.0)
        metrics = {f"reward/{name}": v for name, v in terms.items()}
        angle, x = sim.data.qpos[self.door.hinge_qadr], sim.data.qpos[0]
        end = jnp.stack([success(t, x, angle).astype(angle.dtype), angle, x])
        metrics.update({name: end[i] - info["end"][i] for i, name in enumerate(EVAL_KEYS)})
        metrics.update({f"term/{n}": v.astype(reward.dtype) for n, v in causes.items()})
        nxt = {**nxt, "end": end}
        frame, extras = self.observe(sim.data, nxt)
        frame = self._noisy(u_noise, frame)
        data = self.push(sim.data, u_push, shared["step"])
        return state.replace(
            data=data, obs=frame, critic_obs=jnp.concatenate([frame, extras]), reward=reward,
            terminated=terminated.astype(reward.dtype), truncated=jnp.zeros(()),
            info=nxt, metrics=metrics)

    def push(self, data, u: jax.Array, step: jax.Array):
        """The door task's push, every env when ``step % push_interval == 0``: root
        v_xy += U(±push_vel), then v_x −= U(0, push_vel), from ``u[3]`` ~ U(0, 1)."""
        if not self._push:
            return data
        kick = step % self.config.push_interval == 0
        v = self.config.push_vel
        qvel = push_root(u[:2], data.qvel, v).at[0].add(-v * u[2])
        return data.replace(qvel=jnp.where(kick, qvel, data.qvel))

    def _terminations(self, t, sim: lg.Simulated, k: lg.Kinematics) -> dict[str, jax.Array]:
        """Each termination cause's flag (the reference's ``check_termination``)."""
        touch = jnp.any(k.fnorm[self._term_idx] > 1.0)
        allowed = (t <= 30) & jnp.any(k.fnorm[self._allowed_idx] > 1.0)
        margin = 5.0 * math.pi / 180.0
        near_limit = jnp.any((k.q < self._lower + margin) | (k.q > self._upper - margin))
        early = (t > 3) & (t <= 30)
        return {"contact": touch & ~allowed, "joint_limit": near_limit & (t > 3),
                "stand_air": early & jnp.any(k.feet[2:, 2] > 0.06),
                "abrupt": early & jnp.any(jnp.abs(k.q - sim.q_pre) > 0.3),
                "hand_down": (t > self.config.before_move_forward_steps)
                & jnp.any(k.feet[:2, 2] < self.config.hand_down_height)}

    def _reward_terms(self, prev, nxt, sim: lg.Simulated,
                      k: lg.Kinematics) -> dict[str, jax.Array]:
        """Every reward term × its curriculum scale × dt, from the previous info and the
        step's new info entries."""
        cfg = self.config
        t, z = nxt["t"], sim.data.qpos[2]
        c = lg.upright_cos(k.quat, cfg.upright_vec)
        body_x = lg.quat_rotate(k.quat, jnp.array([1.0, 0.0, 0.0]))
        raw = {
            "feet_slip": rw.r_feet_slip(k.foot_v[:, :2], k.foot_w[:, 2], k.feet[:, 2]),
            "feet_clearance_cmd_linear": r_feet_clearance_door(k.feet[2:, 2], nxt["phase"], t),
            "collision": rw.r_collision(nxt["contacts"], t),
            "torque_limits": rw.r_torque_limits(sim.tau),
            "rear_air": rw.r_rear_air(k.force[self._rear_foot_idx, 2],
                                      k.force[self._rear_calf_idx, 2]),
            "action_rate": rw.r_action_rate(sim.action, prev["last_action"]),
            "action_q_diff": rw.r_action_q_diff(CYBERDOG2.joint_targets(sim.action),
                                                sim.q_pre, t),
            "dof_vel": rw.r_dof_vel(k.qd),
            "dof_acc": rw.r_dof_acc(k.qd, prev["last_qvel"], self.dt),
            "dof_pos_limits": rw.r_dof_pos_limits(k.q, *self._soft),
            "upright": rw.r_upright(c),
            "lift_up_linear": rw.r_lift_up_linear(z),
            "foot_shift": rw.r_foot_shift(k.feet, nxt["feet_init"], t),
            "only_move_forward": r_only_move_forward(sim.data.qvel[0:3], z, t, cfg.desired_vel_x,
                                                     cfg.before_move_forward_steps),
            "face_forward": 1.0 - jnp.cos(k.heading),
            "not_too_upright": (jnp.arccos(jnp.clip(body_x[2], -1.0, 1.0))
                                < cfg.too_upright_threshold).astype(z.dtype),
        }
        scales = rw.curriculum_scales(dataclasses.asdict(cfg.reward_scales),
                                      nxt["shared"]["cl"])
        return {name: v * scales[name] * self.dt for name, v in raw.items()}

    # ------------------------------------------------------------------ curricula
    def update_shared(self, state: State) -> State:
        """The reward curriculum from batch statistics (leaves ``[B, ...]``)."""
        if not self._curriculum:
            return state
        sh = state.info["shared"]
        done = ((state.terminated > 0) | (state.truncated > 0)).astype(jnp.float32)
        cl = rw.update_reward_curriculum(sh["cl"][0], sh["step"][0], done,
                                         state.info["episode_return"],
                                         cl_step=self.config.cl_step)
        new_sh = {**sh, "cl": jnp.broadcast_to(cl, done.shape)}
        return state.replace(info={**state.info, "shared": new_sh})

    def trace(self, qpos) -> dict[str, jax.Array]:
        """Series to plot from ``qpos [..., nq]`` (`symmrl.view --plot`)."""
        return {"hinge angle, rad": qpos[..., self.door.hinge_qadr],
                "base x, m": qpos[..., 0]}

    # ------------------------------------------------------------------ mirror
    def mirror_state(self, state: State) -> State:
        """`LeggedEnv.mirror_state` plus the door's pose (`door_scene.mirror_pose`): the
        mirror image of a right-door state is a left-door state (the hinge angle, qpos
        and qvel, is invariant)."""
        s = super().mirror_state(state)
        pos, quat = ds.mirror_pose(s.data.mocap_pos, s.data.mocap_quat)
        return s.replace(data=s.data.replace(mocap_pos=pos, mocap_quat=quat))


def make_env(config: DoorConfig, *, randomize: bool = True) -> Door:
    """Registry factory: ``symmrl.envs.make("door", ...)``."""
    return Door(config, randomize=randomize)


TASK = TaskSpec(make_env, DoorConfig, PROTOCOL)
"""The registry's entry (`symmrl.envs.registry`): factory, config, eval protocol."""
