"""The door task: CyberDog2 rises onto its rear legs, pushes a heavy door open with its
front legs and walks through (SymmLoco's ``cyber2_push_door``). Registered as ``"door"``.

This module holds the task only: the reset of the door and the robot, rewards,
terminations, the reward curriculum and its info entries. Its config (reward scales
included) is `symmrl.envs.door_config`, its observation terms `symmrl.envs.door_obs`,
the door's numbers, placement and mirror `symmrl.envs.door_scene`, its eval protocol
`symmrl.envs.door_eval`; the robot is the value `CYBERDOG2` in the scene ``door``;
physics, robot DR, the delayed PD, contacts, the obs noise, `carry_over` of the physics
and the generic mirror are `symmrl.envs.legged.LeggedEnv`'s; the terminations, reward
terms and info entries the three CyberDog2 tasks share are
`symmrl.envs.legged.rear_stand`'s.
"""

from __future__ import annotations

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
from symmrl.envs.info_spec import InfoSpec, InfoTerm, PhaseShift
from symmrl.envs.legged import rear_stand as rs
from symmrl.envs.legged.control import push as push_root
from symmrl.envs.registry import TaskSpec
from symmrl.envs.robots.cyberdog2 import CYBERDOG2
from symmrl.symmetry import polar_vector, swap_pair

__all__ = ["EXTRAS_SPEC", "FRAME_SPEC", "SUCCESS_ANGLE", "SUCCESS_ANGLE_WITH_X",
           "SUCCESS_STEPS", "SUCCESS_X", "TASK", "Door", "DoorConfig", "DoorRewards",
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
    *rs.info_terms(CYBERDOG2, EXTRAS_SPEC.term("contacts")),
    InfoTerm("end", None, "[3] success, hinge angle, base x at the last step (0 at reset): "
                          "the eval metrics are their increments"),
))
"""The task's info entries; `Door.info_spec` adds the machinery's (`legged_info`)."""
EVAL_KEYS = ("eval/success", "eval/door_angle", "eval/base_x")
"""Per-step increments of the success flag, the hinge angle and the base x: an
episode's sum of each is its value at the episode's last step."""
UPRIGHT_KEY = "eval/upright"
"""Per-step flag: risen onto the rear legs (upright cosine > 0.9, as stand_turn's); its
rollout mean in metrics.csv (``env/eval/upright``) tells when training first rose."""
_CAUSES = ("contact", "joint_limit", "stand_air", "abrupt", "hand_down")
"""The termination causes (`Door._terminations`), in order."""
_TERM_KEYS = tuple(f"term/{c}" for c in _CAUSES)
"""Per-step flags of each termination cause (several may hold at once)."""
_N_TASK_U = 1 + 2 + 1 + 4 + 1 + 3
"""Reset uniforms of the task: phase, dx and dy, hinge angle, corner/normal noise, side,
roll/pitch/yaw (the obs noise comes after them)."""


SUCCESS_STEPS = 150
"""Success needs t > this many policy steps (3 s)."""
SUCCESS_X = 2.0
"""m: success by walking through needs x − x0 above this and the angle above
`SUCCESS_ANGLE_WITH_X`."""
SUCCESS_ANGLE_WITH_X = math.pi / 3
"""rad: the hinge angle that, with x − x0 > `SUCCESS_X`, is a success."""
SUCCESS_ANGLE = math.pi / 2 - 0.1
"""rad: the hinge angle that alone is a success (the door pushed wide open)."""


def success(t: jax.Array, x: jax.Array, angle: jax.Array) -> jax.Array:
    """The reference's success rule (``collect_test_stats``), applied at an episode's
    end: t > 150 steps and ((x − x0 > 2 m and hinge angle > π/3) or angle > π/2 − 0.1);
    x is the base x relative to the env origin (the start)."""
    return (t > SUCCESS_STEPS) & (((x > SUCCESS_X) & (angle > SUCCESS_ANGLE_WITH_X))
                                  | (angle > SUCCESS_ANGLE))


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
    obs_noise = dob.NOISE_SCALE
    persistent_info = ("dr", "shared", "door")

    def __init__(self, config: DoorConfig = DoorConfig(), *, randomize: bool = True):
        super().__init__(CYBERDOG2, "door", config, randomize=randomize)
        self.info_spec = self.legged_info + TASK_INFO
        self.door = ds.door_ids(self.mj_model)
        self.stand = rs.RearStand(self, CONTACT_BODIES, dob.TERMINATE_BODIES, ALLOWED_INITIAL)
        self._push = self._push and not config.test_mode
        self._curriculum = config.curriculum and not config.test_mode
        self._zero_com = config.test_mode  # the reference's test.py: no COM displacement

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
            "door_corner": corner, "door_normal": normal, **self.stand.reset_info(data),
            "end": jnp.zeros(3),
        })
        return self.first_state(data, info, u_noise, (*EVAL_KEYS, UPRIGHT_KEY, *_TERM_KEYS,
                                                      *self.stand.end_keys(_CAUSES)))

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
            **self.stand.step_info(info, t, sim, k),
        }
        hf = self.terrain_height(info, k.feet[:, :2])  # the flat floor: 0
        causes = self._terminations(t, sim, k, hf)
        terminated = jnp.any(jnp.stack(list(causes.values())))
        c = lg.upright_cos(k.quat, self.config.upright_vec)
        terms = self._reward_terms(info, nxt, c, sim, k, hf)
        reward = jnp.maximum(sum(terms.values()), 0.0)
        metrics = {f"reward/{name}": v for name, v in terms.items()}
        angle, x = sim.data.qpos[self.door.hinge_qadr], sim.data.qpos[0]
        end = jnp.stack([success(t, x, angle).astype(angle.dtype), angle, x])
        metrics.update({name: end[i] - info["end"][i] for i, name in enumerate(EVAL_KEYS)})
        metrics[UPRIGHT_KEY] = (c > 0.9).astype(angle.dtype)
        metrics.update({f"term/{n}": v.astype(reward.dtype) for n, v in causes.items()})
        metrics.update(self.stand.end_metrics(t, terminated, causes, k, reward.dtype))
        nxt = {**nxt, "end": end}
        return self.next_state(state, sim.data, nxt, u_noise, reward, terminated, metrics,
                               data=self.push(sim.data, u_push, shared["step"]))

    def push(self, data, u: jax.Array, step: jax.Array):
        """The door task's push, every env when ``step % push_interval == 0``: root
        v_xy += U(±push_vel), then v_x −= U(0, push_vel), from ``u[3]`` ~ U(0, 1)."""
        if not self._push:
            return data
        kick = step % self.config.push_interval == 0
        v = self.config.push_vel
        qvel = push_root(u[:2], data.qvel, v).at[0].add(-v * u[2])
        return data.replace(qvel=jnp.where(kick, qvel, data.qvel))

    def _terminations(self, t, sim: lg.Simulated, k: lg.Kinematics,
                      hf: jax.Array) -> dict[str, jax.Array]:
        """Each termination cause's flag (the reference's ``check_termination``): the
        shared ones (`RearStand.terminations`) and hand_down."""
        return {**self.stand.terminations(t, sim, k, hf),
                "hand_down": (t > self.config.before_move_forward_steps)
                & jnp.any(k.feet[:2, 2] < self.config.hand_down_height)}

    def _reward_terms(self, prev, nxt, c, sim: lg.Simulated, k: lg.Kinematics,
                      hf: jax.Array) -> dict[str, jax.Array]:
        """Every reward term × its curriculum scale × dt (`rewards.scale_terms`), from the
        previous info, the step's new info entries and the upright cosine ``c``: the shared terms
        (`RearStand.reward_terms`; lift_up_linear of the absolute base height) and the
        door's feet clearance, forward motion and posture terms."""
        cfg = self.config
        t, z = nxt["t"], sim.data.qpos[2]
        body_x = lg.quat_rotate(k.quat, jnp.array([1.0, 0.0, 0.0]))
        raw = {
            **self.stand.reward_terms(prev, nxt, sim, k, hf, c, z),
            "feet_clearance_cmd_linear": r_feet_clearance_door(k.feet[2:, 2], nxt["phase"], t),
            "only_move_forward": r_only_move_forward(sim.data.qvel[0:3], z, t, cfg.desired_vel_x,
                                                     cfg.before_move_forward_steps),
            "face_forward": 1.0 - jnp.cos(k.heading),
            "not_too_upright": (jnp.arccos(jnp.clip(body_x[2], -1.0, 1.0))
                                < cfg.too_upright_threshold).astype(z.dtype),
        }
        return rw.scale_terms(raw, cfg.reward_scales, self.dt, nxt["shared"]["cl"])

    # ------------------------------------------------------------------ curricula
    def update_shared(self, state: State) -> State:
        """The reward curriculum from batch statistics (leaves ``[B, ...]``)."""
        if not self._curriculum:
            return state
        sh = state.info["shared"]
        cl, done = rs.reward_curriculum(state, self.config.cl_step)
        new_sh = {**sh, "cl": jnp.broadcast_to(cl, done.shape)}
        return state.replace(info={**state.info, "shared": new_sh})

    # ------------------------------------------------------------------ view hooks
    view_twin_shift = (0.0, -2.5, 0.0)
    """m: where `symmrl.view` draws the twin's (the other side's) scene by default:
    beside the env's along y, clear of its door (a scene spans |y| < 0.8 m), since the
    robot walks through its door along x."""

    def trace(self, qpos) -> dict[str, jax.Array]:
        """Series to plot from ``qpos [..., nq]`` (`symmrl.view --plot`): the hinge angle
        and the base x relative to the start (the robot starts at the origin facing +x,
        the door across its path at x ≈ 0.4–0.6 on either side: the x of the success
        rule, the same axis for both sides, which the mirror y → −y leaves alone)."""
        return {"hinge angle, rad": qpos[..., self.door.hinge_qadr],
                "base x, m": qpos[..., 0]}

    def trace_marks(self) -> dict[str, tuple[tuple[float, str], ...]]:
        """The success rule's thresholds (`success`), drawn as lines on the `trace`
        panels: ``{series name: ((value, label), ...)}``; ``"time, s"``: a time."""
        a_x, a, x = SUCCESS_ANGLE_WITH_X, SUCCESS_ANGLE, SUCCESS_X
        return {
            "hinge angle, rad": ((a_x, f"{a_x:.3f} rad: success if also x > {x:g} m"),
                                 (a, f"{a:.3f} rad: success")),
            "base x, m": ((x, f"{x:g} m: success if also angle > {a_x:.3f} rad"),),
            "time, s": ((SUCCESS_STEPS * self.dt,
                         f"success needs t > {SUCCESS_STEPS} steps"),),
        }

    def mirror_task(self) -> tuple[tuple[str, str], dict] | None:
        """``((this side's name, the other's), task overrides of the other side)``: the
        mirror image of a right-door env is a left-door env (`mirror_state`); `symmrl.view`
        rolls the twin out in an env of these overrides, so that its episodes after a
        reset are other-side episodes too. None for ``side=both``."""
        other = {"right": "left", "left": "right"}.get(self.config.side)
        return None if other is None else ((self.config.side, other), {"side": other})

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
